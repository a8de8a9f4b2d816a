"""Make a damaged bag whole again from what its MCAP files still hold."""
from __future__ import annotations

from pathlib import Path
import shutil

from .errors import BagError
from .metadata import write_metadata
from .reader import mcap_files, read_messages
from .writer import BagWriter


def reindex(bag: Path) -> dict:
    """
    Make a bag whole again from what its MCAP files still hold (like ``ros2 bag reindex``).

    Each file is rewritten with its index and summary, then metadata.yaml.  Returns the
    counts per topic and the errors that ended a readable part.
    """
    bag = Path(bag)
    topics, files, errors = {}, [], []
    for src in mcap_files(bag):
        tmp_dir = bag.parent / f'.{bag.name}.reindex'
        shutil.rmtree(tmp_dir, ignore_errors=True)
        with BagWriter(tmp_dir, flush_period=3600.0) as out:
            try:
                for topic, typ, t, data, qos in read_messages(src):
                    out.add_topic(topic, typ, qos)
                    out.write(topic, data, t)
            except BagError as exc:
                errors.append(str(exc))
        (tmp_dir / out.files[0].name).replace(src)
        shutil.rmtree(tmp_dir)
        stats = out.files[0]
        stats.name = src.name
        files.append(stats)
        for name, st in out.topics.items():
            if name in topics:
                topics[name].count += st.count
            else:
                topics[name] = st
    write_metadata(bag, files, topics)
    return {'counts': {t: s.count for t, s in topics.items()}, 'error': '; '.join(errors) or None}
