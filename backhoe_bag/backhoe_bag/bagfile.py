"""
rosbag2 directories with MCAP storage, written so that a crash loses little.

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9, Jazzy) and
``<name>_0.mcap`` (profile ros2, cdr messages, ros2msg schemas with their dependencies,
each channel's ``offered_qos_profiles``), what ``ros2 bag info|play`` and Foxglove read.
The MCAP is written with small chunks flushed at least every ``flush_period`` seconds,
so a SIGKILL loses at most that much; metadata.yaml is written on close, or rebuilt by
:func:`reindex` from whatever the MCAP still holds.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
import os
from pathlib import Path
import time

from mcap.writer import CompressionType, Writer
import yaml

from .msgtypes import schema_for, typestore


class BagError(RuntimeError):
    """A bag that cannot be written or read, with the file (and offset) named."""


@dataclass
class TopicStats:
    msgtype: str
    qos: str
    type_hash: str
    count: int = 0


@dataclass
class FileStats:
    name: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def add(self, t: int) -> None:
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
        self.count += 1


class BagWriter:
    """
    Write one bag.

    ``split_size`` (bytes) and ``split_duration`` (s) start a new MCAP file when
    exceeded (0: never).  A context manager: leaving the ``with`` block closes the bag,
    also on an exception (what was written stays readable).
    """

    def __init__(self, path, compression: str = 'none', flush_period: float = 0.5,
                 split_size: int = 0, split_duration: float = 0.0):
        self.path = Path(path)
        comp = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD}.get(compression)
        if comp is None:
            raise BagError(f"compression must be 'none' or 'zstd', not {compression!r}")
        if self.path.exists():
            raise BagError(f'{self.path}: already exists; refusing to overwrite a bag')
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f'{self.path}: cannot create the bag: {exc}') from exc
        self._compression = comp
        self.flush_period = flush_period
        self.split_size, self.split_duration = int(split_size), float(split_duration)
        self._topics = {}  # topic -> TopicStats
        self._schema_text = {}  # type -> (ros2msg text, hash)
        self.files = []
        self.closed = False
        self._open_file()

    def _open_file(self) -> None:
        stats = FileStats(f'{self.path.name}_{len(self.files)}.mcap')
        try:
            self._file = open(self.path / stats.name, 'wb')
        except OSError as exc:
            raise BagError(f'{self.path / stats.name}: cannot create: {exc}') from exc
        self._writer = Writer(self._file, chunk_size=256 * 1024, compression=self._compression)
        self._writer.start(profile='ros2', library='backhoe_bag')
        self._schema_ids, self._channel_ids = {}, {}
        self.files.append(stats)
        for topic in self._topics:
            self._register(topic)
        self._last_flush = time.monotonic()

    def _register(self, topic: str) -> None:
        st = self._topics[topic]
        if st.msgtype not in self._schema_ids:
            text = self._schema_text[st.msgtype][0]
            self._schema_ids[st.msgtype] = self._writer.register_schema(
                name=st.msgtype, encoding='ros2msg', data=text.encode())
        self._channel_ids[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schema_ids[st.msgtype],
            metadata={'offered_qos_profiles': st.qos})

    def add_topic(self, topic: str, msg_type: str, qos_yaml: str) -> None:
        """Register a topic (type like 'sensor_msgs/msg/JointState')."""
        if topic in self._topics:
            return
        if msg_type not in self._schema_text:
            self._schema_text[msg_type] = schema_for(msg_type)
        self._topics[topic] = TopicStats(msg_type, qos_yaml, self._schema_text[msg_type][1])
        self._register(topic)

    def _finish_file(self) -> None:
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        st = self._topics[topic]
        cur = self.files[-1]
        try:
            if cur.count and ((self.split_size and self._file.tell() >= self.split_size) or
                              (self.split_duration and
                               log_time_ns - cur.start_ns >= self.split_duration * 1e9)):
                self._finish_file()
                self._open_file()
                cur = self.files[-1]
            self._writer.add_message(self._channel_ids[topic], log_time_ns, bytes(data),
                                     log_time_ns, st.count)
            st.count += 1
            cur.add(log_time_ns)
            if time.monotonic() - self._last_flush >= self.flush_period:
                self.flush()
        except OSError as exc:  # full disk, yanked drive: say so, loudly
            raise BagError(f'{self.path / cur.name}: write failed: {exc}') from exc

    def flush(self) -> None:
        """End the open chunk and hand it to the OS (survives a SIGKILL of this process)."""
        try:
            self._writer.flush()
        except OSError as exc:
            raise BagError(f'{self.path / self.files[-1].name}: write failed: {exc}') from exc
        self._last_flush = time.monotonic()

    @property
    def topics(self) -> dict:
        """Each topic's TopicStats, by name."""
        return dict(self._topics)

    @property
    def counts(self) -> dict:
        return {t: s.count for t, s in self._topics.items()}

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def close(self) -> None:
        if self.closed:
            return
        try:
            self._finish_file()
            write_metadata(self.path, self.files, self._topics)
        except OSError as exc:
            raise BagError(f'{self.path}: could not finish the bag: {exc}') from exc
        self.closed = True


def write_metadata(bag: Path, files: list, topics: dict) -> None:
    """metadata.yaml of a rosbag2 (version 9) bag: files (FileStats), topics (TopicStats)."""
    used = [f for f in files if f.count] or files[:1]
    start = min((f.start_ns for f in used if f.start_ns is not None), default=0)
    end = max((f.end_ns for f in used if f.end_ns is not None), default=0)
    info = {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(t.count for t in topics.values()),
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': t.msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': t.qos,
                                'type_description_hash': t.type_hash},
             'message_count': t.count}
            for name, t in sorted(topics.items())],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.name for f in files],
        'files': [{'path': f.name, 'starting_time': {'nanoseconds_since_epoch': f.start_ns or 0},
                   'duration': {'nanoseconds': (f.end_ns or 0) - (f.start_ns or 0)},
                   'message_count': f.count} for f in files],
        'custom_data': {},
        'ros_distro': 'jazzy',
    }
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    tmp.replace(bag / 'metadata.yaml')


def _sec_nsec(ns: int) -> dict:
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_yaml(profiles) -> str:
    """offered_qos_profiles as rosbag2 writes it, from rclpy QoSProfile objects."""
    out = []
    for q in profiles:
        out.append({
            'history': int(q.history), 'depth': int(q.depth), 'reliability': int(q.reliability),
            'durability': int(q.durability),
            'deadline': _sec_nsec(q.deadline.nanoseconds),
            'lifespan': _sec_nsec(q.lifespan.nanoseconds),
            'liveliness': int(q.liveliness),
            'liveliness_lease_duration': {
                'sec': q.liveliness_lease_duration.nanoseconds // 1_000_000_000,
                'nsec': q.liveliness_lease_duration.nanoseconds % 1_000_000_000},
            'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions),
        })
    return yaml.safe_dump(out, sort_keys=False)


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


def reindex(bag: Path) -> dict:
    """
    Make a bag whole again from what its MCAP files still hold (like ``ros2 bag reindex``).

    Each file is rewritten with its index and summary, then metadata.yaml.  Returns the
    counts per topic and the errors that ended a readable part.
    """
    import shutil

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
