"""The teleop core: mapping, clutch, holds, limits, walls and the force fed back."""
from __future__ import annotations

import math

from backhoe_dynamics.params import load_dynamics_params
import backhoe_kinematics as bk
from backhoe_kinematics.arm import check_joint_range
from backhoe_kinematics.rigid_body import BackhoeModel
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.force import compression_force, rendered_magnitude
from backhoe_teleop.hand import cycle_in_device_space
from backhoe_teleop.mapping import machine_to_device, target_to_pose
import numpy as np
import pytest


@pytest.fixture(scope='module')
def setup():
    geom = bk.load_geometry('jd47')
    return geom, load_teleop_params('touch_jd47'), BackhoeModel(geom)


def _state(geom, model, theta, tip_load=np.zeros(3)):
    """
    Return cylinder lengths and the rod forces that hold theta.

    Against gravity and against an outside force tip_load (N, base frame) acting on the
    bucket tip.
    """
    y = bk.joints_to_cylinders(geom, theta)
    arm = np.asarray(bk.cylinder_moment_arms(geom, y))
    tau = model.gravity(theta) - bk.jacobian(geom, theta)[:3].T @ tip_load
    f = np.array([tau[0] / (2 * arm[0]), tau[0] / (2 * arm[1]), tau[1] / arm[2], tau[2] / arm[3],
                  tau[3] / arm[4]])
    return y, f


def _rest(geom):
    return load_dynamics_params(geom.name).rest_pose


def test_setpoints_are_the_checked_kinematics(setup):
    """
    Teleop.setpoints_for gives exactly what the checked kinematics give.

    In plain floats, with no exceptions: what reverse_kinematics and joints_to_cylinders
    give, and None where they refuse or the lengths fall in the stroke margins; over
    targets in and well beyond the device box.
    """
    geom, params, model = setup
    tel = Teleop(geom, params)
    rng = np.random.default_rng(11)
    found = refused = 0
    for d in rng.uniform(-1.0, 1.0, (3000, 4)) * np.r_[params.workspace, 1.0]:  # twice the box
        target = params.centre + params.scale * np.array([d[0], d[1], -d[2], d[3]])
        sw, h, r, phi = target
        try:
            theta = bk.reverse_kinematics(geom, np.array([r, 0.0, h]), phi)
            theta[0] = sw
            check_joint_range(geom, theta)
            y = bk.joints_to_cylinders(geom, theta)
            ok = bool(np.all(y >= tel.y_lo) and np.all(y <= tel.y_hi))
        except (bk.UnreachableError, bk.StrokeError):
            ok = False
        got = tel.setpoints_for(target)
        if ok:
            found += 1
            np.testing.assert_allclose(got, y, rtol=0, atol=1e-12)
        else:
            refused += 1
            assert got is None
    assert found > 300 and refused > 300  # both sides were tried


def test_default_mapping_puts_the_device_workspace_on_reachable_targets(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    w = params.workspace / 2
    grid = np.array(np.meshgrid(*[np.linspace(-1, 1, 7)] * 3, indexing='ij')).reshape(3, -1).T * w
    centre = params.centre
    pitches = np.linspace(-1.0, 1.0, 81)  # rad of stylus pitch the operator can use
    for d in grid:
        assert any(tel.setpoints_for(centre + params.scale * np.array([d[0], d[1], -d[2], p]))
                   is not None for p in pitches), d
    assert tel.setpoints_for(centre) is not None


def test_the_player_stays_inside_the_device_workspace(setup):
    """
    haptic_player's stylus.

    The digging cycle through the inverse mapping, never leaves the Touch's box nor the +-1
    rad of pitch the mapping assumes.
    """
    _, params, _ = setup
    cycle = digging_cycle()
    pos, pitch = cycle_in_device_space(params, cycle, np.linspace(0.0, cycle.duration, 4000))
    assert np.all(np.abs(pos) <= params.workspace / 2 + 1e-9)
    assert np.all(np.abs(pitch) <= 1.0)
    assert np.ptp(pos, axis=0).min() > 0.01  # it does move in every direction


def test_the_hands_tabulated_intent_is_the_cycles_to_a_micrometre(setup):
    """
    The position intent reads the cycle from a table.

    At phases between the table's points, and past its ends, it gives the cycle's own.
    """
    from backhoe_teleop.hand import PositionIntent

    _, params, _ = setup
    cycle = digging_cycle()
    position = PositionIntent(params, cycle)
    rng = np.random.default_rng(3)
    for phase in [-1.0, 0.0, *rng.uniform(0.0, cycle.duration, 300), cycle.duration, 99.0]:
        pos, pitch = position(phase)
        want_pos, want_pitch = cycle_in_device_space(params, cycle,
                                                     min(max(phase, 0.0), cycle.duration))
        assert np.max(np.abs(pos - want_pos)) < 1e-6 and abs(pitch - want_pitch) < 1e-6, phase


def test_every_hold_case_holds_the_measured_lengths_with_no_force(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    pose = (np.zeros(3), 0.0)
    t = 10.0
    live = {'state': (y, f), 'state_time': t}
    cases = {
        'estop': {'pose': pose, 'pose_time': t, 'enable': True, 'estop': True, **live},
        'deadman released': {'pose': pose, 'pose_time': t, 'enable': False, **live},
        'no device pose': {'pose': None, 'pose_time': None, 'enable': True, **live},
        'device pose too old': {'pose': pose, 'pose_time': t - 0.06, 'enable': True, **live},
        'device pose is NaN': {'pose': (np.array([0.0, np.nan, 0.0]), 0.0), 'pose_time': t,
                               'enable': True, **live},
    }
    for reason, kw in cases.items():
        out = tel.step(t, **kw)
        assert out.hold == reason
        np.testing.assert_array_equal(out.length, y)
        assert np.all(out.velocity == 0) and np.all(out.wrench == 0)
    # No cylinder state ever: nothing to send at all.
    fresh = Teleop(geom, params)
    assert fresh.step(t, pose, t, True).length is None
    # A stale cylinder state: the last setpoint stays, the force goes to zero.
    out = tel.step(t, pose, t, True, state=(y, f), state_time=t - 1.5 * params.state_timeout)
    assert out.hold == 'cylinder state too old' and np.all(out.wrench == 0)
    np.testing.assert_array_equal(out.length, y)


def test_a_lost_machine_gets_no_commands_and_the_loop_resumes_on_the_next_press(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    pose = (np.zeros(3), 0.0)
    assert tel.step(0.0, pose, 0.0, True, state=(y, f), state_time=0.0).hold is None
    # The simulator dies: after state_lost_timeout, nothing is commanded, no force.
    t = params.state_lost_timeout + 0.01
    out = tel.step(t, pose, t, True, state=(y, f), state_time=0.0)
    assert out.length is None and out.hold == 'cylinder state lost' and np.all(out.wrench == 0)
    # It comes back, the deadman still pressed: held where it is, not driven.
    y2 = y + 0.01 * np.array([0, 0, 1, -1, 1])
    for k in range(3):
        out = tel.step(t + k, pose, t + k, True, state=(y2, f), state_time=t + k)
        assert out.hold == 'cylinder state was lost: press the deadman again'
        np.testing.assert_array_equal(out.length, y2)
    # Released, pressed again: driving, from where the machine is.
    assert tel.step(t + 3, pose, t + 3, False, state=(y2, f),
                    state_time=t + 3).hold == 'deadman released'
    out = tel.step(t + 4, pose, t + 4, True, state=(y2, f), state_time=t + 4)
    assert out.hold is None
    np.testing.assert_allclose(out.length, y2, atol=1e-12)


def test_a_pose_that_jumps_holds_and_the_machine_does_not_follow(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    state = {'state': (y, f)}
    for k in range(10):  # driving, still
        t = 0.001 * k
        assert tel.step(t, (np.zeros(3), 0.0), t, True, state_time=t, **state).hold is None
    jumped = np.array([0.0, 1.0, 0.0])  # a metre in one sample
    t = 0.010
    out = tel.step(t, (jumped, 0.0), t, True, state_time=t, **state)
    assert out.hold == 'device pose jumped' and np.all(out.wrench == 0)
    c = geom.cylinders
    assert np.all(out.length >= c.min_length) and np.all(out.length <= c.max_length)
    # Re-anchored on the jumped pose: the machine's target is where it was.
    out = tel.step(t + 0.001, (jumped, 0.0), t + 0.001, True, state_time=t, **state)
    assert out.hold is None
    np.testing.assert_allclose(out.target, tel.measured_target(bk.cylinders_to_joints(geom, y)),
                               atol=1e-9)


def test_clutch_reanchors_without_a_jump(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    t, dt = 0.0, 1e-3
    pose = np.array([0.01, -0.02, 0.015])
    out = tel.step(t, (pose, 0.1), t, True, state=(y, f), state_time=t)
    np.testing.assert_allclose(out.length, y, atol=1e-12)  # the first setpoint is where it is
    for k in range(1, 300):  # move the stylus: the setpoints follow
        t += dt
        out = tel.step(t, (pose + [0.0, 0.0003 * k, 0.0], 0.1), t, True, state=(y, f),
                       state_time=t)
    assert np.max(np.abs(out.length - y)) > 0.005
    moved = out.length
    t += dt
    assert tel.step(t, (pose, 0.1), t, False, state=(moved, f), state_time=t).hold  # release
    far = np.array([-0.03, 0.04, -0.02])  # reposition the hand while released
    t += dt
    y2, f2 = moved, f
    out = tel.step(t, (far, -0.3), t, True, state=(y2, f2), state_time=t)  # press again
    assert out.hold is None
    np.testing.assert_allclose(out.length, y2, atol=1e-9)  # no jump


def test_setpoints_are_rate_limited_and_stay_inside_the_strokes(setup):
    from dataclasses import replace

    geom, params, model = setup
    tel = Teleop(geom, replace(params, max_pose_step=1.0))  # a wild hand, every sample
    y, f = _state(geom, model, _rest(geom))
    rng = np.random.default_rng(4)
    t, dt = 0.0, 1e-3
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    last = y.copy()
    last_v = np.zeros(5)
    c = geom.cylinders
    for k in range(2000):
        t += dt
        pos = rng.uniform(-1, 1, 3) * params.workspace / 2 * (1.5 if k % 100 < 50 else 0.3)
        out = tel.step(t, (pos, rng.uniform(-1, 1)), t, True, state=(y, f), state_time=t)
        assert out.hold is None
        assert np.all(np.abs(out.length - last) <= params.speed_limit * dt + 1e-12)
        rate = (out.length - last) / dt
        assert np.all(np.abs(rate - last_v) <= params.acceleration_limit * dt + 1e-6)
        # The feed-forward is the setpoints' rate, or less of it on the leash.
        assert np.all(np.abs(out.velocity) <= np.abs(rate) + 1e-9)
        last_v = rate
        assert np.all(out.length >= c.min_length + params.stroke_margin - 1e-12)
        assert np.all(out.length <= c.max_length - params.stroke_margin + 1e-12)
        assert np.linalg.norm(out.wrench) <= params.max_force + 1e-9
        last = out.length


def test_unreachable_target_stays_on_the_boundary_with_a_wall_pushing_back(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    # Push the stylus far away from the operator: reach out past the arm's length.
    for k in range(1, 200):
        t += 1e-3
        pos = np.array([0.0, 0.0, -0.0005 * k])
        out = tel.step(t, (pos, 0.0), t, True, state=(y, f), state_time=t)
    wanted = tel.anchor[1] + params.scale * np.array([0.0, 0.0, 0.0005 * 199, 0.0])
    assert tel.setpoints_for(wanted) is None  # that is unreachable
    assert tel.setpoints_for(out.target) is not None  # what was sent is reachable
    assert out.target[2] < wanted[2]  # ... and short of the wanted reach
    # The wall pushes the stylus back toward the operator (+z), saturated.
    assert out.wrench[2] > 0.5
    assert np.linalg.norm(out.wrench) <= params.max_force + 1e-9
    back, _ = machine_to_device(params, out.target - wanted)
    assert np.dot(out.wrench, back) > 0


@pytest.mark.parametrize('end', [1, -1], ids=['curled', 'opened'])
def test_a_bucket_at_its_stop_does_not_hold_the_swing(setup, end):
    """
    A target whose bucket is past its cylinder's stroke (less the margin), the rest reachable.

    The swing and the tip are the wanted ones, the bucket cylinder at the stroke's end, not
    the whole target held at the last reachable one.
    """
    geom, params, _ = setup
    c = geom.cylinders
    tel = Teleop(geom, params)
    stop = (c.max_length[4] - params.stroke_margin[4] if end > 0
            else c.min_length[4] + params.stroke_margin[4])
    y = bk.joints_to_cylinders(geom, _rest(geom))
    y[4] = stop + end * 0.0005  # half a millimetre past, as a bucket curled to its stop
    theta = bk.cylinders_to_joints(geom, y)
    theta[0] = math.radians(20.0)
    wanted = tel.measured_target(theta)
    assert tel.setpoints_for(wanted) is None
    # The last target at swing 0, its bucket at the stop as a bisection leaves it.
    y[4] = stop - end * 1e-6
    tel.last_reachable = tel.measured_target(bk.cylinders_to_joints(geom, y))
    target, y_sent = tel.reachable(wanted)
    assert target[0] == pytest.approx(wanted[0], abs=1e-9)
    tip, tip_wanted = target_to_pose(target)[0], target_to_pose(wanted)[0]
    assert math.dist(tip, tip_wanted) < 0.01  # the bucket turned back by that only
    assert np.allclose(tel.setpoints_for(target), y_sent, atol=1e-9)
    assert y_sent[4] == pytest.approx(stop, abs=1e-9)


def test_digging_force_is_the_soil_not_the_steel(setup):
    geom, params, model = setup
    theta = _rest(geom)
    t = 0.0
    # Holding the arm's weight only: nothing to feel.
    tel = Teleop(geom, params)
    out = tel.step(t, (np.zeros(3), 0.0), t, True, state=_state(geom, model, theta), state_time=t)
    assert np.linalg.norm(out.wrench) < 1e-6
    # The bucket pushed into the ground, which pushes back up with 8 kN: the stylus is
    # pushed up, by the compressive map of 8 kN.
    tel = Teleop(geom, params)
    pushed = _state(geom, model, theta, tip_load=np.array([0.0, 0.0, 8000.0]))
    out = tel.step(t, (np.zeros(3), 0.0), t, True, state=pushed, state_time=t)
    Fc = compression_force(params)
    assert out.wrench[1] == pytest.approx(rendered_magnitude(params, 8000.0, Fc), rel=1e-6)
    assert abs(out.wrench[0]) < 1e-6 and abs(out.wrench[2]) < 1e-6
    # A load far beyond the relief's saturates at the device's force limit.
    tel = Teleop(geom, params)
    crushed = _state(geom, model, theta, tip_load=np.array([-150000.0, 0.0, -150000.0]))
    out = tel.step(t, (np.zeros(3), 0.0), t, True, state=crushed, state_time=t)
    assert np.linalg.norm(out.wrench) == pytest.approx(params.max_force)


def test_the_target_leads_a_machine_that_does_not_follow_by_the_leash_and_pulls_back(setup):
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))  # a machine that stays where it is
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    start = target_to_pose(tel.last_reachable)[0]
    for k in range(1, 400):  # the stylus 2 cm up, slowly: 22 cm of height asked
        t += 1e-3
        out = tel.step(t, (np.array([0.0, 0.02 * k / 399, 0.0]), 0.0), t, True,
                       state=(y, f), state_time=t)
    assert math.dist(target_to_pose(out.target)[0], start) == pytest.approx(params.leash, rel=1e-6)
    # The gap is felt: the stylus pulled down, toward the machine, within the soil's room.
    assert out.wrench[1] < -0.5
    assert np.linalg.norm(out.wrench) <= params.max_force - params.dig_max + 1e-9


def test_a_late_reading_places_the_machine_where_it_is_now(setup):
    """
    A reading of the swing turning at 0.5 rad/s, taken age s ago.

    The clutch anchors on the pose predicted to now, swing + 0.5 * age, the age counted up
    to the prediction horizon (a reading past it is trusted no further).
    """
    geom, params, model = setup
    theta = _rest(geom)
    y, f = _state(geom, model, theta)
    w, h = 0.5, 1e-6  # rad/s of swing; s of the finite difference for the cylinders' rates
    yd = (bk.joints_to_cylinders(geom, theta + [w * h, 0, 0, 0]) - y) / h
    t = 5.0
    for age, ahead in ((0.0, 0.0), (0.02, 0.02), (0.2, params.prediction_horizon)):
        assert age < params.state_timeout  # driving, not held
        out = Teleop(geom, params).step(t, (np.zeros(3), 0.0), t, True, state=(y, f, yd),
                                        state_time=t - age)
        assert out.hold is None
        assert out.target[0] == pytest.approx(theta[0] + w * ahead, abs=1e-6), age
    assert 0.0 < params.prediction_horizon < 0.2


def test_setpoints_close_on_a_still_target_without_running_past_it(setup):
    """
    The stylus lifted 1 cm in a moment over a machine that stays put.

    11 cm of tip height asked, no leash: every cylinder's setpoint ramps to its target
    and stops on it (at its acceleration limit alone it would run past by a third of the
    way); then the stylus moving steadily, the setpoints keep up with the target.
    """
    from dataclasses import replace

    geom, params, model = setup
    tel = Teleop(geom, replace(params, leash=10.0, tracking_stiffness=0.0))
    y, f = _state(geom, model, _rest(geom))
    t, dt = 0.0, 1e-3
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    lengths = []
    for k in range(1, 3001):
        t += dt
        out = tel.step(t, (np.array([0.0, 0.01 * min(k, 10) / 10, 0.0]), 0.0), t, True,
                       state=(y, f), state_time=t)
        lengths.append(out.length)
    lengths = np.array(lengths)
    final = tel.setpoints_for(out.target)
    way = final - y
    assert np.max(np.abs(way)) > 0.01  # the setpoints went somewhere
    np.testing.assert_allclose(lengths[-1], final, atol=1e-6)  # and got there
    past = np.max((lengths - final) * np.sign(way), axis=0)
    assert np.all(past <= 1e-4), past  # m: never beyond the target
    for k in range(1, 1001):  # 3 cm/s of stylus height: 0.3 m/s of tip
        t += dt
        out = tel.step(t, (np.array([0.0, 0.01 - 0.03 * k * dt, 0.0]), 0.0), t, True,
                       state=(y, f), state_time=t)
    lag = np.abs(out.length - tel.setpoints_for(out.target))
    assert np.max(lag) < 2e-4, lag  # m: about a step's motion, not v^2 / (2 a)


def test_the_force_map_is_distinct_up_to_full_scale_and_saturates_only_beyond(setup):
    from dataclasses import replace

    _, params, _ = setup
    Fc = compression_force(params)
    F = np.linspace(params.soil_dead_band, params.full_scale, 3001)
    f = np.array([rendered_magnitude(params, x, Fc) for x in F])
    assert f[-1] == pytest.approx(params.dig_max, rel=1e-9)  # full scale -> dig_max
    assert np.all(np.diff(f) > 0)  # monotone past the dead band, every 10 N distinct
    assert rendered_magnitude(params, params.soil_dead_band, Fc) == 0.0  # the dead band
    small = rendered_magnitude(params, params.soil_dead_band + 1.0, Fc)
    assert small == pytest.approx(params.digging_scale, rel=1e-3)  # the small-force slope
    assert f[-1] < params.max_force  # no saturation inside the digging range
    # Where the linear map already fits, it is the linear map.
    lin = replace(params, full_scale=params.dig_max / params.digging_scale / 2, soil_dead_band=0.0)
    assert math.isinf(compression_force(lin))
    linear = rendered_magnitude(lin, 1000.0, math.inf)
    assert linear == pytest.approx(1000.0 * params.digging_scale)


def test_rate_mode_moves_the_target_at_the_offset(setup):
    from dataclasses import replace

    geom, params, model = setup
    # Offsets at once, and no leash: the machine here does not move.
    tel = Teleop(geom, replace(params, mode='rate', max_pose_step=1.0, leash=10.0))
    y, f = _state(geom, model, _rest(geom))
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    h0 = tel.last_reachable[1]
    for _ in range(500):  # hold the stylus 3 cm up for 0.5 s
        t += 1e-3
        tel.step(t, (np.array([0.0, 0.03, 0.0]), 0.0), t, True, state=(y, f), state_time=t)
    expected = params.rate_gain * (0.03 - params.rate_dead_band) * 0.5  # m of height
    assert tel.last_reachable[1] - h0 == pytest.approx(expected, rel=0.02)
    # Inside the dead band: no motion.
    h1 = tel.last_reachable[1]
    for _ in range(100):
        t += 1e-3
        tel.step(t, (np.array([0.0, 0.005, 0.0]), 0.0), t, True, state=(y, f), state_time=t)
    assert tel.last_reachable[1] == pytest.approx(h1)
    assert math.isfinite(h1)


def test_hybrid_mode_swings_at_the_rate_and_places_the_arm_in_its_plane(setup):
    """
    Hybrid.

    The stylus' x offset moves the swing at rate_gain beyond the dead band, its y and z
    place the tip's height and reach as position mode does, at once; a swing the machine
    does not follow stops at the leash (no windup).
    """
    from dataclasses import replace

    geom, params, model = setup
    tel = Teleop(geom, replace(params, mode='hybrid', max_pose_step=1.0, leash=10.0))
    y, f = _state(geom, model, _rest(geom))
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    start = tel.last_reachable.copy()
    for _ in range(500):  # 2 cm right, 5 mm up, 5 mm away for 0.5 s
        t += 1e-3
        tel.step(t, (np.array([0.02, 0.005, -0.005]), 0.0), t, True, state=(y, f), state_time=t)
    moved = tel.last_reachable - start
    assert moved[0] == pytest.approx(params.rate_gain * (0.02 - params.rate_dead_band) * 0.5,
                                     rel=0.02)
    assert moved[1] == pytest.approx(params.scale[1] * 0.005, rel=1e-6)
    assert moved[2] == pytest.approx(params.scale[2] * 0.005, rel=1e-6)
    tel = Teleop(geom, replace(params, mode='hybrid', max_pose_step=1.0))
    tel.step(0.0, (np.zeros(3), 0.0), 0.0, True, state=(y, f), state_time=0.0)
    for k in range(2000):  # the machine stays put: the swing target waits at the leash
        t = 1e-3 * (k + 1)
        out = tel.step(t, (np.array([0.05, 0.0, 0.0]), 0.0), t, True, state=(y, f), state_time=t)
    lead = abs(out.target[0] - start[0]) * start[2]  # m at the tip
    assert params.leash * 0.9 <= lead <= params.leash * 1.01


def test_rate_mode_stops_at_the_leash_and_is_not_dragged_by_the_machine(setup):
    from dataclasses import replace

    geom, params, model = setup
    tel = Teleop(geom, replace(params, mode='rate', max_pose_step=1.0))
    theta = _rest(geom)
    y, f = _state(geom, model, theta)
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    start = tel.rate_target.copy()
    for _ in range(1000):  # 3 cm up for 1 s asks 0.4 m of height; the machine stays still
        t += 1e-3
        tel.step(t, (np.array([0.0, 0.03, 0.0]), 0.0), t, True, state=(y, f), state_time=t)
    lead = target_to_pose(tel.rate_target)[0] - target_to_pose(start)[0]
    assert np.linalg.norm(lead) == pytest.approx(params.leash, abs=2e-3)  # no windup
    assert lead[2] > 0.9 * params.leash  # the way it was asked: up
    # The machine swings 0.2 rad by itself while the stylus rests (inside the dead
    # band): the target stays where it was, so the machine is brought back.
    held = tel.rate_target.copy()
    moved = theta.copy()
    moved[0] += 0.2
    y2, f2 = _state(geom, model, moved)
    for _ in range(200):
        t += 1e-3
        tel.step(t, (np.zeros(3), 0.0), t, True, state=(y2, f2), state_time=t)
    np.testing.assert_allclose(tel.rate_target, held, atol=1e-12)
    # The target sent: back toward it, by the leash (0.07 m at 1.8 m of reach: 0.04 rad).
    assert tel.last_reachable[0] < moved[0] - 0.03


@pytest.mark.parametrize('stall', ['pose', 'state'])
def test_rate_mode_keeps_its_mapping_and_target_when_a_stall_ends(setup, stall):
    """
    In rate mode a stall of the pose stream or of the machine's readings.

    And its end with the stylus where it stopped, leave the anchor and the target where they
    were: not re-anchored on the displaced stylus (its offset would no longer ask a rate),
    nor back at where the stylus was first pressed.
    """
    from dataclasses import replace

    geom, params, model = setup
    tel = Teleop(geom, replace(params, mode='rate'))
    y, f = _state(geom, model, _rest(geom))
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    start = tel.rate_target.copy()
    up = (np.array([0.0, 0.015, 0.0]), 0.0)
    for _ in range(1000):  # 1.5 cm up: the target rises to the leash above the still machine
        t += 1e-3
        tel.step(t, up, t, True, state=(y, f), state_time=t)
    before, anchor = tel.rate_target.copy(), tel.anchor
    assert before[1] - start[1] > 0.5 * params.leash
    stopped = t
    t += 0.3
    held = (tel.step(t, up, stopped, True, state=(y, f), state_time=t) if stall == 'pose'
            else tel.step(t, up, t, True, state=(y, f), state_time=stopped))
    assert held.hold == ('device pose too old' if stall == 'pose' else 'cylinder state too old')
    t += 1e-3
    out = tel.step(t, up, t, True, state=(y, f), state_time=t)
    assert out.hold is None and tel.anchor is anchor
    assert np.linalg.norm(target_to_pose(tel.rate_target)[0]
                          - target_to_pose(before)[0]) < 2e-3


def test_another_drivers_axes_round_trip_through_the_rotation():
    from backhoe_teleop.mapping import stylus_orientation, stylus_pitch, to_device, to_driver

    rng = np.random.default_rng(3)
    identity = np.eye(3).tolist()
    for _ in range(50):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        R = (q * np.sign(np.linalg.det(q))).tolist()  # a rotation
        p, pitch = rng.uniform(-0.1, 0.1, 3), rng.uniform(-1.5, 1.5)
        np.testing.assert_allclose(to_device(R, to_driver(R, p)), p, atol=1e-12)
        assert stylus_pitch(R, stylus_orientation(R, pitch)) == pytest.approx(pitch, abs=1e-12)
    # The identity keeps the Touch's axes: the roll of the stylus' own quaternion.
    x, y, z, w = 0.3, 0.2, -0.1, math.sqrt(1 - 0.14)
    assert stylus_pitch(identity, (x, y, z, w)) == pytest.approx(
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), abs=1e-12)


@pytest.mark.parametrize('axes, why', [
    ({'x': [1, 0, 0], 'y': [0, 1, 0], 'z': [0, 0, -1]}, 'right-handed'),  # a mirror
    ({'x': [1, 0, 0], 'y': [0, 1, 0.1], 'z': [0, 0, 1]}, 'orthonormal'),
    ({'x': [1, 0, 0], 'y': [0, 1, 0]}, 'missing'),
])
def test_device_axes_that_are_no_rotation_are_refused_naming_the_key(tmp_path, axes, why):
    from backhoe_kinematics.parameters import ParameterError, params_path
    import yaml

    raw = yaml.safe_load(params_path('touch_jd47', 'backhoe_teleop').read_text())
    raw['device']['axes'] = axes
    path = tmp_path / 'rotated.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParameterError, match=why) as err:
        load_teleop_params(path)
    assert 'device.axes' in str(err.value) and str(path) in str(err.value)


def test_a_stalled_pose_stream_that_resumes_keeps_its_mapping(setup):
    """
    A loaded machine's pose stream can stall past pose_timeout.

    The machine holds, and when the poses resume where they stopped the mapping is the one
    it had (not a clutch on wherever the lagging machine was); after a deadman release it is
    a clutch.
    """
    geom, params, model = setup
    tel = Teleop(geom, params)
    y, f = _state(geom, model, _rest(geom))
    t = 0.0
    pose = np.array([0.0, 0.0, 0.0])
    tel.step(t, (pose, 0.0), t, True, state=(y, f), state_time=t)
    anchor = tel.anchor
    for k in range(1, 200):  # move the stylus 6 mm up: the machine (still) lags it
        t += 1e-3
        pose = np.array([0.0, 0.00003 * k, 0.0])
        tel.step(t, (pose, 0.0), t, True, state=(y, f), state_time=t)
    stopped = t
    t += 0.2  # no pose for 0.2 s
    out = tel.step(t, (pose, 0.0), stopped, True, state=(y, f), state_time=t)
    assert out.hold == 'device pose too old'
    np.testing.assert_allclose(out.length, y, atol=1e-12)  # held where the machine is
    t += 1e-3
    out = tel.step(t, (pose, 0.0), t, True, state=(y, f), state_time=t)  # resumes
    assert out.hold is None and tel.anchor is anchor
    # Released and pressed again: a clutch on the machine's pose.
    t += 1e-3
    tel.step(t, (pose, 0.0), t, False, state=(y, f), state_time=t)
    t += 1e-3
    tel.step(t, (pose, 0.0), t, True, state=(y, f), state_time=t)
    assert tel.anchor is not anchor and tel.anchor[0][:3] == tuple(pose)


def _graded(params, height, mode='position'):
    from dataclasses import replace

    return replace(params, mode=mode, grade_enabled=True, grade_height=height,
                   grade_slope=math.radians(-2.0))


@pytest.mark.parametrize('mode', ['position', 'rate'])
def test_the_target_never_goes_below_a_design_grade_and_the_stylus_meets_a_floor(setup, mode):
    """
    The machine still, the stylus pushed down far below a grade set under the tip.

    The target stops on the grade (its swing, reach and bucket as asked), within 2.5 s
    (it slows down onto it: GradeFloor.approach), and the floor pushes the stylus up
    (within the device's force).
    """
    geom, params, model = setup
    y, f = _state(geom, model, _rest(geom))
    tel = Teleop(geom, params)
    tip_h, reach = tel.measured_target(_rest(geom))[1:3]
    tel = Teleop(geom, _graded(params, tip_h - 0.05 - reach * math.tan(math.radians(-2.0)),
                               mode))
    floor = lambda target: tel.p.grade_height + target[2] * math.tan(tel.p.grade_slope)  # noqa
    t = 0.0
    tel.step(t, (np.zeros(3), 0.0), t, True, state=(y, f), state_time=t)
    # Down by 12 mm of stylus in 1 s: 13 cm of tip, 8 cm below the grade (position mode);
    # rate mode, 15 mm: 0.1 m/s down.
    down = 0.012 if mode == 'position' else 0.015
    lowest, ups = math.inf, []
    for k in range(1, 2500):
        t += 1e-3
        pos = np.array([0.0, -down * min(k / 1000, 1.0), 0.0])
        out = tel.step(t, (pos, 0.0), t, True, state=(y, f), state_time=t)
        lowest = min(lowest, out.target[1] - floor(out.target))
        ups.append(out.wrench[1])
        assert np.linalg.norm(out.wrench) <= params.max_force + 1e-9
    print(f"{mode}: the target at least {lowest * 1e3:.3f} mm above the grade; the floor's "
          f'push {ups[-1]:.2f} N')
    assert lowest >= -1e-12
    assert out.target[1] - floor(out.target) < 1e-3  # on it
    assert tel.setpoints_for(out.target) is not None
    # The floor pushes up as the wall does, wall_stiffness by the stylus' depth below it
    # (position: less the 5 mm to the grade; rate: the offset beyond the dead band), with
    # the pull toward the machine on top, saturated at the device's force.
    depth = down - (0.05 / params.scale[1] if mode == 'position' else params.rate_dead_band)
    assert 0.9 * params.wall_stiffness * depth <= ups[-1] <= params.max_force + 1e-9


def test_a_moving_machine_stops_on_the_grade_when_the_operator_pushes_8_cm_below(setup):
    """
    Lockstep, the simulated machine at 1 kHz.

    The stylus drives the tip down to 8 cm below a grade (in the air, 10 cm under the tip)
    and holds there; the tip stops on the grade, over-dig at most 1 cm.
    """
    from backhoe_dynamics.sim import Command, Simulator

    geom, params, model = setup
    dyn = load_dynamics_params('jd47')
    sim = Simulator(geom, dyn, theta0=_rest(geom))
    tel = Teleop(geom, params)
    tip_h, reach = tel.measured_target(sim.theta)[1:3]
    tel = Teleop(geom, _graded(params, tip_h - 0.10 - reach * math.tan(math.radians(-2.0))))
    rise = math.tan(tel.p.grade_slope)
    below = []
    for k in range(4000):
        t = k * 1e-3
        y, yd, f, _ = sim.readout()
        dy = -(0.18 / params.scale[1]) * min(t / 1.5, 1.0)  # 18 cm of tip: 8 below the grade
        out = tel.step(t, (np.array([0.0, dy, 0.0]), 0.0), t, True, state=(y, f, yd),
                       state_time=t)
        if out.length is not None:
            sim.set_command(Command(out.length, out.velocity))
        sim.step(1e-3)
        tip = bk.forward_kinematics(geom, sim.theta)[0]
        below.append(tel.p.grade_height + math.hypot(tip[0], tip[1]) * rise - tip[2])
    below = np.array(below)
    print(f'the tip at most {below.max() * 1e3:.1f} mm below the grade; in the last second '
          f'{-below[-1000:].max() * 1e3:.1f} to {-below[-1000:].min() * 1e3:.1f} mm above it')
    assert below.max() <= 0.01
    assert np.all(np.abs(below[-1000:]) <= 0.01)  # it rests on it


def test_the_grade_s_lift_through_a_link_does_not_ring_with_its_delay(setup):
    """
    GradeFloor.lift against a machine that sags 2 cm below its target, a round trip late.

    The machine's height is its target's (the grade + the lift) of 100 ms before, less
    the sag; the lift is the integral of how far the reading is below the grade.  Told the
    round trip, it comes up to the sag and the standoff for the round trip
    (GRADE_SAG_SPEED) without overshooting them (the lift of the last round trip taken
    off the reading's gap) and the machine rests the standoff above the grade; not told,
    the same integral runs past the sag and rings.
    """
    from backhoe_teleop.floor import GRADE_SAG_SPEED, GradeFloor

    geom = setup[0]
    dt, round_trip, sag = 1e-3, 0.1, 0.02

    def lifts(told: float) -> np.ndarray:
        floor = GradeFloor(geom, -0.6, 0.0)
        late = [0.0] * int(round(round_trip / dt))  # the lifts on their way to the machine
        out = []
        for k in range(3000):
            machine = -0.6 + late.pop(0) - sag
            out.append(floor.lift((0.0, machine, 1.5, 0.0), dt, k * dt, told))
            late.append(out[-1])
        return np.array(out)

    told, blind = lifts(round_trip), lifts(0.0)
    print(f'lift at most {told.max() * 1e3:.1f} mm told the round trip, '
          f'{blind.max() * 1e3:.1f} mm not; at 3 s {told[-1] * 1e3:.2f} mm')
    rest = sag + GRADE_SAG_SPEED * round_trip
    assert told.max() <= rest * 1.02 and abs(told[-1] - rest) < 0.001
    assert blind.max() > sag * 1.2  # the ringing the round trip takes away


def test_a_clock_s_offset_taken_for_a_link_lifts_the_target_a_centimetre_at_most(setup):
    """
    GradeFloor.lift told a round trip of seconds (an unstamped reading, clocks apart).

    A machine that rests where its target is: the lift settles on the standoff, which is
    GRADE_MAX_STANDOFF and no more, not GRADE_SAG_SPEED times the round trip.
    """
    from backhoe_teleop.floor import GRADE_MAX_STANDOFF, GradeFloor

    floor = GradeFloor(setup[0], -0.6, 0.0)
    lift, dt = 0.0, 1e-3
    for k in range(5000):
        lift = floor.lift((0.0, -0.6 + lift, 1.5, 0.0), dt, k * dt, 5.0)
    print(f'the lift at rest {lift * 1e3:.2f} mm')
    assert abs(lift - GRADE_MAX_STANDOFF) < 1e-4


def test_the_teleop_file_has_the_schemas_keys_and_no_other():
    """Every key of the shipped teleop file is one of params.KEYS, and each of those is in it."""
    from backhoe_kinematics.parameters import params_path
    from backhoe_teleop.params import KEYS
    import yaml

    def leaves(node, prefix=''):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from leaves(v, f'{prefix}{k}.')
        else:
            yield prefix[:-1]

    raw = yaml.safe_load(params_path('touch_jd47', 'backhoe_teleop').read_text())
    grouped = {k.key for k in KEYS if k.kind in ('axes', 'per_axis')}
    found = {next((g for g in grouped if leaf.startswith(g + '.')), leaf) for leaf in leaves(raw)}
    assert found == {k.key for k in KEYS}, found ^ {k.key for k in KEYS}
