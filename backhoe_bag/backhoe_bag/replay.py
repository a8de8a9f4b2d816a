"""
``ros2 run backhoe_bag replay <bag>``: republish a bag with its timing and QoS.

Options: --rate (playback speed factor), --start-offset (s into the bag), --loop,
--topics (only these), --remap FROM:=TO, --clock HZ (publish /clock with the bag's time),
--wait S (for subscribers, before the first message).
The bytes are republished as recorded (raw).  Topics whose type this machine does not
know are skipped with a warning.  A progress line is shown on a terminal.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
import yaml

from .bagfile import bag_messages, BagError
from .record import message_class


def qos_from_yaml(text: str) -> QoSProfile:
    """Return a channel's first offered QoS profile (rosbag2's YAML), or a reliable default."""
    try:
        profiles = yaml.safe_load(text) or []
        p = profiles[0]
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(int(p.get('depth', 10)), 10),
                          reliability=ReliabilityPolicy(int(p['reliability'])),
                          durability=DurabilityPolicy(int(p['durability'])))
    except (yaml.YAMLError, IndexError, KeyError, TypeError, ValueError):
        return QoSProfile(depth=100)


def load(bag: Path, topics=None, start_offset=0.0):
    """Messages (log_time ns, topic, type, data, qos) sorted by time, from start_offset s."""
    msgs = [(t, topic, typ, data, qos) for topic, typ, t, data, qos in bag_messages(bag)
            if topics is None or topic in topics]
    msgs.sort(key=lambda m: m[0])
    if msgs and start_offset > 0:
        t0 = msgs[0][0] + int(start_offset * 1e9)
        msgs = [m for m in msgs if m[0] >= t0]
    return msgs


class Player(Node):
    def __init__(self, msgs, remap, clock_hz, **kwargs):
        super().__init__('backhoe_replay', **kwargs)
        self.msgs, self.pubs, self.skipped = msgs, {}, set()
        for _, topic, typ, _, qos in msgs:
            if topic in self.pubs or topic in self.skipped:
                continue
            cls = message_class(typ)
            if cls is None:
                self.get_logger().warning(f'{topic}: type {typ} unknown here; skipped')
                self.skipped.add(topic)
                continue
            self.pubs[topic] = self.create_publisher(cls, remap.get(topic, topic),
                                                     qos_from_yaml(qos))
        self.clock_pub = None
        if clock_hz > 0:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.create_publisher(Clock, '/clock', 10)
            self.clock_period = 1e9 / clock_hz

    def play(self, rate=1.0, loop=False, progress=False) -> int:
        from rosgraph_msgs.msg import Clock

        if not self.msgs:
            return 0
        sent = 0
        while True:
            t0 = self.msgs[0][0]
            span = max(self.msgs[-1][0] - t0, 1)
            start = time.perf_counter()
            next_clock = 0.0
            for t, topic, _, data, _ in self.msgs:
                pub = self.pubs.get(topic)
                if pub is None:
                    continue
                due = start + (t - t0) * 1e-9 / rate
                while True:  # sleep most of the way, then spin the last half millisecond
                    ahead = due - time.perf_counter()
                    if ahead <= 0:
                        break
                    if ahead > 1e-3:
                        time.sleep(ahead - 5e-4)
                if self.clock_pub is not None and (t - t0) >= next_clock:
                    c = Clock()
                    c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
                    self.clock_pub.publish(c)
                    next_clock = (t - t0) + self.clock_period
                pub.publish(bytes(data))
                sent += 1
                if progress and sent % 200 == 0:
                    done = f'{(t - t0) / 1e9:8.2f} / {span / 1e9:.2f} s'
                    print(f'\r[replay] {done}  {sent} messages',
                          end='', file=sys.stderr, flush=True)
            if not loop:
                break
        if progress:
            print(file=sys.stderr)
        return sent


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    argv = rclpy.utilities.remove_ros_args(argv)
    ap = argparse.ArgumentParser(prog='ros2 run backhoe_bag replay',
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--rate', type=float, default=1.0)
    ap.add_argument('--start-offset', type=float, default=0.0)
    ap.add_argument('--loop', action='store_true')
    ap.add_argument('--topics', nargs='*')
    ap.add_argument('--remap', nargs='*', default=[], metavar='FROM:=TO')
    ap.add_argument('--clock', type=float, default=0.0, metavar='HZ')
    ap.add_argument('--wait', type=float, default=2.0, metavar='S',
                    help='wait up to S seconds for a subscriber on every topic before playing')
    args = ap.parse_args(argv)
    if args.rate <= 0:
        ap.error('--rate must be positive')
    try:
        remap = dict(r.split(':=', 1) for r in args.remap)
    except ValueError:
        ap.error('--remap takes FROM:=TO')
    try:
        msgs = load(args.bag, set(args.topics) if args.topics else None, args.start_offset)
    except BagError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 1
    rclpy.init()
    node = Player(msgs, remap, args.clock)
    print(f'replay: {len(msgs)} messages from {args.bag} at rate {args.rate:g}', flush=True)
    try:
        # Give subscribers the time to match before the first message: up to --wait s,
        # less once every topic has one.
        end = time.monotonic() + args.wait
        while time.monotonic() < end and not all(p.get_subscription_count()
                                                 for p in node.pubs.values()):
            time.sleep(0.02)
        time.sleep(0.1)
        n = node.play(args.rate, args.loop, progress=sys.stderr.isatty())
        print(f'replay: {n} messages played')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            node.destroy_node()
        except KeyboardInterrupt:  # a second Ctrl-C while closing: closing anyway
            pass
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
