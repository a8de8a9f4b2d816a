"""
``ros2 run backhoe_bag record``: the suite's topics, as received, into an MCAP bag.

Default: every topic under backhoe/ and haptic/ (in the root namespace or one below it,
/hoe2/backhoe/...), and /diagnostics, including topics that
appear after the start (parameter ``topics``: a list of names, or ``regex``).  Messages
are stored as the bytes received (raw subscriptions: no re-serialisation).  Output: the
parameter ``output`` (a bag directory), default bags/<timestamp>.  SIGINT/SIGTERM close
the bag; a SIGKILL loses at most about ``flush_period`` seconds (reindex the bag).
"""
from __future__ import annotations

from datetime import datetime
import importlib
from pathlib import Path
import re
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .bagfile import BagError, BagWriter, qos_yaml

# backhoe/ and haptic/ in the root namespace or in one machine's (/hoe2/backhoe/...).
DEFAULT_REGEX = r'^(/[^/]+)?/(backhoe|haptic)(/.*)?$|^/diagnostics$'


def message_class(type_name: str):
    """'sensor_msgs/msg/JointState' -> the generated Python class, or None."""
    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        return None


class Recorder(Node):
    def __init__(self, **kwargs):
        super().__init__('backhoe_record', **kwargs)
        self.declare_parameter('output', '')
        self.declare_parameter('topics', [''])
        self.declare_parameter('regex', DEFAULT_REGEX)
        self.declare_parameter('compression', 'none')  # or zstd
        self.declare_parameter('flush_period', 0.5)  # s
        self.declare_parameter('split_size', 0)  # bytes per MCAP file, 0: no split
        self.declare_parameter('split_duration', 0.0)  # s per MCAP file, 0: no split
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        out = p('output') or str(Path('bags') / datetime.now().strftime('session_%Y%m%d_%H%M%S'))
        self.topics = [t for t in p('topics') if t]
        self.regex = re.compile(p('regex'))
        self.bag = BagWriter(Path(out), compression=p('compression'),
                             flush_period=float(p('flush_period')),
                             split_size=int(p('split_size')),
                             split_duration=float(p('split_duration')))
        self.received = {}
        self.failed = None
        self.subs = {}
        self.discover()
        self.create_timer(0.5, self.discover)
        self.create_timer(float(p('flush_period')), self.bag.flush)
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
            pubs = self.get_publishers_info_by_topic(topic)
            profiles = [i.qos_profile for i in pubs]
            reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in profiles)
            latched = bool(profiles) and all(
                q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in profiles)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            self.bag.add_topic(topic, types[0], qos_yaml(profiles))
            self.received[topic] = 0
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)

    def on_message(self, topic: str, data: bytes) -> None:
        self.received[topic] += 1
        if self.failed:
            return
        try:
            self.bag.write(topic, data, time.time_ns())
        except BagError as exc:
            self.failed = str(exc)
            self.get_logger().error(f'recording stopped: {exc}')
            raise SystemExit(1)

    def report(self) -> str:
        lines = [f'bag {self.bag.path}: topic, received, written']
        written = self.bag.counts
        for topic in sorted(self.received):
            lines.append(f'  {topic}  {self.received[topic]}  {written.get(topic, 0)}')
        lost = sum(self.received.values()) - sum(written.values())
        lines.append(f'  lost {lost}' + (f' ({self.failed})' if self.failed else ''))
        return '\n'.join(lines)


def main(args=None) -> int:
    rclpy.init(args=args)
    # Built before the node logs that it records, so a Ctrl-C right after cannot find
    # rclpy.spin's executor half-built or gone (see backhoe_ros.plumbing.spin_node).
    executor = SingleThreadedExecutor()
    try:
        node = Recorder()
    except BagError as exc:
        print(f'record: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    code = 0
    try:
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:
        code = int(exc.code or 1)
    finally:
        try:
            node.bag.close()
        except BagError as exc:
            print(f'record: {exc}', file=sys.stderr)
            code = 1
        print(node.report())
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
