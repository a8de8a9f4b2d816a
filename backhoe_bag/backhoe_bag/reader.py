"""Read bags: raw messages file by file, typed through rosbags, the topics a bag has."""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import yaml

from .errors import BagError
from .msgtypes import typestore


def read_messages(mcap_path: Path):
    """
    Yield (topic, type, log_time_ns, data, qos_yaml) from an MCAP, in file order.

    As far as it is readable; then raise BagError naming the file and the offset of the
    damage.
    """
    from mcap.reader import NonSeekingReader

    with open(mcap_path, 'rb') as f:
        reader = NonSeekingReader(f, validate_crcs=True)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                yield (channel.topic, schema.name, message.log_time, message.data,
                       channel.metadata.get('offered_qos_profiles', ''))
        except Exception as exc:  # mcap raises McapError, but also OverflowError etc. on garbage
            raise BagError(f'{mcap_path}: unreadable from about byte {f.tell()}: '
                           f'{type(exc).__name__}: {exc}') from exc


def mcap_files(bag: Path) -> list:
    """Return the bag's MCAP files in split order (<name>_0.mcap, <name>_1.mcap, ...)."""
    def index(p):
        tail = p.stem.rsplit('_', 1)[-1]
        return int(tail) if tail.isdigit() else 0

    files = sorted(Path(bag).glob('*.mcap'), key=index)
    if not files:
        raise BagError(f'{bag}: no .mcap file in it')
    return files


def bag_messages(bag: Path):
    """(topic, type, log_time_ns, data, qos_yaml) of every file of a bag, file by file."""
    for f in mcap_files(bag):
        yield from read_messages(f)


@contextmanager
def typed_reader(bag: Path):
    """Open a bag with rosbags' AnyReader and the suite's types; its errors as BagError."""
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
            yield reader
    except BagError:
        raise
    except Exception as exc:  # rosbags raises its own errors for damaged bags
        raise BagError(f'{bag}: cannot read: {exc}') from exc


def topic_messages(reader, topics=None):
    """
    Yield (connection, time ns, raw) of a typed_reader's messages on topics (None: all).

    rosbags reads every connection when given none, so a bag without any of the topics
    yields nothing here rather than all of it.
    """
    wanted = [c for c in reader.connections if topics is None or c.topic in topics]
    if wanted:
        yield from reader.messages(connections=wanted)


def bag_topics(bag: Path) -> dict:
    """
    Map each topic of a bag to (type, offered QoS YAML, message count).

    From metadata.yaml when it names the topics (this recorder's and rosbag2's), else
    from one pass over the messages: either way nothing of the bag is held in memory.
    """
    try:
        info = yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())
        entries = info['rosbag2_bagfile_information']['topics_with_message_count']
        return {e['topic_metadata']['name']: (e['topic_metadata']['type'],
                                              e['topic_metadata'].get('offered_qos_profiles', ''),
                                              int(e['message_count'])) for e in entries}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        pass
    found = {}
    for topic, typ, _, _, qos in bag_messages(bag):
        _, _, n = found.get(topic, (typ, qos, 0))
        found[topic] = (typ, qos, n + 1)
    return found
