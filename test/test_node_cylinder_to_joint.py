"""
The cylinder_to_joint node, real rclpy over Fast DDS in this process, no launch files.

Each test has its own context on its own ROS_DOMAIN_ID (conftest.RosEnv); a test node
publishes CylinderState and checks what comes back against the ROS-free core.
"""
from __future__ import annotations

import math

from backhoe_interfaces.msg import BucketState, CylinderState
import backhoe_kinematics as bk
from backhoe_kinematics.figure import stick_figure
from backhoe_kinematics.node import CylinderToJoint
from backhoe_kinematics.sensing import arm_state
from backhoe_ros.names import (BUCKET_POSE, BUCKET_STATE, CYLINDER_STATE, DIAGNOSTICS,
                               JOINT_STATES, MARKERS)
from conftest import stroke_samples, wait_for
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray


class Probe(Node):
    """Publishes cylinder states; keeps everything the node publishes, by stamp."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.pub = self.create_publisher(CylinderState, CYLINDER_STATE.root, 10)
        self.joints, self.bucket, self.pose, self.markers, self.diags = {}, {}, {}, [], []
        self.create_subscription(JointState, JOINT_STATES.root,
                                 lambda m: self.joints.__setitem__(m.header.stamp.sec, m), 100)
        self.create_subscription(BucketState, BUCKET_STATE.root,
                                 lambda m: self.bucket.__setitem__(m.header.stamp.sec, m), 100)
        self.create_subscription(PoseStamped, BUCKET_POSE.root,
                                 lambda m: self.pose.__setitem__(m.header.stamp.sec, m), 100)
        self.create_subscription(MarkerArray, MARKERS.root, self.markers.append, 10)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name,
                                 lambda m: self.diags.append(m.status[0]), 100)

    def send(self, key, length, velocity=(0.0,) * 5, force=(0.0,) * 5):
        msg = CylinderState()
        msg.header.stamp.sec = int(key)
        msg.length = [float(v) for v in length]
        msg.velocity = [float(v) for v in velocity]
        msg.force = [float(v) for v in force]
        self.pub.publish(msg)

    def connected(self):
        return self.pub.get_subscription_count() > 0


def _start(ros, geometry='jd47', **params):
    overrides = [Parameter('geometry', value=geometry)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    node = ros.add(CylinderToJoint(context=ros.context, parameter_overrides=overrides))
    probe = ros.add(Probe(ros.context))
    ros.start()
    assert wait_for(probe.connected), "probe never matched the node's subscription"
    for pub in (node.pub_joints, node.pub_bucket, node.pub_pose, node.pub_markers, node.pub_diag):
        assert wait_for(lambda: pub.get_subscription_count() > 0), f'{pub.topic_name} not matched'
    return node, probe


def _send_and_wait(node, probe, rows, rng):
    sent = {}
    for k, y in enumerate(rows, start=1):
        yd = rng.normal(scale=0.05, size=5)
        f = rng.normal(scale=1e4, size=5)
        probe.send(k, y, yd, f)
        sent[k] = (y, yd, f)
        # Keep at most a few in flight: the queues are 10 deep (KEEP_LAST).
        wait_for(lambda: len(probe.joints) >= k - 4, timeout=60)
    ok = wait_for(lambda: len(probe.joints) == len(rows) and len(probe.bucket) == len(rows)
                  and len(probe.pose) == len(rows), timeout=5)
    assert ok, (len(rows), len(probe.joints), len(probe.bucket), len(probe.pose), node.received,
                node.dropped, node.last_drop)
    return sent


@pytest.mark.parametrize('machine', ['jd47', 'bobcat435'])
def test_outputs_equal_the_core(ros, machine):
    geom = bk.load_geometry(machine)
    node, probe = _start(ros, machine)
    rng = np.random.default_rng(3)
    rows = stroke_samples(geom, n_grid=2, n_swing=3, n_random=60, seed=3)
    sent = _send_and_wait(node, probe, rows, rng)
    for k, (y, yd, f) in sent.items():
        ref = arm_state(geom, y, yd, f)
        js, bs, ps = probe.joints[k], probe.bucket[k], probe.pose[k]
        assert list(js.name) == list(bk.JOINT_NAMES)
        np.testing.assert_allclose(js.position, ref.theta, rtol=0, atol=1e-12)
        np.testing.assert_allclose(js.velocity, ref.theta_dot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(js.effort, ref.tau, rtol=1e-12, atol=1e-9)
        tip = [bs.tip_position.x, bs.tip_position.y, bs.tip_position.z]
        np.testing.assert_allclose(tip, ref.tip, atol=1e-12)
        assert bs.bucket_angle == pytest.approx(ref.phi, abs=1e-12)
        np.testing.assert_allclose([bs.tip_velocity.x, bs.tip_velocity.y, bs.tip_velocity.z],
                                   ref.tip_velocity, atol=1e-12)
        np.testing.assert_allclose([bs.tip_force.x, bs.tip_force.y, bs.tip_force.z],
                                   ref.tip_force, rtol=1e-9, atol=1e-6)
        assert ps.header.frame_id == 'backhoe_base' == js.header.frame_id
        np.testing.assert_allclose([ps.pose.position.x, ps.pose.position.y, ps.pose.position.z],
                                   tip)
        q = np.array([ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z,
                      ps.pose.orientation.w])
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
        x4 = _rotate(q, np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(x4, ref.R04[:, 0], atol=1e-12)
    assert node.dropped == dict.fromkeys(node.dropped, 0)


def _rotate(q, v):
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def test_velocity_and_tip_force_mean_what_they_say(ros):
    """
    Joint rates integrate to the next pose.

    Cylinder forces that hold a known force at the tip (tau = Jv^T F, eqs.  44-89 inverted
    by hand) give that force back.
    """
    geom = bk.load_geometry('jd47')
    node, probe = _start(ros)
    lo, hi = geom.joint_range
    th = 0.5 * (lo + hi)
    thd = np.array([0.1, -0.2, 0.3, -0.4])
    dt = 1e-6
    y0 = bk.joints_to_cylinders(geom, th)
    y1 = bk.joints_to_cylinders(geom, th + thd * dt)
    F0 = np.array([1500.0, -400.0, -3000.0])  # N at the tip
    tau = bk.jacobian(geom, th)[:3].T @ F0
    arm = bk.cylinder_moment_arms(geom, y0)
    f = np.array([tau[0] / (2 * arm[0]), tau[0] / (2 * arm[1]), tau[1] / arm[2],
                  tau[2] / arm[3], tau[3] / arm[4]])
    probe.send(1, y0, (y1 - y0) / dt, f)
    assert wait_for(lambda: 1 in probe.joints and 1 in probe.bucket)
    np.testing.assert_allclose(probe.joints[1].velocity, thd, atol=1e-5)
    np.testing.assert_allclose(probe.joints[1].effort, tau, rtol=1e-9, atol=1e-6)
    bs = probe.bucket[1]
    np.testing.assert_allclose([bs.tip_force.x, bs.tip_force.y, bs.tip_force.z], F0, atol=1e-6)
    tip_v = bk.jacobian(geom, th)[:3] @ thd
    np.testing.assert_allclose([bs.tip_velocity.x, bs.tip_velocity.y, bs.tip_velocity.z], tip_v,
                               atol=1e-5)


def _latest_diag(probe):
    return probe.diags[-1] if probe.diags else None


@pytest.mark.parametrize('corrupt, reason', [
    (lambda y, v, f: y.__setitem__(2, float('nan')), 'not_finite'),
    (lambda y, v, f: v.__setitem__(4, float('inf')), 'not_finite'),
    (lambda y, v, f: f.__setitem__(0, float('nan')), 'not_finite'),
    (lambda y, v, f: y.__setitem__(3, 2.0), 'out_of_stroke'),
    (lambda y, v, f: y.__setitem__(4, 0.01), 'out_of_stroke'),
    (lambda y, v, f: y.__setitem__(1, y[1] - 0.03), 'swing_disagree'),
])
def test_bad_message_is_dropped_and_the_node_goes_on(ros, corrupt, reason):
    geom = bk.load_geometry('jd47')
    node, probe = _start(ros)
    lo, hi = geom.joint_range
    good = bk.joints_to_cylinders(geom, 0.5 * (lo + hi))
    probe.send(1, good)
    assert wait_for(lambda: 1 in probe.joints)
    y, v, f = good.copy(), np.zeros(5), np.zeros(5)
    corrupt(y, v, f)
    probe.send(2, y, v, f)
    assert wait_for(lambda: node.dropped[reason] == 1)
    d = wait_for(lambda: next((s for s in reversed(probe.diags)
                               if s.level == DiagnosticStatus.ERROR), None))
    assert d is not None and reason in d.message
    values = {kv.key: kv.value for kv in d.values}
    assert values[f'dropped_{reason}'] == '1' and values['last_drop_reason'] == reason
    probe.send(3, good)  # still alive, still right
    assert wait_for(lambda: 3 in probe.joints)
    assert 2 not in probe.joints and 2 not in probe.bucket and 2 not in probe.pose
    np.testing.assert_allclose(probe.joints[3].position, bk.cylinders_to_joints(geom, good),
                               atol=1e-12)
    for m in list(probe.joints.values()):
        assert all(map(math.isfinite, [*m.position, *m.velocity, *m.effort]))


def test_length_just_past_a_stroke_end_is_taken_as_it_reads(ros):
    geom = bk.load_geometry('jd47')
    node, probe = _start(ros, sensor_overrange=0.002)
    c = geom.cylinders
    y = 0.5 * (c.min_length + c.max_length)
    y[:2] = bk.joints_to_cylinders(geom, 0.5 * np.add(*geom.joint_range))[:2]
    y[3] = c.max_length[3] + 0.001  # the rod pressed into its end stop
    probe.send(1, y)
    assert wait_for(lambda: 1 in probe.joints)
    theta = bk.cylinders_to_joints(geom, y, check=False)
    assert abs(theta[2] - bk.cylinders_to_joints(geom, np.minimum(y, c.max_length))[2]) > 1e-4
    np.testing.assert_allclose(probe.joints[1].position, theta, atol=1e-12)
    y[3] = c.max_length[3] + 0.003  # beyond the tolerance
    probe.send(2, y)
    assert wait_for(lambda: node.dropped['out_of_stroke'] == 1)


def test_stale_and_missing_input_are_reported(ros):
    geom = bk.load_geometry('jd47')
    node, probe = _start(ros, stale_timeout=0.1)
    first = wait_for(lambda: _latest_diag(probe))
    assert first.level == DiagnosticStatus.STALE and 'no cylinder state' in first.message
    lo, hi = geom.joint_range
    y = bk.joints_to_cylinders(geom, 0.5 * (lo + hi))
    for k in range(1, 31):
        probe.send(k, y)
        wait_for(lambda: k in probe.joints, timeout=60)
    assert wait_for(lambda: _latest_diag(probe).level == DiagnosticStatus.OK, timeout=60)
    n = len(probe.diags)
    # Stop publishing: STALE within a few timer periods of the timeout.
    d = wait_for(lambda: next((s for s in probe.diags[n:]
                               if s.level == DiagnosticStatus.STALE), None), timeout=1.0)
    assert d is not None and 'stale' in d.message


def test_markers_draw_the_arm(ros):
    geom = bk.load_geometry('jd47')
    node, probe = _start(ros, marker_rate=50.0)
    lo, hi = geom.joint_range
    th = lo + 0.3 * (hi - lo)
    probe.send(1, bk.joints_to_cylinders(geom, th))
    assert wait_for(lambda: probe.markers)
    arr = probe.markers[-1]
    arm = next(m for m in arr.markers if m.ns == 'arm')
    assert arm.header.frame_id == 'backhoe_base'
    pts = np.array([[p.x, p.y, p.z] for p in arm.points])
    np.testing.assert_allclose(pts, stick_figure(geom, th)['joints'], atol=1e-12)
    np.testing.assert_allclose(pts[-1], bk.forward_kinematics(geom, th)[0], atol=1e-12)
    cyl = next(m for m in arr.markers if m.ns == 'cylinders')
    ends = np.array([[p.x, p.y, p.z] for p in cyl.points]).reshape(5, 2, 3)
    # Each cylinder drawn pin to pin has the length the sensors read.
    np.testing.assert_allclose(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=-1),
                               bk.joints_to_cylinders(geom, th), atol=1e-12)


def test_malformed_geometry_parameter_is_a_clear_error(ros, tmp_path):
    bad = tmp_path / 'broken.yaml'
    bad.write_text('name: broken\ndh: {a: [1, 2]}\n')
    with pytest.raises(bk.ParameterError, match='broken.yaml'):
        CylinderToJoint(context=ros.context,
                        parameter_overrides=[Parameter('geometry', value=str(bad))])


def test_a_backlog_is_handled_in_one_wake_up(ros, geom):
    """
    Readings queued while the node could not run (a stall) are all handled.

    In order, by the first callback (endpoints.queued), not one per executor round.
    """
    import time

    from rclpy.duration import Duration

    node = ros.add(CylinderToJoint(context=ros.context,
                                   parameter_overrides=[Parameter('geometry', value=geom.name)]))
    probe = Probe(ros.context)  # not spun: it only publishes
    try:
        assert wait_for(probe.connected)
        ys = bk.random_cylinder_lengths(geom, 5, np.random.default_rng(7))
        for k, y in enumerate(ys):
            probe.send(k + 1, y)
        # All five in the node's queue (the reliable reader has acknowledged them), and
        # nothing has spun it.
        assert probe.pub.wait_for_all_acked(Duration(seconds=60))
        end = time.monotonic() + 60
        while node.received == 0 and time.monotonic() < end:
            ros.executor.spin_once(timeout_sec=0.1)  # timers may come first
        assert node.received == 5 and node.published == 5
        np.testing.assert_allclose(node.last_pose[1], bk.cylinders_to_joints(geom, ys[-1]),
                                   atol=1e-12)
    finally:
        probe.destroy_node()
