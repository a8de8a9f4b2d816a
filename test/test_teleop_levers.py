"""
The teleop core in levers mode.

A gamepad's sticks as the valve levers, the ISO and SAE patterns axis by axis, the dead
band, the holds, the pump's share, the grade.
"""
from __future__ import annotations

import dataclasses
import math

from backhoe_dynamics.params import load_dynamics_params
import backhoe_kinematics as bk
from backhoe_kinematics.parameters import ParameterError, params_path
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.levers import lever_rates, load_lever_pattern
import numpy as np
import pytest
import yaml

# The patterns as the standards lay them out, on the Xbox layout of joy_linux (axes 0/1
# left stick x/y, 3/4 right stick x/y, +1 left or forward): (axis, +1 or -1) -> the
# function and its way.
STANDARD = {
    'iso': {(0, 1): ('swing', 'left'), (0, -1): ('swing', 'right'),
            (1, 1): ('stick', 'out'), (1, -1): ('stick', 'in'),
            (4, 1): ('boom', 'down'), (4, -1): ('boom', 'up'),
            (3, 1): ('bucket', 'curl'), (3, -1): ('bucket', 'dump')},
    'sae': {(0, 1): ('swing', 'left'), (0, -1): ('swing', 'right'),
            (1, 1): ('boom', 'down'), (1, -1): ('boom', 'up'),
            (4, 1): ('stick', 'out'), (4, -1): ('stick', 'in'),
            (3, 1): ('bucket', 'curl'), (3, -1): ('bucket', 'dump')},
}
CASES = [(p, a, v) for p, table in STANDARD.items() for (a, v) in table]


@pytest.fixture(scope='module')
def setup():
    geom = bk.load_geometry('jd47')
    params = dataclasses.replace(load_teleop_params('touch_jd47'), mode='levers')
    theta = load_dynamics_params('jd47').rest_pose
    return geom, params, theta, bk.joints_to_cylinders(geom, theta)


def _sticks(axis=None, value=0.0):
    axes = [0.0] * 6
    if axis is not None:
        axes[axis] = value
    return axes


def _drive(tel, y, axes, seconds, enable=True, axes_age=0.0):
    """Step at 100 Hz with the machine still at y; return the last Output."""
    out = None
    for k in range(int(round(seconds / 0.01))):
        t = 0.01 * k
        out = tel.step_levers(t, axes, t - axes_age, enable, False,
                              (y, np.zeros(5), np.zeros(5)), t)
    return out


def _ways(geom, y0, y1):
    """Return what moved from lengths y0 to y1: swing (rad), tip height, reach (m), phi (rad)."""
    (q0, q1) = (bk.cylinders_to_joints(geom, y) for y in (y0, y1))
    (p0, a0), (p1, a1) = (bk.forward_kinematics(geom, q) for q in (q0, q1))
    return {'swing': q1[0] - q0[0], 'height': p1[2] - p0[2],
            'reach': math.hypot(*p1[:2]) - math.hypot(*p0[:2]), 'phi': a1 - a0}


@pytest.mark.parametrize('pattern, axis, value', CASES,
                         ids=[f"{p}-axis{a}-{'+' if v > 0 else '-'}" for p, a, v in CASES])
def test_each_stick_axis_moves_the_function_its_standard_says(setup, pattern, axis, value):
    geom, params, theta, y = setup
    tel = Teleop(geom, dataclasses.replace(params, lever_pattern=pattern))
    out = _drive(tel, y, _sticks(axis, value), 0.3)
    assert out.hold is None
    function, way = STANDARD[pattern][(axis, value)]
    moved = out.length - y
    mine = {'swing': (0, 1), 'boom': (2,), 'stick': (3,), 'bucket': (4,)}[function]
    assert all(abs(moved[i]) > 1e-3 for i in mine)
    assert all(abs(moved[i]) < 1e-12 for i in range(5) if i not in mine)  # no coordination
    d = _ways(geom, y, out.length)
    sign = 1 if way in ('left', 'up', 'out', 'dump') else -1
    measure = {'swing': 'swing', 'boom': 'height', 'stick': 'reach', 'bucket': 'phi'}[function]
    assert sign * d[measure] > 0, d  # curl: phi (eq. 16) falls


def test_within_the_dead_band_nothing_moves_and_past_it_the_rate_grows(setup):
    geom, params, theta, y = setup
    out = _drive(Teleop(geom, params), y, _sticks(4, 0.9 * params.lever_dead_band), 0.3)
    assert out.hold is None and np.array_equal(out.length, y)
    pattern = load_lever_pattern('iso')
    booms = [lever_rates(pattern, params.lever_rate, params.lever_dead_band,
                         _sticks(4, -value))[1] for value in (0.3, 0.6, 1.0, 1.5)]
    assert 0 < booms[0] < booms[1] < booms[2] == booms[3] == params.lever_rate[1]
    assert booms[0] == pytest.approx(params.lever_rate[1] * (0.3 - params.lever_dead_band)
                                     / (1 - params.lever_dead_band))


@pytest.mark.parametrize('axes, age, enable, why', [
    (None, 0.0, True, 'no Joy'),
    (_sticks(4, 1.0), 0.6, True, 'Joy too old'),
    (_sticks(4, math.nan), 0.0, True, 'Joy axis 4 is nan'),
    ([1.0, 1.0, 0.0], 0.0, True, 'the Joy has 3 axes, no axis 4'),
    (_sticks(4, 1.0), 0.0, False, 'deadman released'),
])
def test_a_bad_or_missing_joy_holds_where_the_machine_is(setup, axes, age, enable, why):
    geom, params, theta, y = setup
    out = _drive(Teleop(geom, params), y, axes, 0.2, enable=enable, axes_age=age)
    assert out.hold == why
    assert np.array_equal(out.length, y) and not np.any(out.wrench)


def test_all_levers_at_full_share_the_pump_and_stay_inside_the_strokes(setup):
    """
    Six seconds of all four sticks at full, the machine following its setpoints.

    The flows they ask are the pump's, but for a cylinder braking at its acceleration limit
    (at its stroke's margin, a swing cylinder through its dead point) for a few steps.
    """
    geom, params, theta, y = setup
    tel = Teleop(geom, params)
    c = geom.cylinders
    lengths, flows = y.copy(), []
    for k in range(600):
        t = 0.01 * k
        out = tel.step_levers(t, [1.0, -1.0, 0.0, 1.0, -1.0, 0.0], t, True, False,
                              (lengths, np.zeros(5), np.zeros(5)), t)
        v = out.velocity
        flows.append(sum((c.area_head[i] if v[i] > 0 else c.area_rod[i]) * abs(v[i])
                         for i in range(5)) / params.pump_flow)
        assert np.all(out.length >= tel.y_lo - 1e-12) and np.all(out.length <= tel.y_hi + 1e-12)
        lengths = out.length
    flows = np.array(flows)
    print(f"flow over the pump's: max {flows.max():.3f}, {np.sum(flows > 1 + 1e-9)} of 600 steps")
    assert flows.max() <= 1.05 and np.sum(flows > 1 + 1e-9) <= 12
    assert np.sum(flows > 0.99) > 100  # the pump is what limits them
    assert np.max(np.abs(lengths - y)) > 0.05  # they went somewhere


def test_a_lever_that_would_take_the_tip_below_the_grade_stops_at_it(setup):
    """
    Lockstep, the simulated machine at 1 kHz, the levers stepped at 100 Hz.

    Boom down at full stick toward a grade 10 cm under the tip, held there 3.5 s; the tip
    comes down onto it no faster than the floor lets it (GradeFloor.approach_levers) and
    stops on it (over-dig at most 1 cm, resting within 1 cm from 2.5 s), and raising the
    boom still works.
    """
    from backhoe_dynamics.sim import Command, Simulator

    geom, params, theta, y = setup
    sim = Simulator(geom, load_dynamics_params('jd47'), theta0=theta)
    height = Teleop(geom, params).measured_target(theta)[1] - 0.10
    tel = Teleop(geom, dataclasses.replace(params, grade_enabled=True, grade_height=height))
    boom = tel.pattern.axis[1]
    below = []
    for k in range(4500):
        t = k * 1e-3
        ys, yd, f, _ = sim.readout()
        if k % 10 == 0:
            lever = 1.0 if t < 3.5 else -1.0  # forward, boom down (ISO), then back, up
            out = tel.step_levers(t, _sticks(boom, lever), t, True, False, (ys, f, yd), t)
            assert out.hold is None
            sim.set_command(Command(out.length, out.velocity))
        sim.step(1e-3)
        below.append(height - bk.forward_kinematics(geom, sim.theta)[0][2])
    below = np.array(below)
    print(f'the tip at most {below.max() * 1e3:.1f} mm below the grade; from 2.5 s to 3.5 s '
          f'{below[2500:3500].min() * 1e3:.1f} to {below[2500:3500].max() * 1e3:.1f} mm '
          f'below it; raised {-below[-1] * 1e3:.0f} mm above it at the end')
    assert below.max() <= 0.01
    assert np.all(np.abs(below[2500:3500]) <= 0.01)
    assert below[-1] < -0.05


def _lowering_ways(geom, y):
    """Return ({boom, stick index: +1 where lengthening it lowers the tip}, the tip's height m)."""
    from backhoe_teleop.floor import GradeFloor
    from backhoe_teleop.levers import CYLINDER

    probe = GradeFloor(geom, 0.0, 0.0)  # below(): the tip's depth under height 0
    ways = {i: np.sign(probe.below(y + 0.01 * np.eye(5)[i], 0.0) - probe.below(y, 0.0))
            for i in CYLINDER[:2]}
    return ways, -probe.below(y, 0.0)


def test_a_boom_running_up_does_not_let_the_stick_take_its_target_below_the_grade(setup):
    """
    GradeFloor.stop_levers keeps the targets above the grade, not only where they brake to.

    A boom whose run-on upward would lift the braked tip above the grade does not let a
    stick step take the targets under it.
    """
    from backhoe_teleop.floor import GradeFloor
    from backhoe_teleop.levers import CYLINDER

    geom, _, _, y0 = setup
    boom, stick = CYLINDER[:2]
    ways, tip = _lowering_ways(geom, y0)
    floor = GradeFloor(geom, tip - 0.01, 0.0)  # the tip 1 cm above it
    y1 = y0 + ways[stick] * 0.05 * np.eye(5)[stick]  # a stick step well past the grade
    brake = -ways[boom] * 0.2 * np.eye(5)[boom]  # the boom's run-on lifting the tip
    assert floor.below(y1, 0.0) > 0.01 and floor.below(y1 + brake, 0.0) < 0.0
    y = floor.stop_levers(y0, y1, 0.0, brake)
    assert -0.001 <= floor.below(y, 0.0) <= 0.0  # stopped on the grade, not past it
    assert abs(y[stick] - y0[stick]) > 0.0
    assert np.array_equal(np.delete(y, stick), np.delete(y0, stick))


def test_a_machine_below_the_grade_is_taken_no_lower_by_any_lever(setup):
    """
    GradeFloor.hold_levers: the machine's tip 1 cm under the grade (a bucket curling in the soil).

    A target that would take it lower (the stick's step) is held at the machine's length;
    one that lifts it (the boom's) passes as it is; with the tip above, nothing is held.
    """
    from backhoe_teleop.floor import GradeFloor
    from backhoe_teleop.levers import CYLINDER

    geom, _, _, y_now = setup
    boom, stick = CYLINDER[:2]
    ways, tip = _lowering_ways(geom, y_now)
    floor = GradeFloor(geom, tip + 0.01, 0.0)  # the tip 1 cm under it
    y = y_now + 0.02 * (ways[stick] * np.eye(5)[stick] - ways[boom] * np.eye(5)[boom])
    held = floor.hold_levers(y_now, y, 0.0)
    assert held[stick] == y_now[stick]  # lowering: held where the machine is
    assert held[boom] == y[boom]  # lifting: as the lever put it
    assert floor.below(held, 0.0) < floor.below(y_now, 0.0)
    assert np.array_equal(floor.hold_levers(y_now, y, -0.02), y)  # 1 cm above: free


def test_a_pattern_with_two_functions_on_one_axis_or_no_name_is_refused(tmp_path, setup):
    geom, params, theta, y = setup
    raw = yaml.safe_load(params_path('levers_iso', 'backhoe_teleop').read_text())
    raw['levers']['boom']['axis'] = raw['levers']['stick']['axis']
    path = tmp_path / 'same_axis.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParameterError, match='two functions on one axis'):
        load_lever_pattern(path)
    with pytest.raises(ParameterError, match='unknown lever pattern'):
        load_lever_pattern('din')
    tel = Teleop(geom, params)
    with pytest.raises(ValueError, match='levers.pattern'):
        tel.set_params(dataclasses.replace(params, lever_pattern=str(path)))
    assert tel.p.lever_pattern == 'iso'


def test_the_lever_operator_pushes_one_or_two_levers_the_same_through_either_pattern(setup):
    """
    Wherever the machine is.

    The rule-based operator pushes at most two sticks, and the ISO and SAE pads it holds ask
    the machine the same rates (the patterns round-trip).
    """
    from backhoe_kinematics.trajectory import digging_cycle
    from backhoe_teleop.lever_operator import LeverOperator

    geom, params, theta, y = setup
    cycle = digging_cycle()
    ops = {n: LeverOperator(geom, params, load_lever_pattern(n), cycle) for n in ('iso', 'sae')}
    lo, hi = geom.joint_range
    rng = np.random.default_rng(7)
    pushed = 0
    for k in range(40):
        q = theta if k == 0 else lo + rng.uniform(0.2, 0.8, 4) * (hi - lo)
        lengths = bk.joints_to_cylinders(geom, q)
        for op in ops.values():
            op.index = k % len(op.goals)
        axes = {n: op.step(0.3 * k, q, lengths) for n, op in ops.items()}
        rates = {n: lever_rates(ops[n].pattern, params.lever_rate, params.lever_dead_band, a)
                 for n, a in axes.items()}
        assert all(sum(1 for x in a if x != 0.0) <= 2 for a in axes.values())
        assert np.allclose(rates['iso'], rates['sae'], atol=1e-12)
        pushed += any(x != 0.0 for x in axes['iso'])
    assert pushed > 30


def test_the_lever_operator_digs_the_cycle_in_lockstep():
    """
    The lever operator on the ISO pad walks every waypoint of the report's cycle.

    In the simulated soil, and fills and empties the bucket.
    """
    from backhoe_kinematics.trajectory import digging_cycle
    from lockstep import closed_loop

    cycle = digging_cycle()
    run = closed_loop(mode='levers', until_done=True, duration=2.0 * cycle.duration)
    print(f'levers: the cycle in {run.t[-1]:.1f} s, {run.dumped[-1] * 1e3:.0f} L poured, '
          f'peak load {run.load.max():.0f} kg')
    assert run.phase[-1] == len(cycle.waypoints)  # every waypoint, the last included
    assert run.dumped[-1] > 0.03 and run.load.max() > 50.0
