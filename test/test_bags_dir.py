"""
The sessions in bags/.

A second reader accepts them, and the kinematics node fed their cylinder states gives back
the joint states they recorded.
"""
from __future__ import annotations

from pathlib import Path
import time

from backhoe_bag.writer import BagWriter
from backhoe_interfaces.msg import CylinderState
from backhoe_kinematics.node import CylinderToJoint
from backhoe_ros.names import CLOCK, CYLINDER_STATE, HAPTIC_ENABLE, JOINT_STATES
from conftest import REPLAY_WAIT, run_tool, wait_for
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parents[1]
BAGS = sorted(p.parent for p in (ROOT / 'bags').glob('*/metadata.yaml'))


def test_there_is_a_session():
    assert BAGS, 'bags/ holds no recorded session'


def _key(m) -> tuple:
    """Return a message's header stamp as (sec, nanosec)."""
    return m.header.stamp.sec, m.header.stamp.nanosec


def _messages(bag, topic):
    from mcap_ros2.reader import read_ros2_messages

    mcap = next(bag.glob('*.mcap'))
    return [m for m in read_ros2_messages(str(mcap)) if m.channel.topic == topic]


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_bag_is_read_by_mcap_ros2_and_rosbags(bag):
    from backhoe_bag.msgtypes import typestore
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    n_mcap = sum(1 for _ in read_ros2_messages(str(next(bag.glob('*.mcap')))))
    with AnyReader([bag], default_typestore=typestore()) as reader:
        n_rosbags = sum(1 for _ in reader.messages())
        assert reader.message_count == n_rosbags
    assert n_mcap == n_rosbags > 1000


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_replaying_cylinder_states_reproduces_the_recorded_joint_states(ros, bag):
    recorded = {_key(m.ros_msg): np.array(m.ros_msg.position)
                for m in _messages(bag, JOINT_STATES.root)}
    states = [m.ros_msg for m in _messages(bag, CYLINDER_STATE.root)]
    assert len(recorded) > 1000 and len(states) > 1000
    node = ros.add(CylinderToJoint(context=ros.context))
    probe = ros.add(Node('bag_probe', context=ros.context))
    pub = probe.create_publisher(CylinderState, CYLINDER_STATE.root, 100)
    got = {}
    probe.create_subscription(JointState, JOINT_STATES.root,
                              lambda m: got.__setitem__(_key(m), np.array(m.position)), 100)
    ros.start()
    assert wait_for(lambda: pub.get_subscription_count() > 0
                    and node.pub_joints.get_subscription_count() > 0)
    keys = [(s.header.stamp.sec, s.header.stamp.nanosec) for s in states if
            (s.header.stamp.sec, s.header.stamp.nanosec) in recorded][::4]
    by_key = {(s.header.stamp.sec, s.header.stamp.nanosec): s for s in states}
    for i, k in enumerate(keys):
        src = by_key[k]
        msg = CylinderState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = k
        msg.length, msg.velocity, msg.force = list(src.length), list(src.velocity), list(src.force)
        pub.publish(msg)
        wait_for(lambda: len(got) >= i - 3, timeout=60)
    assert wait_for(lambda: len(got) == len(keys), timeout=60), (len(got), len(keys))
    err = max(float(np.max(np.abs(got[k] - recorded[k]))) for k in keys)
    assert err < 1e-9


def test_replay_keeps_the_recorded_timing(ros, tmp_path):
    """
    10 ms apart in the bag, 10 ms apart again when replayed.

    The schedule is the bag's (how close each message comes to it is make bench's, not a
    test's).
    """
    from rclpy.serialization import serialize_message

    bag = BagWriter(tmp_path / 'timing', flush_period=0.0)
    bag.add_topic(CYLINDER_STATE.root, 'backhoe_interfaces/msg/CylinderState', '')
    n, spacing = 150, 10_000_000
    for k in range(n):
        m = CylinderState()
        m.header.stamp.sec = k
        bag.write(CYLINDER_STATE.root, serialize_message(m), 1_000_000_000 + k * spacing)
    bag.close()
    got = {}
    probe = ros.add(Node('timing_probe', context=ros.context))
    probe.create_subscription(CylinderState, CYLINDER_STATE.root,
                              lambda m: got.__setitem__(m.header.stamp.sec, time.perf_counter()),
                              200)
    ros.start()

    code, out = run_tool(ros, 'backhoe_bag', 'replay', str(tmp_path / 'timing'), *REPLAY_WAIT)
    assert code == 0, out
    assert wait_for(lambda: len(got) >= n - 1, timeout=60), (len(got), out)
    ks = sorted(got)
    # The replay runs on the bag's schedule (absolute times, not sleeps that add up): a
    # late message does not delay the next ones.  So the span is the bag's, however busy
    # the machine, but for the delivery delay of its first and last message.
    span = got[ks[-1]] - got[ks[0]]
    recorded = (ks[-1] - ks[0]) * spacing * 1e-9
    assert recorded - 0.25 < span < recorded + 0.25, (span, recorded)
    dt = np.diff([got[k] for k in ks]) / np.diff(ks)
    assert abs(np.median(dt) - spacing * 1e-9) < 0.002, np.percentile(dt, [10, 50, 90])


def test_replay_options_rate_filter_remap_offset_and_clock(ros, tmp_path):
    """
    --rate 2 halves the spacing.

    --topics keeps one topic; --remap renames it; --start-offset skips the start; --clock
    publishes the bag's time.
    """
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool

    bag = BagWriter(tmp_path / 'opts', flush_period=0.0)
    bag.add_topic(CYLINDER_STATE.root, 'backhoe_interfaces/msg/CylinderState', '')
    bag.add_topic(HAPTIC_ENABLE.root, 'std_msgs/msg/Bool', '')
    for k in range(100):
        m = CylinderState()
        m.header.stamp.sec = k
        t = 1_000_000_000 + k * 20_000_000
        bag.write(CYLINDER_STATE.root, serialize_message(m), t)
        bag.write(HAPTIC_ENABLE.root, serialize_message(Bool(data=True)), t + 1)
    bag.close()
    got, clock, other = {}, [], []
    probe = ros.add(Node('opts_probe', context=ros.context))
    probe.create_subscription(CylinderState, '/replayed/state',
                              lambda m: got.__setitem__(m.header.stamp.sec, time.perf_counter()),
                              200)
    probe.create_subscription(Clock, CLOCK.name, clock.append, 200)
    probe.create_subscription(Bool, HAPTIC_ENABLE.root, other.append, 200)
    ros.start()

    code, out = run_tool(ros, 'backhoe_bag', 'replay', str(tmp_path / 'opts'), '--rate', '2',
                         *REPLAY_WAIT, '--topics', CYLINDER_STATE.root,
                         '--remap', f'{CYLINDER_STATE.root}:=/replayed/state',
                         '--start-offset', '0.5', '--clock', '100')
    assert code == 0, out
    assert wait_for(lambda: len(got) >= 74, timeout=60), (len(got), out)
    assert min(got) == 25  # 0.5 s of 20 ms steps skipped
    assert not other  # filtered out
    ks = sorted(got)
    dt = np.median(np.diff([got[k] for k in ks]) / np.diff(ks))
    assert abs(dt - 0.010) < 5e-4  # 20 ms at rate 2
    assert clock and clock[0].clock.sec == 1


def test_plot_thins_a_long_session_to_a_fixed_number_of_points():
    """
    An hour's bag is plotted from at most max_points messages a topic (memory bounded).

    Spread over the whole session.
    """
    from backhoe_bag.plot import series
    from backhoe_bag.reader import bag_topics

    bag = ROOT / 'bags' / 'dig_cycle_teleop_jd47'
    counts = {t: n for t, (_, _, n) in bag_topics(bag).items()}
    full, thin = series(bag), series(bag, max_points=100)
    assert set(series(bag, {JOINT_STATES.root})) == {JOINT_STATES.root}
    assert sum(counts.values()) > 5000
    for topic, n in counts.items():
        if n == 0:
            assert topic not in full
            continue
        assert len(full[topic][1]) == n
        assert (len(thin[topic][1]) == n) if n <= 100 else (50 <= len(thin[topic][1]) <= 100)
        assert thin[topic][0][-1] > 0.9 * full[topic][0][-1]  # to the end of the session
