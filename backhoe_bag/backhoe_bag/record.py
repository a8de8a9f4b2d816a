"""
``ros2 run backhoe_bag record``: the suite's topics, as received, into an MCAP bag.

Default: every topic under backhoe/ and haptic/ (in the root namespace or one below it,
/hoe2/backhoe/...), and /diagnostics, including topics that
appear after the start (parameter ``topics``: a list of names, or ``regex``).  Messages
are stored as the bytes received (raw subscriptions: no re-serialisation), taken every
10 ms (under the EventsExecutor, spin.make_executor, each as it arrives) and stamped
with the time they were received.  Output: the
parameter ``output`` (a bag directory), default bags/<timestamp>.  SIGINT/SIGTERM close
the bag; a SIGKILL loses at most about ``flush_period`` seconds (reindex the bag).
"""
from __future__ import annotations

from datetime import datetime
from functools import partial
from pathlib import Path
import re
import sys
import time

from backhoe_ros.endpoints import polled, queued
from backhoe_ros.messages import message_class
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.qos import offered_qos
from backhoe_ros.spin import spin_node
from rclpy.node import Node

from .errors import BagError
from .metadata import qos_yaml
from .writer import BagWriter

# backhoe/ and haptic/ in the root namespace or in one machine's (/hoe2/backhoe/...).
DEFAULT_REGEX = r'^(/[^/]+)?/(backhoe|haptic)(/.*)?$|^/diagnostics$'
DEPTH = 1000  # messages each topic keeps waiting: a second of a 1 kHz topic
# s between two takes of what waits (10 messages of a 1 kHz topic), with the
# SingleThreadedExecutor: a wake-up of it for each message costs the recorder more than
# the message, at the thousands a second the loop sends, and that CPU is taken from the
# nodes it records (endpoints.polled).
POLL_PERIOD = 0.01
# All read only: they shape the bag, which is opened once, at start.
SCHEMA = NodeSchema(
    'backhoe_record', 'backhoe_bag record',
    "Records the suite's topics to a rosbag2 directory with MCAP storage that a crash "
    'leaves readable (a SIGKILL loses at most flush_period); each topic with the QoS its '
    'publishers offer.',
    parameters=(
        Param('output', '', 'the bag directory; empty: bags/session_<time>'),
        Param('topics', [''], 'the topics to record; empty: by regex'),
        Param('regex', DEFAULT_REGEX, 'the topics to record when no topics are named '
              '(Python regular expression)'),
        Param('compression', 'none', 'MCAP chunk compression: none or zstd'),
        Param('flush_period', 0.5, 'how often the bag is written out', 's', 0.01, 3600.0),
        Param('split_size', 0, 'size of one MCAP file; 0: no split', 'bytes', 0, 2**62),
        Param('split_duration', 0.0, 'time of one MCAP file; 0: no split', 's', 0.0, 1e9),
    ),
    subscribes_also='what it records: the topics named, or those the regex matches as they '
                    'appear')


class Recorder(Node):
    def __init__(self, **kwargs):
        super().__init__('backhoe_record', **kwargs)
        out, topics, regex, compression, flush_period, split_size, split_duration = (
            SCHEMA.declare(self, p.name) for p in SCHEMA.parameters)
        out = out or str(Path('bags') / datetime.now().strftime('session_%Y%m%d_%H%M%S'))
        self.topics = [t for t in topics if t]
        try:
            self.regex = re.compile(regex)
        except re.error as exc:
            raise ValueError(f'regex {regex!r}: {exc}') from exc
        try:
            self.bag = BagWriter(Path(out), compression=compression,
                                 flush_period=float(flush_period),
                                 split_size=int(split_size),
                                 split_duration=float(split_duration))
        except BagError as exc:  # a bag that cannot be opened is a bad parameter
            raise ValueError(str(exc)) from exc
        self.received = {}
        self.failed = None  # why writing stopped (spin_node then ends, exit status 1)
        self.exit_code = 0
        self.subs = {}
        self.polled = polled()
        self.discover()
        self.create_timer(0.5, self.discover)
        self.create_timer(POLL_PERIOD, self.take)
        self.create_timer(float(flush_period), self.flush)
        self.get_logger().info(f'recording to {self.bag.path}')

    def wanted(self, topic: str) -> bool:
        return topic in self.topics if self.topics else bool(self.regex.search(topic))

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not self.wanted(topic):
                continue
            cls = message_class(types[0])
            if cls is None:
                self.get_logger().warning(f'{topic}: type {types[0]} not known here; not recorded')
                self.subs[topic] = None
                continue
            profiles = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            qos = offered_qos(profiles, DEPTH)
            self.bag.add_topic(topic, types[0], qos_yaml(profiles))
            self.received[topic] = 0
            # One argument: the executor hands it the message alone, as it arrives.
            self.subs[topic] = self.create_subscription(
                cls, topic, partial(self.write, topic), qos, raw=True,
                callback_group=self.polled)

    def take(self) -> None:
        """Write every message waiting (polled), in the order received, stamped when received."""
        waiting = []
        for topic, sub in self.subs.items():
            if sub is not None:
                for data, info in queued(sub, DEPTH, info=True):
                    waiting.append((info.get('received_timestamp') or time.time_ns(), topic, data))
        waiting.sort(key=lambda m: m[0])
        for received, topic, data in waiting:
            self.write(topic, data, received)

    def write(self, topic: str, data: bytes, received: int = 0) -> None:
        """Write one message; received: ns of the system clock, 0 for now (as it arrives)."""
        self.received[topic] += 1
        if not self.failed:
            self._guarded(self.bag.write, topic, data, received or time.time_ns())

    def flush(self) -> None:
        if not self.failed:
            self._guarded(self.bag.flush)

    def _guarded(self, write, *args) -> None:
        """Run a write; if it fails (disk full), stop the recording: logged, exit status 1."""
        try:
            write(*args)
        except BagError as exc:
            self.failed = str(exc)
            self.exit_code = 1
            self.get_logger().error(f'recording stopped: {exc}')

    def destroy_node(self) -> None:
        """Close the bag (metadata.yaml) and print what was received and written."""
        self.take()  # the last messages, in the bag, not lost
        try:
            self.bag.close()
        except BagError as exc:
            print(f'record: {exc}', file=sys.stderr)
            self.exit_code = 1
        print(self.report(), flush=True)
        super().destroy_node()

    def report(self) -> str:
        lines = [f'bag {self.bag.path}: topic, received, written']
        written = self.bag.counts
        for topic in sorted(self.received):
            lines.append(f'  {topic}  {self.received[topic]}  {written.get(topic, 0)}')
        lost = sum(self.received.values()) - sum(written.values())
        lines.append(f'  lost {lost}' + (f' ({self.failed})' if self.failed else ''))
        return '\n'.join(lines)


def main(args=None) -> int:
    return spin_node(Recorder, 'record', args, until=lambda node: node.failed)


if __name__ == '__main__':
    sys.exit(main())
