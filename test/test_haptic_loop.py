"""
The closed haptic loop in lockstep.

Operator, teleop core and simulator at 1 kHz (tools/lockstep.py), no ROS, the
machine's speed plays no part: the digging cycle's goals, the force map carrying the
dig, the rates scaled together, and stability with delay (on the force path, or a
link's both ways) over the hand's stiffness range.
"""
from __future__ import annotations

import dataclasses

from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params
from backhoe_teleop.force import compression_force, rendered_magnitude
from backhoe_teleop.hand import cycle_in_device_space, load_operator_params
from backhoe_teleop.metrics import r_squared, soil_contact, step_figures
from conftest import machine_share
from lockstep import (closed_loop, DT, goal_figures, hand_range, LINGER, LOOP_GOALS,
                      step_response, Transport, unsettled)
import numpy as np
import pytest

TELEOP = load_teleop_params('touch_jd47')
CYCLE = digging_cycle()


# The force path's delay alone (s), or ('link', round trip s): the link both ways, half
# each way with its jitter and loss (link.one_way), the operator seeing the machine late.
DELAYS = (0.0, 0.005, 0.010, 0.020, ('link', 0.05), ('link', 0.1), ('link', 0.2),
          ('link', 0.4))


def _delay_id(d):
    return f'link{d[1] * 1e3:.0f}ms' if isinstance(d, tuple) else f'{d * 1e3:.0f}ms'


def _delayed(d) -> dict:
    """Return closed_loop's keywords for a delay of DELAYS."""
    if isinstance(d, tuple):
        return {'transport': Transport.through(d[1])}
    return {'force_delay': d}


DIGS = {'position-2ms': ('position', 0.002), 'position-20ms': ('position', 0.020),
        'rate-2ms': ('rate', 0.002), 'rate-20ms': ('rate', 0.020),
        'hybrid-20ms': ('hybrid', 0.020), 'position-link100ms': ('position', ('link', 0.1))}


# Each run's tests on the worker that ran it (make test's pytest-xdist workers).
@pytest.fixture(scope='module', params=[pytest.param(v, id=k, marks=pytest.mark.xdist_group(k))
                                        for k, v in DIGS.items()])
def dig(request):
    """Run the cycle in a mode, with a delay on the force path or through a link."""
    mode, delay = request.param
    with machine_share():  # to the end of what goal_figures judges
        return mode, delay, closed_loop(mode=mode, until_done=True, linger=LINGER,
                                        **_delayed(delay))


def test_the_closed_loop_digs_the_cycle_on_its_targets(dig):
    mode, delay, run = dig
    m = goal_figures(run, TELEOP)
    done = m['cycle_s']
    misses = np.array(list(m['waypoint_miss_m'].values()))
    print(f'{mode} mode, delay {_delay_id(delay)}: '
          f"tip vs target RMS {m['tip_target_rms_m'] * 1e3:.0f} mm, "
          f"max {m['tip_target_max_m'] * 1e3:.0f} mm; cycle {done:.1f} s "
          f'({done / CYCLE.duration:.2f}x); '
          f'waypoints missed by at most {misses.max() * 1e3:.0f} mm; '
          f"at the limit in the soil {m['force_at_limit_share_in_soil'] * 100:.1f} %; felt "
          f"besides the soil {m['felt_not_soil_rms_n']:.3f} N RMS, "
          f"{m['felt_not_soil_max_n']:.3f} N in the worst 2 s; soil force error "
          f"{m['soil_force_error_share'] * 100:.1f} % of the working load")
    assert run.phase[-1] >= CYCLE.duration and m['cycle_x'] <= LOOP_GOALS['cycle_x']
    assert m['tip_target_rms_m'] <= LOOP_GOALS['tip_target_rms_m']
    assert m['tip_target_max_m'] <= LOOP_GOALS['tip_target_max_m']
    # Every waypoint within 5 cm, those in the soil (plunge, drag, curl) too.
    assert np.all(misses <= LOOP_GOALS['waypoint_miss_max_m']), np.round(misses * 1e3)
    assert m['in_soil_share'] > 0.2  # it dug
    assert m['force_at_limit_share_in_soil'] <= LOOP_GOALS['force_at_limit_share_in_soil']
    assert np.all(np.linalg.norm(run.force, axis=1) <= TELEOP.max_force + 1e-9)
    # The soil felt as the machine meets it: the endpoint-force error of a teleoperated
    # log loader's (Parker, Salcudean & Lawrence 1993), within 10 % of the working load.
    assert m['soil_force_error_share'] <= 0.1


def test_a_cycle_through_a_200ms_link_reaches_every_waypoint_within_twice_its_time():
    """
    Position mode through a 200 ms round trip (link.one_way both ways, jitter and loss).

    What the link's issue asks there: the cycle done within 2x its nominal time, every
    waypoint within 5 cm, the soil dug and dumped.  The operator waits for a bucket
    that the delay holds back (hand.BucketWatcher).
    """
    run = closed_loop(transport=Transport.through(0.2), until_done=True,
                      duration=2.0 * CYCLE.duration + 1.0)
    m = goal_figures(run, TELEOP)
    misses = m['waypoint_miss_m']
    print(f"200 ms: cycle {m['cycle_s']:.1f} s ({m['cycle_x']:.2f}x); tip vs target RMS "
          f"{m['tip_target_rms_m'] * 1e3:.0f} mm, max {m['tip_target_max_m'] * 1e3:.0f} mm; "
          f'waypoints {({k: round(v * 1e3) for k, v in misses.items()})} mm; '
          f'{run.dumped[-1] * 1e3:.0f} L')
    assert m['cycle_x'] <= 2.0
    assert max(misses.values()) <= LOOP_GOALS['waypoint_miss_max_m'], misses
    assert run.dumped[-1] > 0.03
    assert np.all(np.linalg.norm(run.force, axis=1) <= TELEOP.max_force + 1e-9)


def test_the_rendered_force_follows_the_soil_through_the_map(dig):
    _, delay, run = dig
    # Through a link the readings, and the soil felt, come its one-way delay late.
    late = round(Transport.through(delay[1]).to_operator.delay / DT) if isinstance(
        delay, tuple) else 0
    soil = np.linalg.norm(run.soil[:len(run.soil) - late], axis=1)
    inside = soil_contact(run.soil[:len(run.soil) - late])
    Fc = compression_force(TELEOP)
    predicted = np.array([rendered_magnitude(TELEOP, f, Fc) for f in soil[inside]])
    rendered = np.linalg.norm(run.rendered_soil[late:][inside], axis=1)
    r2 = r_squared(rendered, predicted)
    print(f"rendered soil force against the map of the simulator's: R^2 {r2:.3f} over "
          f'{inside.sum()} samples, soil peak {soil.max() / 1e3:.1f} kN')
    assert r2 >= 0.9
    # Distinct forces through the dig: the map is not saturated where the soil is.
    assert rendered.max() < TELEOP.max_force - 0.5


def _stroke(tp):
    """
    Return a fast straight stroke in the air.

    The stylus from the cycle's start 3 cm out and 2 cm down in 0.3 s (the tip about 0.6 m
    out and 0.2 m down: more than the pump gives).
    """
    p0, pitch0 = cycle_in_device_space(tp, CYCLE, 0.0)
    d = np.array([0.0, -0.02, -0.03])

    def intent(phase):
        s = min(max((phase - 0.5) / 0.3, 0.0), 1.0)
        return p0 + s * d, float(pitch0)
    return intent


def _stroke_deviation(scaling):
    """Return the tip's largest distance (m) from a fast stroke's straight line, and its length."""
    # No leash and no tracking force: the setpoints' rates alone shape the path.
    tp = dataclasses.replace(TELEOP, rate_scaling=scaling, tracking_stiffness=0.0, leash=10.0)
    op = dataclasses.replace(load_operator_params('operator_touch'), stiffness=1000.0)
    run = closed_loop(duration=4.0, teleop=tp, operator=op, intent=_stroke(tp))
    a, b = run.tip[int(0.4 / DT)], run.tip[-1]
    u = (b - a) / np.linalg.norm(b - a)
    rel = run.tip - a
    return float(np.linalg.norm(rel - np.outer(rel @ u, u), axis=1).max()), np.linalg.norm(b - a)


def test_a_fast_stroke_keeps_its_direction_when_the_rates_are_scaled_together():
    together, length = _stroke_deviation('together')
    each, _ = _stroke_deviation('each')
    print(f'a {length * 1e3:.0f} mm stroke leaves its straight line by at most '
          f'{together * 1e3:.1f} mm with the rates scaled together, {each * 1e3:.1f} mm '
          'with each cylinder saturating on its own')
    assert length > 0.3
    assert together < 0.8 * each


STIFFNESS = hand_range()


@pytest.mark.parametrize('delay', DELAYS, ids=_delay_id)
@pytest.mark.parametrize('stiffness', STIFFNESS, ids=lambda k: f'K{k:.0f}')
def test_a_step_settles_with_delay_over_the_hands_stiffness_range(delay, stiffness):
    run = step_response(stiffness, **_delayed(delay))
    f = step_figures(run.t, run.stylus)
    print(f'delay {_delay_id(delay)}, hand {stiffness:.0f} N/m: stylus wobble (RMS about its '
          f"running mean) {f['wobble_settling_m'] * 1e3:.3f} mm while settling, "
          f"{f['wobble_middle_m'] * 1e3:.3f} then {f['wobble_late_m'] * 1e3:.3f} mm; range "
          f"after 5 s {f['range_late_m'] * 1e3:.2f} mm; observer min {run.energy.min():.4f} J; "
          f'controller on {np.mean(run.damping > 0) * 100:.0f} %')
    assert not unsettled(f), unsettled(f)
    # The passivity controller keeps the observed energy from going negative, short of
    # what its damping limit allows.
    assert run.energy.min() > -0.01
    assert np.all(np.linalg.norm(run.force, axis=1) <= TELEOP.max_force + 1e-9)


def test_two_cycles_along_a_design_grade_leave_their_floor_on_the_grade():
    """
    Position mode, a level grade 0.6 m under the boom pivot, 24 cm under the ground.

    The cycle's intent meets it in the plunge and runs 30-40 cm below it through the drag
    and the curl, so the bucket cuts along it over more than a metre of reach; twice, the
    second plunge into the cut the first left.  The cut's floor within 1 cm below the
    grade anywhere (over-dig) and 3 cm above it over the cut's length (under-dig), in the
    session's metrics.
    """
    from backhoe_kinematics.grade import DesignGrade
    from backhoe_teleop.metrics import grade_figures

    grade = DesignGrade(-0.6, 0.0)
    tp = dataclasses.replace(TELEOP, grade_enabled=True, grade_height=grade.height)
    run = closed_loop(force_delay=0.002, teleop=tp, cycles=2, until_done=True)
    g = grade_figures(run.tip, grade)
    print(f"over-dig {g['over_dig_m'] * 1e3:.1f} mm, under-dig {g['under_dig_m'] * 1e3:.1f} mm "
          f"over a cut of {g['cut_length_m']:.2f} m; {run.dumped[-1] * 1e3:.0f} L moved")
    assert g['over_dig_m'] <= 0.01
    assert g['under_dig_m'] <= 0.03 and g['cut_length_m'] >= 1.0
    assert run.dumped[-1] > 0.06  # it still dug, twice


def test_the_lever_operator_cuts_along_a_design_grade_and_stays_above_it():
    """
    Levers (ISO), the same grade, the rule-based lever operator through two cycles.

    It pushes the boom down toward the plunge's waypoint below the grade and drags and
    curls the bucket in the soil on it: the levers stop at the grade, none takes a machine
    below it lower (GradeFloor.hold_levers), where the soil holds the machine below
    targets on it the boom's target rises with the floor's lift (GradeFloor.raise_boom),
    and the operator feathers the boom up where the grade holds the tip, so the cut runs
    on along it.  Over-dig within 1 cm, under-dig within 3 cm over a cut of a metre.
    """
    from backhoe_kinematics.grade import DesignGrade
    from backhoe_teleop.metrics import grade_figures

    grade = DesignGrade(-0.6, 0.0)
    tp = dataclasses.replace(TELEOP, grade_enabled=True, grade_height=grade.height)
    run = closed_loop(force_delay=0.002, teleop=tp, mode='levers', cycles=2, until_done=True,
                      duration=6.0 * CYCLE.duration)
    g = grade_figures(run.tip, grade)
    print(f"levers: over-dig {g['over_dig_m'] * 1e3:.1f} mm, under-dig "
          f"{g['under_dig_m'] * 1e3:.1f} mm over a cut of {g['cut_length_m']:.2f} m; "
          f'{run.dumped[-1] * 1e3:.0f} L moved')
    assert g['over_dig_m'] <= 0.01
    assert g['under_dig_m'] <= 0.03 and g['cut_length_m'] >= 1.0
    assert run.dumped[-1] > 0.06  # it dug, twice


def test_a_late_link_is_no_fault_and_one_that_drops_holds_then_resumes():
    """
    Position mode through the link (link.one_way) of 400 ms round trip, with its jitter and loss.

    Once driving, the teleop never holds, and the cycle ends, its soil dumped.  The link
    down both ways for 0.8 s in the drag: the teleop holds ('cylinder state too old')
    within state_timeout of the last reading that crossed, and drives on when they come
    again.
    """
    slow = Transport.through(0.4)
    run = closed_loop(force_delay=0.002, transport=slow, until_done=True,
                      duration=3.0 * CYCLE.duration)
    driving = np.flatnonzero(run.hold == '')
    holds = set(run.hold[driving[0]:])
    print(f'400 ms: holds after the start {holds - {""}}, cycle done at {run.t[-1]:.1f} s, '
          f'{run.dumped[-1] * 1e3:.0f} L')
    assert holds == {''} and run.phase[-1] >= CYCLE.duration
    assert run.dumped[-1] > 0.03  # it completes: dug and dumped
    down = dataclasses.replace(slow, outage=(10.0, 10.8))
    run = closed_loop(force_delay=0.002, transport=down, duration=13.0)
    held = np.flatnonzero(run.hold == 'cylinder state too old')
    last_in = 10.0 + slow.to_operator.delay + slow.to_operator.jitter  # at the latest
    print(f'0.8 s down: held {run.t[held[0]]:.3f}..{run.t[held[-1]]:.3f} s, other holds '
          f'{set(run.hold[driving[0]:]) - {"", "cylinder state too old"}}')
    assert held.size and run.t[held[0]] <= last_in + TELEOP.state_timeout + 2 * DT
    assert run.t[held[-1]] <= 10.8 + last_in - 10.0 + 2 * DT  # the first reading back
    assert set(run.hold[driving[0]:]) == {'', 'cylinder state too old'}
    assert run.t[held[-1]] < run.t[-1] - 1.0  # and drives on
