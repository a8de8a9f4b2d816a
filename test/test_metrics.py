"""
Session figures.

session_metrics on series with known answers, and ``ros2 run backhoe_bag metrics`` on the
session bag in bags/.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from backhoe_teleop.metrics import format_metrics, r_squared, session_metrics
from conftest import run_tool
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_session_metrics_on_series_with_known_answers():
    t = np.arange(0.0, 10.0, 0.01)
    tip = np.column_stack([np.sin(t), np.zeros_like(t), np.zeros_like(t)])
    # The target leads by a constant 3 cm in y: RMS and max 3 cm.
    target = tip + np.array([0.0, 0.03, 0.0])
    force = np.column_stack([np.full_like(t, 3.3 * (t > 8.0) + 1.0 * (t <= 8.0)),
                             np.zeros_like(t), np.zeros_like(t)])
    soil = t > 6.0  # in the soil for the last 4 s, at the limit for the last 2 of them
    energy = (t, -0.01 * np.sin(t))
    m = session_metrics((t, tip), (t, target), (t, force), 3.3, in_soil=(t, soil), energy=energy)
    assert m['tip_target_rms_m'] == pytest.approx(0.03)
    assert m['tip_target_max_m'] == pytest.approx(0.03)
    assert m['cycle_time_s'] == pytest.approx(t[-1])
    assert m['force_peak_n'] == pytest.approx(3.3)
    assert m['force_at_limit_share'] == pytest.approx(0.2, abs=0.002)
    assert m['force_at_limit_share_in_soil'] == pytest.approx(0.5, abs=0.005)
    assert m['in_soil_share'] == pytest.approx(0.4, abs=0.002)
    assert m['passivity_energy_min_j'] == pytest.approx(-0.01, abs=1e-5)
    # The operator meant the tip 4 cm higher all along.
    intent = (t, tip + np.array([0.0, 0.0, 0.04]))
    m = session_metrics((t, tip), (t, target), (t, force), 3.3, intent=intent)
    assert m['tip_intent_rms_m'] == pytest.approx(0.04)
    assert m['tip_intent_max_m'] == pytest.approx(0.04)
    # The tip swings through x = -1..1 on y = z = 0: it passes through the first
    # waypoint, comes within 5 cm of the second after it, and 2 m off the third's x = 3.
    waypoints = [('on', (0.5, 0.0, 0.0)), ('near', (0.0, 0.05, 0.0)), ('off', (3.0, 0.0, 0.0))]
    m = session_metrics((t, tip), (t, target), (t, force), 3.3, waypoints=waypoints)
    assert m['waypoint_miss_m']['on'] == pytest.approx(0.0, abs=5e-3)
    assert m['waypoint_miss_m']['near'] == pytest.approx(0.05, abs=1e-4)  # at t = 3.14
    assert m['waypoint_miss_m']['off'] == pytest.approx(2.0, abs=1e-4)
    assert m['waypoint_miss_max_m'] == m['waypoint_miss_m']['off']
    assert 'off 2000 mm' in format_metrics(m)
    # In their order: a tip that ran from the first waypoint to the second never went
    # back toward the third, though it passed 0.3 m from it before the second.
    line = np.column_stack([t / 10.0, np.zeros_like(t), np.zeros_like(t)])
    m = session_metrics((t, line), (t, line), (t, force), 3.3,
                        waypoints=[('start', (0.0, 0.0, 0.0)), ('end', (1.0, 0.0, 0.0)),
                                   ('back', (0.0, 0.0, 0.3))])
    assert m['waypoint_miss_m']['start'] == pytest.approx(0.0)
    assert m['waypoint_miss_m']['end'] == pytest.approx(0.001, abs=1e-6)
    assert m['waypoint_miss_m']['back'] == pytest.approx(math.hypot(0.999, 0.3), abs=1e-6)
    empty = session_metrics(None, None, None, 3.3)
    assert empty['tip_target_rms_m'] is None and empty['targets'] == 0
    assert empty['soil_moved_m3'] is None and empty['dumps'] == 0
    assert empty['tip_intent_rms_m'] is None and empty['waypoint_miss_m'] is None


def test_soil_moved_per_cycle_and_per_hour():
    # Half an hour (the load's span), 30 L poured in each of 3 dumps after 10 L before.
    t = np.linspace(0.0, 1800.0, 100)
    dumps = np.minimum(np.floor(t / 500.0), 3.0)
    dumped = 0.010 + 0.030 * dumps
    m = session_metrics(None, None, None, 3.3, load=(t, np.column_stack([dumped, dumps])))
    assert m['dumps'] == 3 and m['soil_moved_m3'] == pytest.approx(0.090)
    assert m['soil_moved_per_cycle_m3'] == pytest.approx(0.030)
    assert m['soil_moved_per_hour_m3'] == pytest.approx(0.180)


def test_r_squared():
    x = np.linspace(0.0, 1.0, 50)
    assert r_squared(x, x) == 1.0
    assert r_squared(np.full(50, x.mean()), x) == pytest.approx(0.0)
    assert math.isnan(r_squared(x, np.ones(50)))


def test_metrics_of_the_session_bag_print_and_write_json(ros, tmp_path):
    bag = ROOT / 'bags' / 'dig_cycle_teleop_jd47'
    out = tmp_path / 'm.json'
    code, text = run_tool(ros, 'backhoe_bag', 'metrics', str(bag), '--json', str(out), timeout=300)
    assert code == 0, text
    assert 'tip vs target: RMS' in text and 'cycle time' in text, text
    m = json.loads(out.read_text())
    assert m['targets'] > 100 and 0 < m['tip_target_rms_m'] < 1.0
    assert 0 < m['force_peak_n'] <= 3.3 + 1e-9 and m['cycle_time_s'] > 10
    # The loop's streams while the teleop drove: the session's stylus played at 250 Hz.
    assert set(m['loop']) == {'/haptic/pose', '/haptic/force_feedback',
                              '/backhoe/cylinders/state', '/backhoe/cylinders/command'}
    f = m['loop']['/haptic/force_feedback']
    assert 100 < f['rate_hz'] <= 260 and 0 < f['gap_p99_s'] <= f['gap_max_s'] < 1.0, f
    assert 'while driving, /haptic/force_feedback' in text, text


def test_a_streams_rate_and_gaps_over_a_window():
    from backhoe_teleop.metrics import cadence

    # 1 kHz for a second with one stall of 50 ms, then nothing until 5 s.
    t = np.concatenate([np.arange(0.0, 0.5, 1e-3), np.arange(0.55, 1.0, 1e-3), [5.0]])
    f = cadence(t, 0.0, 1.0)
    assert f['gap_max_s'] == pytest.approx(0.051)
    assert f['gap_p99_s'] == pytest.approx(1e-3)
    assert f['rate_hz'] == pytest.approx((len(t) - 2) / 0.999)
    assert cadence(t)['gap_max_s'] == pytest.approx(5.0 - 0.999)  # no window: all
    assert cadence(np.random.default_rng(0).permutation(t), 0.0, 1.0) == f  # any order
    assert cadence([1.0], 0.0, 2.0) == dict.fromkeys(('rate_hz', 'gap_p99_s', 'gap_max_s'))


def test_metrics_of_a_missing_bag_is_one_line_and_status_1(ros, tmp_path):
    code, text = run_tool(ros, 'backhoe_bag', 'metrics', str(tmp_path / 'nothing'), timeout=120)
    assert code == 1 and 'metrics:' in text and 'Traceback' not in text, text


def test_the_cut_s_floor_against_a_design_grade():
    """
    A tip that dips 8 mm below a level grade once.

    And rides 2 cm above it over one 10 cm stretch of a 1 m cut: over-dig 8 mm, under-dig 2
    cm over 1 m.
    """
    from backhoe_kinematics.grade import DesignGrade
    from backhoe_teleop.metrics import grade_figures

    grade = DesignGrade(-0.9, 0.0)
    reach = np.linspace(1.5, 2.5, 1001)
    z = np.full_like(reach, -0.9)
    z[(reach > 1.8) & (reach < 1.9)] += 0.02
    z[500] -= 0.008
    tips = np.column_stack([reach, np.zeros_like(reach), z])
    path = np.vstack([tips, [[2.5, 0.0, 0.0], [1.5, 0.0, 0.0]]])  # in and out of the cut
    g = grade_figures(path, grade)
    assert g['over_dig_m'] == pytest.approx(0.008)
    assert g['under_dig_m'] == pytest.approx(0.02)
    assert g['cut_length_m'] == pytest.approx(1.0)
    t = np.arange(len(path)) * 0.01
    m = session_metrics((t, path), None, None, 3.3, grade=grade)
    assert m['over_dig_m'] == pytest.approx(0.008)
    assert session_metrics((t, path), None, None, 3.3)['over_dig_m'] is None


def test_what_is_felt_besides_the_soil_and_the_soil_force_error():
    """
    A stylus force that renders a soil force through the map, plus a 7 Hz shake and a slow pull.

    The shake (0.05 N amplitude, in one 2 s stretch) is what is felt besides the soil; the
    slow pull is below FELT_BAND.  The soil's part, rendered 10 % too strong at 100 Hz,
    stands for a soil force that much stronger through the map's inverse: the error.
    """
    from backhoe_teleop import load_teleop_params
    from backhoe_teleop.force import compression_force, soil_from_rendered, soil_on_stylus
    from backhoe_teleop.metrics import felt_figures, FELT_BAND, FELT_WINDOW

    params = load_teleop_params('touch_jd47')
    Fc = compression_force(params)
    t = np.arange(0.0, 10.0, 1e-3)
    swing = 0.3
    tip = np.column_stack([2.0 * np.cos(swing) * np.ones_like(t),
                           2.0 * np.sin(swing) * np.ones_like(t), np.full_like(t, -0.9)])
    # The soil pushes the bucket back and up with a force that rises and falls over 10 s.
    soil = np.outer(20e3 * np.sin(np.pi * t / 10.0), [-np.cos(swing), -np.sin(swing), 0.5])
    rendered = np.array([soil_on_stylus(params, Fc, swing, -f) for f in soil])
    assert soil_from_rendered(params, float(np.linalg.norm(rendered[5000])), Fc) == (
        pytest.approx(float(np.linalg.norm(soil[5000]))))  # the inverse of the map
    shake = np.where((t > 4.0) & (t < 4.0 + FELT_WINDOW), 0.05 * np.sin(2 * np.pi * 7.0 * t), 0.0)
    slow = 0.2 * np.sin(2 * np.pi * 0.2 * t)
    force = rendered + np.column_stack([np.zeros_like(t), shake, slow])
    part = (t[::10], 1.1 * rendered[::10])
    m = felt_figures(params, (t, force), (t, soil), (t, tip), part)
    assert FELT_BAND < 7.0
    assert m['felt_not_soil_max_n'] == pytest.approx(0.05 / math.sqrt(2), rel=0.05)
    assert m['felt_not_soil_rms_n'] == pytest.approx(
        0.05 / math.sqrt(2) * math.sqrt(FELT_WINDOW / 10.0), rel=0.05)
    inside = np.linalg.norm(soil[::10], axis=1) > 1.0
    felt = np.array([soil_from_rendered(params, f, Fc)
                     for f in np.linalg.norm(part[1][inside], axis=1)])
    err = felt - np.linalg.norm(soil[::10][inside], axis=1)
    assert np.all(err[felt > params.soil_dead_band] > 0.0)  # stronger, as rendered
    assert m['soil_force_error_share'] == pytest.approx(
        np.sqrt(np.mean(err ** 2)) / params.full_scale)
    assert 0.01 < m['soil_force_error_share'] < 0.1
    assert felt_figures(params, (t, force), (t, soil), (t, tip))['soil_force_error_share'] is None
    assert felt_figures(params, (t, force), None, (t, tip))['felt_not_soil_rms_n'] is None


def test_a_links_delay_and_loss_from_the_times_on_its_two_sides():
    from backhoe_teleop.metrics import link_figures

    rng = np.random.default_rng(2)
    stamps = np.arange(1000) * 0.002
    sent = stamps + 5.0  # the bag has each on the sending side 5 s after its stamp
    delay = 0.05 + 0.005 * rng.uniform(-1, 1, 1000)
    kept = rng.uniform(size=1000) > 0.02
    kept[[10, 11, 12]] = False
    f = link_figures((stamps, sent), (stamps[kept], (sent + delay)[kept]))
    assert f['lost_share'] == pytest.approx(1 - kept.mean())
    assert f['delay_median_s'] == pytest.approx(np.median(delay[kept]))
    assert f['delay_max_s'] == pytest.approx(delay[kept].max())
    assert 0.045 <= f['delay_p99_s'] <= 0.055
    # A stamp the sending side never had is no delay: all lost, no delay known.
    f = link_figures((stamps, sent), (np.array([99.0]), np.array([1.0])))
    assert f['delay_median_s'] is None and f['lost_share'] == 1.0
    assert link_figures(([], []), ([], []))['lost_share'] is None
