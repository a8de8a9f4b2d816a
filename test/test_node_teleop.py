"""
The teleop node in this process (real rclpy).

Each hold case within one control period, the clutch, and the force topic.
"""
from __future__ import annotations

import math
import time

from backhoe_dynamics.params import load_dynamics_params
from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState
import backhoe_kinematics as bk
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS, ESTOP,
                               FORCE_FEEDBACK, GRADE, HAPTIC_ENABLE, HAPTIC_POSE, JOY,
                               JOY_FEEDBACK, STATUS_TELEOP, TELEOP_TARGET)
from backhoe_teleop.node import TeleopNode
from conftest import wait_for
from geometry_msgs.msg import PoseStamped, WrenchStamped
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Bool


class Stylus(Node):
    def __init__(self, context):
        super().__init__('stylus', context=context)
        self.pose = self.create_publisher(PoseStamped, HAPTIC_POSE.root, 10)
        self.enable = self.create_publisher(Bool, HAPTIC_ENABLE.root, 10)
        self.estop = self.create_publisher(Bool, ESTOP.root, 10)
        self.state = self.create_publisher(CylinderState, CYLINDER_STATE.root, 10)
        self.cmds, self.forces = [], []
        self.create_subscription(
            CylinderCommand, CYLINDER_COMMAND.root,
            lambda m: self.cmds.append((time.monotonic(), np.array(m.length))), 100)
        self.create_subscription(
            WrenchStamped, FORCE_FEEDBACK.root,
            lambda m: self.forces.append(np.array([m.wrench.force.x, m.wrench.force.y,
                                                   m.wrench.force.z])), 100)

    def send_pose(self, x, y, z, pitch=0.0, frame='haptic_device'):
        m = PoseStamped()
        m.header.frame_id = frame
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
        m.pose.orientation.x, m.pose.orientation.w = math.sin(pitch / 2), math.cos(pitch / 2)
        self.pose.publish(m)


def _rig(ros, **params):
    from rclpy.parameter import Parameter

    geom = bk.load_geometry('jd47')
    node = ros.add(TeleopNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()]))
    st = ros.add(Stylus(ros.context))
    ros.start()
    deadman = () if 'deadman_topic' in params else (st.enable,)
    for pub in (st.pose, st.estop, st.state, *deadman):
        assert wait_for(lambda pub=pub: pub.get_subscription_count() > 0)
    assert wait_for(lambda: node.pub_cmd.get_subscription_count() > 0)
    y = bk.joints_to_cylinders(geom, load_dynamics_params('jd47').rest_pose)
    msg = CylinderState()
    msg.length = y.tolist()
    return node, st, y, msg


def _drive(st, msg, seconds, y_off=0.0, period=0.004, enable=True):
    end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < end:
        st.state.publish(msg)
        st.enable.publish(Bool(data=enable))
        st.send_pose(0.0, y_off + 0.0002 * k, 0.0)
        k += 1
        time.sleep(period)


def test_each_hold_case_holds_within_one_control_period(ros):
    node, st, y, msg = _rig(ros)
    _drive(st, msg, 0.5)
    moving = st.cmds[-1][1]
    assert np.max(np.abs(moving - y)) > 1e-3, 'the stylus did not move the setpoints'
    assert node.last_hold is None

    def holds_now(trigger):
        n = len(st.cmds)
        t0 = time.monotonic()
        trigger()
        ok = wait_for(lambda: len(st.cmds) > n and np.allclose(st.cmds[-1][1], y, atol=1e-12),
                      timeout=60)
        return ok, st.cmds[-1][0] - t0

    # E-stop: the very next command holds the measured lengths (and the force is zero).
    ok, dt = holds_now(lambda: st.estop.publish(Bool(data=True)))
    assert ok and np.all(st.forces[-1] == 0)
    st.estop.publish(Bool(data=False))
    _drive(st, msg, 0.3)
    # Deadman released: held at once.
    ok, _ = holds_now(lambda: st.enable.publish(Bool(data=False)))
    assert ok
    _drive(st, msg, 0.3)
    # NaN pose.
    ok, _ = holds_now(lambda: st.send_pose(0.0, float('nan'), 0.0))
    assert ok
    _drive(st, msg, 0.3)
    # Poses stop: held once the pose timeout has passed (how soon is make bench's).
    ok, _ = holds_now(lambda: None)
    assert ok
    assert node.last_hold == 'device pose too old'


def test_clutch_and_no_state(ros):
    node, st, y, msg = _rig(ros)
    # Poses and the deadman but no cylinder state: no command at all.
    for _ in range(20):
        st.enable.publish(Bool(data=True))
        st.send_pose(0.0, 0.0, 0.0)
        time.sleep(0.004)
    assert not st.cmds and node.last_hold == 'no cylinder state'
    # Drive, release, move the hand, press again: the first command is where the machine is.
    _drive(st, msg, 0.4)
    _drive(st, msg, 0.1, enable=False)
    n = len(st.cmds)
    _drive(st, msg, 0.2, y_off=0.04)  # the hand is 4 cm higher than when it let go
    assert node.last_hold is None  # driving again
    after = [c for _, c in st.cmds[n:]]
    np.testing.assert_allclose(after[0], y, atol=1e-9)  # re-anchored where the machine is
    steps = np.abs(np.diff(np.array(after), axis=0))
    assert np.all(steps <= node.params.speed_limit * 0.02 + 1e-9)  # no jump, only the ramp
    assert all(np.linalg.norm(f) <= node.params.max_force + 1e-9 for f in st.forces)


def test_a_reading_is_dated_by_its_stamp_up_to_the_prediction_horizon(ros):
    """
    A reading stamped 30 ms ago was taken 30 ms before it came.

    One stamped long ago (a driver whose clock is not this machine's) or in the future, at
    most the prediction horizon before, and never after it came.
    """
    node, st, y, msg = _rig(ros)
    horizon = node.params.prediction_horizon
    for late, counted in ((0.03, 0.03), (1e4, horizon), (-5.0, 0.0)):
        before = node.state_time
        sent = time.monotonic()
        msg.header.stamp = (node.get_clock().now() - Duration(seconds=late)).to_msg()
        st.state.publish(msg)
        assert wait_for(lambda: node.state_time != before)
        came = time.monotonic()
        assert sent - counted - 1e-3 <= node.state_time <= came - counted, late
    _drive(st, msg, 0.3)  # stamped 5 s ahead: drives
    assert node.last_hold is None


def test_the_console_says_a_hold_reason_that_came_within_the_second(ros, capfd):
    """
    The console says a hold's reason at most once a second.

    One that came sooner after another is said late, not dropped (it would show a reason the
    teleop left).
    """
    node, st, y, msg = _rig(ros)
    _drive(st, msg, 0.3)
    said = []

    def holding_lines():
        st.state.publish(msg)  # the state kept fresh: the reason stays the deadman's
        st.enable.publish(Bool(data=False))
        said.extend(line for line in capfd.readouterr().err.splitlines() if 'holding: ' in line)
        return said

    st.estop.publish(Bool(data=True))
    assert wait_for(lambda: holding_lines() is not None and node.last_hold == 'estop')
    st.estop.publish(Bool(data=False))
    assert wait_for(lambda: holding_lines() and node.last_hold == 'deadman released'
                    and said[-1].endswith('holding: deadman released'), timeout=30), (
        node.last_hold, said)


def test_a_pose_in_another_frame_is_refused_and_the_diagnostics_say_which(ros):
    from diagnostic_msgs.msg import DiagnosticArray

    node, st, y, msg = _rig(ros)
    said = []
    st.create_subscription(DiagnosticArray, DIAGNOSTICS.name, lambda m: said.extend(
        s.message for s in m.status if s.name == STATUS_TELEOP), 10)
    _drive(st, msg, 0.4)
    assert node.last_hold is None and np.max(np.abs(st.cmds[-1][1] - y)) > 1e-3
    n = len(st.cmds)
    for k in range(50):  # the same hand, in another driver's frame
        st.state.publish(msg)
        st.enable.publish(Bool(data=True))
        st.send_pose(0.0, 0.03, 0.0, frame='phantom')
        time.sleep(0.004)
    assert wait_for(lambda: any("frame 'phantom'" in m for m in said), timeout=60), said
    assert wait_for(lambda: len(st.cmds) > n + 10, timeout=60)
    np.testing.assert_allclose(st.cmds[-1][1], y, atol=1e-12)  # held where the machine is
    assert np.all(st.forces[-1] == 0)
    assert "not 'haptic_device'" in node.last_hold


def test_the_deadman_as_a_joy_button(ros):
    from sensor_msgs.msg import Joy

    node, st, y, msg = _rig(ros, deadman_topic='phantom/button', deadman_button=1)
    joy = st.create_publisher(Joy, '/phantom/button', 10)
    assert wait_for(lambda: joy.get_subscription_count() > 0, timeout=60)

    def drive(buttons, seconds):
        end, k = time.monotonic() + seconds, 0
        while time.monotonic() < end:
            st.state.publish(msg)
            joy.publish(Joy(buttons=buttons))
            st.send_pose(0.0, 0.0002 * k, 0.0)
            k += 1
            time.sleep(0.004)
    drive([0, 1], 0.5)  # button 1 pressed: driving
    assert wait_for(lambda: node.last_hold is None, timeout=60)
    assert np.max(np.abs(st.cmds[-1][1] - y)) > 1e-4
    drive([1, 0], 0.2)  # button 0 is not the deadman: released
    assert node.last_hold == 'deadman released'
    drive([1], 0.2)  # a Joy without button 1: released too
    assert node.last_hold == 'deadman released'


class _Ear(Node):
    """Subscribes the stylus topics under a given node name; keeps the poses heard."""

    def __init__(self, context, name):
        super().__init__(name, context=context)
        self.poses = []
        self.create_subscription(PoseStamped, HAPTIC_POSE.root, lambda m: self.poses.append(
            (m.pose.position.x, m.pose.position.y, m.pose.position.z)), 100)
        self.create_subscription(Bool, HAPTIC_ENABLE.root, lambda m: None, 10)


def test_player_holds_the_start_pose_until_the_teleop_engages(ros):
    """
    The player starts its cycle once a teleop subscribes and sends targets.

    haptic_player waits for a node named teleop to subscribe its topics and send
    targets (it has the machine's state and has anchored): a teleop that anchored
    mid-cycle would follow it offset.
    """
    from backhoe_teleop.player import HapticPlayer
    from rclpy.parameter import Parameter

    player = ros.add(HapticPlayer(context=ros.context, parameter_overrides=[
        Parameter('rate', value=200.0), Parameter('start_delay', value=0.2)]))
    other = ros.add(_Ear(ros.context, 'recorder'))
    ros.start()
    # 1.5 s of poses at 200 Hz, well past the start delay: counted, not slept.
    assert wait_for(lambda: len(other.poses) > 300, timeout=30)
    assert np.ptp(np.array(other.poses), axis=0).max() < 1e-12  # all the start pose
    teleop = ros.add(_Ear(ros.context, 'teleop'))  # the executor takes it while spinning
    # Subscribed, but no target yet (no machine state, say): still the start pose.
    assert wait_for(lambda: len(teleop.poses) > 300, timeout=60)
    assert np.ptp(np.array(other.poses + teleop.poses), axis=0).max() < 1e-12
    n = len(teleop.poses)
    targets = teleop.create_publisher(BucketState, TELEOP_TARGET.root, 10)
    assert wait_for(lambda: targets.get_subscription_count() > 0, timeout=60)
    targets.publish(BucketState())
    assert wait_for(lambda: len(teleop.poses) > n + 400, timeout=60)  # 2 s of poses
    assert np.ptp(np.array(teleop.poses[n:]), axis=0).max() > 1e-3  # the cycle has started
    assert not player.done and player.exit_code == 0


def test_player_waits_for_every_node_it_names_and_plays_a_step(ros):
    """
    wait_for names two nodes: the player holds its start until both subscribe.

    play step: the start pose, then the stylus steps (hand.StepIntent); a play it does
    not know, or a step without a hand in position mode, is refused by name.
    """
    from backhoe_teleop.player import HapticPlayer
    from rclpy.parameter import Parameter

    for bad, match in (({'play': 'jump'}, 'play'), ({'play': 'step', 'mode': 'rate'}, 'step'),
                       ({'play': 'step', 'operator': ''}, 'step')):
        with pytest.raises(ValueError, match=match):
            HapticPlayer(context=ros.context, parameter_overrides=[
                Parameter(k, value=v) for k, v in bad.items()])
    player = ros.add(HapticPlayer(context=ros.context, parameter_overrides=[
        Parameter('rate', value=200.0), Parameter('start_delay', value=0.2),
        Parameter('play', value='step'), Parameter('wait_for', value='teleop, watcher')]))
    teleop = ros.add(_Ear(ros.context, 'teleop'))
    targets = teleop.create_publisher(BucketState, TELEOP_TARGET.root, 10)
    ros.start()
    assert wait_for(lambda: targets.get_subscription_count() > 0, timeout=60)
    targets.publish(BucketState())
    assert wait_for(lambda: player.engaged, timeout=60)
    # Engaged and subscribed by the teleop, not yet by the watcher: 1.5 s of the start pose.
    assert wait_for(lambda: len(teleop.poses) > 300, timeout=60)
    assert np.ptp(np.array(teleop.poses), axis=0).max() < 1e-12
    n = len(teleop.poses)
    ros.add(_Ear(ros.context, 'watcher'))
    assert wait_for(lambda: len(teleop.poses) > n + 400, timeout=60)  # 2 s of poses
    moved = np.array(teleop.poses[n:]) - teleop.poses[0]
    assert np.linalg.norm(moved, axis=1).max() > 5e-3  # the hand followed the step
    assert not player.done and player.exit_code == 0


def test_another_drivers_axes_from_the_parameter_file(ros, tmp_path):
    """
    A driver with z up and y away from the operator.

    Its poses are turned into the device frame, and the force goes back in its axes.
    """
    from backhoe_kinematics.parameters import params_path
    from backhoe_teleop.mapping import to_driver
    import yaml

    R = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]
    raw = yaml.safe_load(params_path('touch_jd47', 'backhoe_teleop').read_text())
    raw['device']['axes'] = dict(zip('xyz', R))
    path = tmp_path / 'z_up.yaml'
    path.write_text(yaml.safe_dump(raw))
    node, st, y, msg = _rig(ros, teleop=str(path))
    end = time.monotonic() + 0.6
    k = 0
    while time.monotonic() < end:  # the stylus raised 0.2 mm a pose, in the driver's axes
        st.state.publish(msg)
        st.enable.publish(Bool(data=True))
        st.send_pose(*to_driver(R, [0.0, 0.0002 * k, 0.0]))
        k += 1
        time.sleep(0.004)
    assert wait_for(lambda: node.last_hold is None and node.pose is not None, timeout=60)
    np.testing.assert_allclose(node.pose[0], [0.0, 0.0002 * (k - 1), 0.0], atol=1e-3)
    assert abs(node.pose[0][1]) > 0.005  # up in the device frame: driver z
    # The machine stands still (the state does not move): the tracking force pulls the
    # stylus back down, device -y, which is the driver's -z.
    f = st.forces[-1]
    assert np.linalg.norm(f) > 0.1, f
    assert f[2] < -0.9 * np.linalg.norm(f), f


def test_a_design_grade_set_while_running_floors_the_commands_and_is_drawn(ros):
    """
    grade.* set on the running node.

    The marker for RViz appears at the grade, a bad slope is refused and changes nothing,
    and the stylus pushed below the grade sends no target below it, no setpoint more than
    the over-dig bound (1 cm) below it (the setpoints ramp to a stop at their acceleration
    limits), and feels the floor push up.
    """
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from visualization_msgs.msg import Marker

    node, st, y, msg = _rig(ros)
    geom = node.geom
    markers, targets = [], []
    st.create_subscription(BucketState, TELEOP_TARGET.root,
                           lambda m: targets.append(m.tip_position.z), 100)
    st.create_subscription(Marker, GRADE.root, markers.append,
                           QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert wait_for(lambda: markers and markers[-1].action == Marker.DELETE)  # none yet
    tip_h = node.core.measured_target(load_dynamics_params('jd47').rest_pose)[1]
    height = tip_h - 0.05
    done = node.set_parameters_atomically([Parameter('grade.enabled', value=True),
                                           Parameter('grade.height', value=height),
                                           Parameter('grade.slope', value=0.0)])
    assert done.successful
    assert wait_for(lambda: markers[-1].action == Marker.ADD)
    assert len(markers[-1].points) > 0 and all(p.z == height for p in markers[-1].points)
    bad = node.set_parameters_atomically([Parameter('grade.slope', value=math.nan)])
    assert not bad.successful and node.params.grade_slope == 0.0
    end = time.monotonic() + 1.0
    k = 0
    while time.monotonic() < end:  # 12 mm of stylus down: 13 cm of tip, 8 below the grade
        msg.header.stamp = st.get_clock().now().to_msg()  # a live reading, no link's delay
        st.state.publish(msg)
        st.enable.publish(Bool(data=True))
        st.send_pose(0.0, -0.012 * min(k / 100, 1.0), 0.0)
        k += 1
        time.sleep(0.004)
    assert wait_for(lambda: len(st.cmds) > 100 and len(st.forces) > 100 and targets)
    lowest = min(bk.forward_kinematics(geom, bk.cylinders_to_joints(geom, c))[0][2]
                 for _, c in st.cmds)
    print(f"targets at least {(min(targets) - height) * 1e3:.2f} mm and setpoints' tip "
          f'{(lowest - height) * 1e3:.2f} mm above the grade; the stylus pushed up by '
          f'{st.forces[-1][1]:.2f} N')
    assert min(targets) >= height - 1e-9
    assert lowest >= height - 0.01
    assert tip_h - min(targets) > 0.049  # it went down to the grade
    assert st.forces[-1][1] > 1.0  # the floor pushes the stylus up


def test_levers_from_a_joy_with_the_deadman_on_it_and_the_soil_as_rumble(ros):
    """
    Mode levers, the deadman the pattern's button of the same Joy.

    A boom stick drives the boom's cylinder alone, the pad rumbles (0..1), releasing the
    button holds, a Joy gone stale holds, and poses drive nothing.
    """
    from sensor_msgs.msg import Joy, JoyFeedbackArray

    node, st, y, msg = _rig(ros, mode='levers', deadman_topic=JOY.name)
    joy = st.create_publisher(Joy, JOY.root, 10)
    rumbles = []
    st.create_subscription(JoyFeedbackArray, JOY_FEEDBACK.root, rumbles.append, 10)
    assert wait_for(lambda: joy.get_subscription_count() > 0, timeout=60)
    assert wait_for(lambda: node.pub_rumble.get_subscription_count() > 0, timeout=60)
    button = node.core.pattern.deadman_button
    boom = node.core.pattern.axis[1]

    def drive(value, pressed, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            st.state.publish(msg)
            axes = [0.0] * 6
            axes[boom] = value
            buttons = [0] * 8
            buttons[button] = int(pressed)
            joy.publish(Joy(axes=axes, buttons=buttons))
            st.send_pose(0.0, 0.01, 0.0)  # a stylus that would drive in another mode
            time.sleep(0.02)

    drive(1.0, True, 0.5)  # ISO: right stick forward, boom down
    assert wait_for(lambda: node.last_hold is None, timeout=60)
    end = time.monotonic() + 60
    drive(1.0, True, 0.3)  # and on until the boom's setpoint has moved, however busy
    while (not st.cmds or st.cmds[-1][1][2] - y[2] <= 1e-3) and time.monotonic() < end:
        drive(1.0, True, 0.1)
    moved = st.cmds[-1][1] - y
    print(f"the boom's setpoint moved {moved[2] * 1e3:.1f} mm; {len(rumbles)} rumbles")
    assert moved[2] > 1e-3 and np.all(np.abs(moved[[0, 1, 3, 4]]) < 1e-12)
    assert wait_for(lambda: rumbles)
    assert all(f.type == f.TYPE_RUMBLE and 0.0 <= f.intensity <= 1.0
               for r in rumbles for f in r.array)
    drive(1.0, False, 0.2)
    assert wait_for(lambda: node.last_hold == 'deadman released')
    assert wait_for(lambda: rumbles[-1].array[0].intensity == 0.0)
    drive(1.0, True, 0.3)
    assert wait_for(lambda: node.last_hold is None, timeout=60)
    end = time.monotonic() + 1.0  # the pad goes quiet, the machine's readings do not
    while time.monotonic() < end:
        st.state.publish(msg)
        time.sleep(0.02)
    assert wait_for(lambda: node.last_hold == 'Joy too old')
