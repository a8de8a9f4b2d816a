"""``ros2 run backhoe_bag info <bag>`` and ``ros2 run backhoe_bag reindex <bag>``."""
from __future__ import annotations

from pathlib import Path
import sys

import yaml

from .errors import BagError
from .reader import bag_messages, mcap_files
from .reindex import reindex


def info_text(bag: Path) -> str:
    """
    Return what `ros2 bag info` prints: files, duration, times, counts per topic, types.

    From metadata.yaml; with none (a bag that was not closed), from the MCAP itself.
    """
    bag = Path(bag)
    meta = bag / 'metadata.yaml'
    if meta.exists():
        m = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        topics = [(t['topic_metadata']['name'], t['topic_metadata']['type'], t['message_count'])
                  for t in m['topics_with_message_count']]
        start, dur = m['starting_time']['nanoseconds_since_epoch'], m['duration']['nanoseconds']
        files = m['relative_file_paths']
    else:
        counts, types, times = {}, {}, []
        files = [p.name for p in mcap_files(bag)]
        for topic, typ, t, _, _ in bag_messages(bag):
            counts[topic] = counts.get(topic, 0) + 1
            types[topic] = typ
            times.append(t)
        topics = [(t, types[t], counts[t]) for t in sorted(counts)]
        start = min(times) if times else 0
        dur = (max(times) - start) if times else 0
    lines = [f"Files:             {', '.join(files)}",
             f'Bag size:          {sum((bag / f).stat().st_size for f in files)} B',
             'Storage id:        mcap',
             f'Duration:          {dur / 1e9:.9f}s',
             f'Start:             {start / 1e9:.9f}',
             f'End:               {(start + dur) / 1e9:.9f}',
             f'Messages:          {sum(t[2] for t in topics)}',
             'Topic information:']
    for name, typ, n in topics:
        lines.append(f'  Topic: {name} | Type: {typ} | Count: {n} | Serialization Format: cdr')
    return '\n'.join(lines)


def _one_bag(argv, name):
    if len(argv) != 1:
        print(f'usage: ros2 run backhoe_bag {name} <bag directory>', file=sys.stderr)
        return None
    return Path(argv[0])


def info_main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    bag = _one_bag([a for a in argv if not a.startswith('--ros-args')], 'info')
    if bag is None:
        return 2
    try:
        print(info_text(bag))
    except BagError as exc:
        print(f'info: {exc}', file=sys.stderr)
        return 1
    return 0


def reindex_main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    bag = _one_bag(argv, 'reindex')
    if bag is None:
        return 2
    try:
        result = reindex(bag)
    except BagError as exc:
        print(f'reindex: {exc}', file=sys.stderr)
        return 1
    for topic, n in sorted(result['counts'].items()):
        print(f'  {topic}: {n}')
    if result['error']:
        print(f"reindex: kept what was readable; the rest was lost: {result['error']}")
    print(f"reindex: {bag} rebuilt ({sum(result['counts'].values())} messages)")
    return 0
