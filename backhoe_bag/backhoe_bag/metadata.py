"""
A bag's metadata.yaml (rosbag2 version 9, Jazzy) and what it counts.

Each topic's type, QoS and count (:class:`TopicStats`), each MCAP file's span and count
(:class:`FileStats`), as ``ros2 bag info`` reads them.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml


@dataclass
class TopicStats:
    """One topic of a bag: its type, offered QoS (YAML), type hash and count."""

    msgtype: str
    qos: str
    type_hash: str
    count: int = 0


@dataclass
class FileStats:
    """One MCAP file of a bag: its name, first and last log times (ns) and count."""

    name: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def add(self, t: int) -> None:
        """Count a message logged at t (ns)."""
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
        self.count += 1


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
