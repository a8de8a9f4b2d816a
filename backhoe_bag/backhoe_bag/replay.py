"""
``ros2 run backhoe_bag replay <bag>``: republish a bag with its timing and QoS.

Options: --rate (playback speed factor), --start-offset (s into the bag), --loop,
--topics (only these), --remap FROM:=TO, --clock HZ (publish /clock with the bag's time),
--wait S (for subscribers, before the first message).
The bytes are republished as recorded (raw), streamed from the files in their order
(the recorder writes as messages arrive, so in time order): memory stays flat however
long the bag.  Topics whose type this machine does not know are skipped with a warning.
A progress line is shown on a terminal.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from backhoe_ros.messages import message_class
from backhoe_ros.names import CLOCK
from backhoe_ros.spin import shutdown
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
import yaml

from .errors import BagError
from .reader import bag_messages, bag_topics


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


def stream(bag: Path, topics=None, start_offset=0.0):
    """
    Yield (log_time ns, topic, data) of the chosen topics, from start_offset s on.

    The offset counts from the first chosen message.
    """
    t_from = None
    for topic, _, t, data, _ in bag_messages(bag):
        if topics is not None and topic not in topics:
            continue
        if t_from is None:
            t_from = t + int(start_offset * 1e9)
        if t >= t_from:
            yield t, topic, data


class Player(Node):
    def __init__(self, bag, topics, start_offset, remap, clock_hz, **kwargs):
        super().__init__('backhoe_replay', **kwargs)
        self.bag, self.topics, self.start_offset = bag, topics, start_offset
        self.pubs, self.skipped = {}, set()
        self.count = 0
        for topic, (typ, qos, n) in bag_topics(bag).items():
            if topics is not None and topic not in topics:
                continue
            self.count += n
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

            self.clock_pub = self.create_publisher(Clock, CLOCK.name, 10)
            self.clock_period = 1e9 / clock_hz

    def play(self, rate=1.0, loop=False, progress=False) -> int:
        from rosgraph_msgs.msg import Clock

        sent = 0
        while True:
            t0 = None
            start = time.perf_counter()
            next_clock = 0.0
            for t, topic, data in stream(self.bag, self.topics, self.start_offset):
                t0 = t if t0 is None else t0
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
                    print(f'\r[replay] {(t - t0) / 1e9:8.2f} s  {sent} / {self.count} messages',
                          end='', file=sys.stderr, flush=True)
            if not loop or t0 is None:
                break
        if progress:
            print(file=sys.stderr)
        return sent


def _parser() -> argparse.ArgumentParser:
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
    return ap


def _wait_for_subscribers(node: Player, seconds: float) -> None:
    """Give subscribers the time to match: up to seconds, less once every topic has one."""
    end = time.monotonic() + seconds
    while time.monotonic() < end and not all(p.get_subscription_count()
                                             for p in node.pubs.values()):
        time.sleep(0.02)
    time.sleep(0.1)


def _wait_for_acknowledgements(node: Player) -> None:
    """
    Let the last messages reach the subscribers before the node goes.

    A reliable one's copy may still be on its way when play returns.  2 s in all over
    the topics: Fast DDS acknowledges at its heartbeats, seconds apart, so this mostly
    ends at the 2 s, the messages there.
    """
    end = time.monotonic() + 2.0
    for p in node.pubs.values():
        p.wait_for_all_acked(Duration(seconds=max(end - time.monotonic(), 0.0)))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = _parser()
    args = ap.parse_args(rclpy.utilities.remove_ros_args(argv))
    if args.rate <= 0:
        ap.error('--rate must be positive')
    try:
        remap = dict(r.split(':=', 1) for r in args.remap)
    except ValueError:
        ap.error('--remap takes FROM:=TO')
    topics = set(args.topics) if args.topics else None
    rclpy.init()
    try:
        node = Player(args.bag, topics, args.start_offset, remap, args.clock)
    except BagError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        shutdown()
        return 1
    except KeyboardInterrupt:  # Ctrl-C before anything was played
        shutdown()
        return 0
    print(f'replay: {node.count} messages from {args.bag} at rate {args.rate:g}', flush=True)
    try:
        _wait_for_subscribers(node, args.wait)
        n = node.play(args.rate, args.loop, progress=sys.stderr.isatty())
        _wait_for_acknowledgements(node)
        print(f'replay: {n} messages played')
    except BagError as exc:  # damaged further on: what was readable has been played
        print(f'replay: {exc}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # Ctrl-C shut the context down under a publish or a graph query
        if rclpy.ok():
            raise
    finally:
        try:
            node.destroy_node()
        except KeyboardInterrupt:  # a second Ctrl-C while closing: closing anyway
            pass
        shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
