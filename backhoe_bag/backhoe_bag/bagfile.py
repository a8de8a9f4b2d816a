"""rosbag2 directories with MCAP storage, written so that a crash loses little.

A bag is a directory with ``metadata.yaml`` (rosbag2 version 9, Jazzy) and
``<name>_0.mcap`` (profile ros2, cdr messages, ros2msg schemas with their dependencies,
each channel's ``offered_qos_profiles``), what ``ros2 bag info|play`` and Foxglove read.
The MCAP is written with small chunks flushed at least every ``flush_period`` seconds,
so a SIGKILL loses at most that much; metadata.yaml is written on close, or rebuilt by
:func:`reindex` from whatever the MCAP still holds.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .types import schema_for


class BagError(RuntimeError):
    """A bag that cannot be written or read, with the file (and offset) named."""


@dataclass
class TopicStats:
    type: str
    qos: str
    type_hash: str
    channel_id: int
    count: int = 0


@dataclass
class BagWriter:
    path: Path
    compression: str = "none"  # or "zstd"
    flush_period: float = 0.5  # s
    _topics: dict = field(default_factory=dict)

    def __post_init__(self):
        self.path = Path(self.path)
        if self.path.exists():
            raise BagError(f"{self.path}: already exists; refusing to overwrite a bag")
        try:
            self.path.mkdir(parents=True)
            self.mcap_name = f"{self.path.name}_0.mcap"
            self._file = open(self.path / self.mcap_name, "wb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create the bag: {exc}") from exc
        comp = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}.get(self.compression)
        if comp is None:
            raise BagError(f"compression must be 'none' or 'zstd', not {self.compression!r}")
        self._writer = Writer(self._file, chunk_size=256 * 1024, compression=comp)
        self._writer.start(profile="ros2", library="backhoe_bag")
        self._schemas = {}
        self.start_ns = None
        self.end_ns = None
        self._last_flush = time.monotonic()
        self.closed = False

    def add_topic(self, topic: str, msg_type: str, qos_yaml: str) -> None:
        """Register a topic (type like 'sensor_msgs/msg/JointState')."""
        if topic in self._topics:
            return
        if msg_type not in self._schemas:
            text, type_hash = schema_for(msg_type)
            self._schemas[msg_type] = (self._writer.register_schema(
                name=msg_type, encoding="ros2msg", data=text.encode()), type_hash)
        sid, type_hash = self._schemas[msg_type]
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=sid,
                                            metadata={"offered_qos_profiles": qos_yaml})
        self._topics[topic] = TopicStats(msg_type, qos_yaml, type_hash, cid)

    def write(self, topic: str, data: bytes, log_time_ns: int) -> None:
        st = self._topics[topic]
        try:
            self._writer.add_message(st.channel_id, log_time_ns, bytes(data), log_time_ns, st.count)
            st.count += 1
            self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
            self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
            if time.monotonic() - self._last_flush >= self.flush_period:
                self.flush()
        except OSError as exc:  # full disk, yanked drive: say so, loudly
            raise BagError(f"{self.path / self.mcap_name}: write failed: {exc}") from exc

    def flush(self) -> None:
        """End the open chunk and hand it to the OS (survives a SIGKILL of this process)."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    @property
    def counts(self) -> dict:
        return {t: s.count for t, s in self._topics.items()}

    def close(self) -> None:
        if self.closed:
            return
        try:
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            write_metadata(self.path, self.mcap_name, {
                t: (s.type, s.qos, s.type_hash, s.count) for t, s in self._topics.items()},
                self.start_ns or 0, self.end_ns or 0)
        except OSError as exc:
            raise BagError(f"{self.path}: could not finish the bag: {exc}") from exc
        self.closed = True


def write_metadata(bag: Path, mcap_name: str, topics: dict, start_ns: int, end_ns: int) -> None:
    """metadata.yaml of a rosbag2 (version 9) bag with one MCAP file.

    topics: name -> (type, offered_qos_profiles yaml, type hash, message count).
    """
    total = sum(t[3] for t in topics.values())
    duration = max(0, end_ns - start_ns)
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": typ, "serialization_format": "cdr",
                                "offered_qos_profiles": qos, "type_description_hash": h},
             "message_count": n}
            for name, (typ, qos, h, n) in sorted(topics.items())],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [{"path": mcap_name, "starting_time": {"nanoseconds_since_epoch": start_ns},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": {},
        "ros_distro": "jazzy",
    }
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(bag / "metadata.yaml")


def qos_yaml(profiles) -> str:
    """offered_qos_profiles as rosbag2 writes it, from rclpy QoSProfile objects."""
    out = []
    for q in profiles:
        out.append({
            "history": int(q.history), "depth": int(q.depth), "reliability": int(q.reliability),
            "durability": int(q.durability),
            "deadline": {"sec": q.deadline.nanoseconds // 1_000_000_000, "nsec": q.deadline.nanoseconds % 1_000_000_000},
            "lifespan": {"sec": q.lifespan.nanoseconds // 1_000_000_000, "nsec": q.lifespan.nanoseconds % 1_000_000_000},
            "liveliness": int(q.liveliness),
            "liveliness_lease_duration": {
                "sec": q.liveliness_lease_duration.nanoseconds // 1_000_000_000,
                "nsec": q.liveliness_lease_duration.nanoseconds % 1_000_000_000},
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions),
        })
    return yaml.safe_dump(out, sort_keys=False)


def read_messages(mcap_path: Path):
    """Yield (topic, type, log_time_ns, data, qos_yaml) from an MCAP, in file order, as far
    as it is readable; then raise BagError naming the file and the offset of the damage."""
    from mcap.reader import NonSeekingReader

    with open(mcap_path, "rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                yield (channel.topic, schema.name, message.log_time, message.data,
                       channel.metadata.get("offered_qos_profiles", ""))
        except Exception as exc:  # mcap raises McapError, but also OverflowError etc. on garbage
            raise BagError(f"{mcap_path}: unreadable from about byte {f.tell()}: "
                           f"{type(exc).__name__}: {exc}") from exc


def reindex(bag: Path) -> dict:
    """Make a bag whole again from what its MCAP still holds (like ``ros2 bag reindex``):
    a new MCAP with an index and a summary, and metadata.yaml.  Returns the counts per
    topic and the error that ended the readable part (or None)."""
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no .mcap file in it")
    src = files[0]
    tmp_dir = bag.parent / f".{bag.name}.reindex"
    if tmp_dir.exists():
        import shutil

        shutil.rmtree(tmp_dir)
    out = BagWriter(tmp_dir, flush_period=3600.0)
    error = None
    try:
        for topic, typ, t, data, qos in read_messages(src):
            out.add_topic(topic, typ, qos)
            out.write(topic, data, t)
    except BagError as exc:
        error = str(exc)
    out.close()
    new_mcap = tmp_dir / out.mcap_name
    new_mcap.replace(src)
    stats = {t: s for t, s in out._topics.items()}
    write_metadata(bag, src.name, {t: (s.type, s.qos, s.type_hash, s.count) for t, s in stats.items()},
                   out.start_ns or 0, out.end_ns or 0)
    import shutil

    shutil.rmtree(tmp_dir)
    return {"counts": {t: s.count for t, s in stats.items()}, "error": error}
