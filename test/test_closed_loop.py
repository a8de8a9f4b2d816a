"""
haptic_player -> teleop -> dynamics_sim -> cylinder_to_joint.

As four processes started the way `ros2 run` starts them; this test watches the topics.
Through backhoe_teleop link, a fifth: a step of the intent settles at every hand.
"""
from __future__ import annotations

import subprocess
import time

from backhoe_dynamics.params import load_dynamics_params
from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState
import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, FORCE_FEEDBACK, JOINT_STATES,
                               OPERATOR_INTENT, SIM_BUCKET_STATE, TELEOP_TARGET)
from backhoe_teleop import load_teleop_params
from conftest import wait_for
from geometry_msgs.msg import WrenchStamped
from lockstep import hand_range, LOOP_GOALS, unsettled
import numpy as np
import pytest
from rclpy.node import Node
from ros2run import loop_nodes, ros2_run, SENSOR_RATE, stop, STYLUS_RATE
from sensor_msgs.msg import JointState
from settle import steps_across_processes


class Watcher(Node):
    def __init__(self, context):
        super().__init__('watcher', context=context)
        self.truth, self.target, self.force = [], [], []
        self.cmd, self.state, self.joints = [], [], []
        self.intent = []
        now = time.time
        # The tip, the target and the force are timed by their stamps (the sim's clock when
        # it published, the stylus pose's for the teleop's outputs), not by when this busy
        # process got round to them: the queues of the topics are not equally late.
        stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
        self.create_subscription(BucketState, SIM_BUCKET_STATE.root, lambda m: self.truth.append(
            (stamp(m), m.tip_position.x, m.tip_position.y, m.tip_position.z, m.tip_force.z)), 100)
        self.create_subscription(BucketState, TELEOP_TARGET.root, lambda m: self.target.append(
            (stamp(m), m.tip_position.x, m.tip_position.y, m.tip_position.z)), 100)
        self.create_subscription(BucketState, OPERATOR_INTENT.root, lambda m: self.intent.append(
            (stamp(m), m.tip_position.x, m.tip_position.y, m.tip_position.z)), 100)
        self.create_subscription(WrenchStamped, FORCE_FEEDBACK.root, lambda m: self.force.append(
            (stamp(m), m.wrench.force.x, m.wrench.force.y, m.wrench.force.z)), 100)
        self.create_subscription(CylinderCommand, CYLINDER_COMMAND.root,
                                 lambda m: self.cmd.append((now(), list(m.length))), 100)
        self.create_subscription(CylinderState, CYLINDER_STATE.root,
                                 lambda m: self.state.append((now(), list(m.length))), 100)
        self.create_subscription(JointState, JOINT_STATES.root,
                                 lambda m: self.joints.append(now()), 100)


@pytest.mark.realtime
@pytest.mark.parametrize('mode, at_once', [('position', True), ('rate', False)],
                         ids=['position-all-at-once', 'rate'])
def test_player_teleop_sim_kinematics_dig_a_cycle(ros, mode, at_once):
    """
    The report's cycle through the four processes.

    In position mode all four start at once, as a person typing in four terminals might
    (each waits on the others by itself: the player until the teleop engages, the teleop
    until it has a state); in rate mode the player starts once the machine's readings flow.
    test_start_order has the worst order.
    """
    geom = bk.load_geometry('jd47')
    soil = load_dynamics_params('jd47').soil
    params = load_teleop_params('touch_jd47')
    d = ros.domain_id
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    w = ros.add(Watcher(ros.context))
    ros.start()
    procs = list(loop_nodes(d, SENSOR_RATE, mode, **quiet).values())
    try:
        if not at_once:
            assert wait_for(lambda: len(w.state) > 20 and len(w.joints) > 20, timeout=60)
        t_start = time.time()
        player = ros2_run('backhoe_teleop', 'haptic_player', '--ros-args', '-p',
                          f'rate:={STYLUS_RATE}',
                          '-p', f'mode:={mode}', domain_id=d, **quiet)
        procs.append(player)
        player.wait(timeout=180)
        assert player.returncode == 0
        n = len(w.truth)  # the machine's last moves after the deadman's release
        assert wait_for(lambda: len(w.truth) > n + 50, timeout=60)
        t_end = time.time()
    finally:
        for p in procs:
            stop(p)
    T = np.array([x for x in w.truth if t_start <= x[0] <= t_end])
    G = np.array([x for x in w.target if t_start <= x[0] <= t_end])
    F = np.array([x for x in w.force if t_start <= x[0] <= t_end])
    print(f'window {t_end - t_start:.1f} s: {len(G)} targets, {len(T)} truths, '
          f'{len(F)} forces, {len(w.cmd)} commands')
    # Targets through the whole cycle (how many a second is the machine's speed: the
    # teleop sends one a pose, at most 100 a second).
    assert len(G) > 100 and len(T) > 500 and G[-1, 0] - G[0, 0] > digging_cycle().duration
    # The bucket follows the target (the machine lags it: pump-limited cylinders, soil).
    idx = np.clip(np.searchsorted(T[:, 0], G[:, 0]), 0, len(T) - 1)
    err = np.linalg.norm(T[idx, 1:4] - G[:, 1:4], axis=1)
    rms, worst = float(np.sqrt(np.mean(err**2))), float(err.max())
    print(f'tracking: RMS {rms:.3f} m, max {worst:.3f} m over {len(G)} targets, '
          f'{len(T)} ground truths in {t_end - t_start:.1f} s')
    for k in (1, 3):  # x and z of the tip go where the target goes
        assert np.corrcoef(T[idx, k], G[:, k])[0, 1] > 0.8
    # The operator's intent (100 Hz while playing) ran through the cycle.
    intent = np.array(w.intent)
    assert len(intent) > 1000 and np.ptp(intent[:, 1]) > 1.0 and np.ptp(intent[:, 3]) > 0.8
    # Measured across the processes: RMS 0.04-0.05 m, max 0.11-0.12 m, in both modes.
    # The goal's RMS is test_haptic_loop's, in lockstep, where the machine's speed plays
    # no part; five Python processes on two busy cores can fall behind, so here it is
    # held to the goal's max.
    assert rms < LOOP_GOALS['tip_target_max_m']
    # The force fed back never exceeds the device limit, and rises while in the soil.
    fm = np.linalg.norm(F[:, 1:4], axis=1)
    assert fm.max() <= params.max_force + 1e-9
    # Never pinned at the device's limit, as a teleop anchored mid-cycle was.
    print(f'{np.mean(fm > 0.99 * params.max_force):.0%} of forces at the limit')
    assert np.mean(fm > 0.99 * params.max_force) < 0.5
    in_soil = T[:, 3] < soil.ground_height - 0.05
    assert in_soil.sum() > 50, 'the bucket never dug'
    jdx = np.clip(np.searchsorted(F[:, 0], T[:, 0]), 0, len(F) - 1)
    air_before = T[:, 0] < T[np.argmax(in_soil), 0] - 0.5
    # Over the samples where the teleop drove: a hold's force is exactly zero, and how
    # often a loaded machine holds (its stalled pose stream) is its speed, not rendering.
    driving = fm[jdx] > 0
    soil_f, air_f = fm[jdx[in_soil & driving]], fm[jdx[air_before & driving]]
    assert len(soil_f) > 20 and len(air_f) > 20, (len(soil_f), len(air_f))
    assert np.median(soil_f) > 2 * np.median(air_f) + 0.05
    # No setpoint ever left the strokes.
    c = geom.cylinders
    L = np.array([x[1] for x in w.cmd])
    assert np.all(L >= c.min_length) and np.all(L <= c.max_length)
    # Deadman released at the end: the last setpoints hold the measured lengths.
    last_cmd = np.array(w.cmd[-1][1])
    last_state = np.array(w.state[-1][1])
    assert np.max(np.abs(last_cmd - last_state)) < 2e-3


@pytest.mark.realtime
def test_a_step_through_a_400ms_link_settles_for_every_hand(ros):
    """
    The stylus after a step of the intent, through the link at 400 ms round trip.

    The operator file's softest, usual and stiffest hand, each in a haptic_player of its
    own: 5 s on, within 0.5 mm RMS of its running mean and not growing (lockstep.unsettled),
    the force never above the device's.
    """
    max_force = load_teleop_params('touch_jd47').max_force
    for f in steps_across_processes(ros.domain_id, 0.4, hand_range()):
        print(f"hand {f['stiffness']:.0f} N/m, {f['poses']} poses: wobble "
              f"{f['wobble_settling_m'] * 1e3:.3f} mm settling, {f['wobble_middle_m'] * 1e3:.3f} "
              f"then {f['wobble_late_m'] * 1e3:.3f} mm; range after 5 s "
              f"{f['range_late_m'] * 1e3:.2f} mm; force max {f['force_max_n']:.2f} N")
        assert not unsettled(f), (f['stiffness'], unsettled(f))
        assert f['force_max_n'] <= max_force + 1e-9
        assert f['wobble_settling_m'] > 0  # the stylus moved with the step
