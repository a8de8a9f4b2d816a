"""The digging cycle: reachable inside the strokes all the way round, and smooth."""
from __future__ import annotations

import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import DIGGING_CYCLE, digging_cycle
import numpy as np


def test_cycle_stays_inside_the_strokes(geom):
    scale = geom.dh.a.sum() / bk.load_geometry('jd47').dh.a.sum()
    cycle = digging_cycle(scale)
    t = np.arange(0.0, cycle.duration, 0.002)
    p, phi, v = cycle.sample(t)
    theta = bk.reverse_kinematics(geom, p, phi)  # raises if any sample is unreachable
    y = bk.joints_to_cylinders(geom, theta)  # raises if any length leaves a stroke
    np.testing.assert_allclose(bk.forward_kinematics(geom, theta)[0], p, atol=1e-9)
    # It digs: the tip goes below the ground (14 in under the boom pivot), and comes back.
    assert p[:, 2].min() < -0.3556 * scale - 0.3
    np.testing.assert_allclose(cycle.sample(cycle.duration)[0], p[0], atol=1e-12)
    # Velocity is the derivative of position, and no cylinder jumps between samples.
    np.testing.assert_allclose(np.gradient(p, t, axis=0)[1:-1], v[1:-1], atol=2e-3)
    assert np.max(np.abs(np.diff(y, axis=0))) < 0.01


def test_waypoints_are_hit_at_their_times():
    cycle = digging_cycle()
    for w, tk in zip(DIGGING_CYCLE, cycle.times):
        p, phi, v = cycle.sample(tk)
        assert abs(np.hypot(p[0], p[1]) - w.r) < 1e-12
        assert abs(p[2] - w.z) < 1e-12 and abs(phi - w.phi) < 1e-12
        assert np.linalg.norm(v) < 1e-12
    assert cycle.phase(0.5) == 'reach out'


def test_waypoint_tips_are_the_waypoints_scaled():
    for scale in (1.0, 1.7):
        tips = digging_cycle(scale).waypoint_tips()
        assert [name for name, _ in tips] == [w.name for w in DIGGING_CYCLE]
        for w, (_, p) in zip(DIGGING_CYCLE, tips):
            np.testing.assert_allclose(p, [scale * w.r * np.cos(w.swing),
                                           scale * w.r * np.sin(w.swing), scale * w.z],
                                       atol=1e-12)


def test_the_jd47_can_follow_the_cycle():
    """
    Every pose is a target the teleop reaches (inside the strokes less its margins).

    And no segment asks a cylinder for more than 0.85 of its teleop speed limit: the machine
    follows the desired trajectory instead of lagging behind it or stopping on the boundary.
    """
    from backhoe_teleop import load_teleop_params, Teleop

    geom = bk.load_geometry('jd47')
    params = load_teleop_params('touch_jd47')
    limit = np.asarray(params.speed_limit)
    cycle = digging_cycle()
    t = np.arange(0.0, cycle.duration, 0.005)
    p, phi, _ = cycle.sample(t)
    teleop = Teleop(geom, params)
    for pk, ph in zip(p[::4], phi[::4]):
        target = np.array([np.arctan2(pk[1], pk[0]), pk[2], np.hypot(pk[0], pk[1]), ph])
        assert teleop.setpoints_for(target) is not None, target
    y = bk.joints_to_cylinders(geom, bk.reverse_kinematics(geom, p, phi))
    speed = np.abs(np.gradient(y, t, axis=0)).max(axis=0)
    assert np.all(speed <= 0.85 * limit), speed / limit
    assert np.all(speed[2:] >= 0.5 * limit[2:])  # and not needlessly slow


def test_one_time_gives_what_an_array_of_times_gives():
    # rzps takes a float apart from arrays (the operator asks one time at 1 kHz).
    cycle = digging_cycle()
    t = np.concatenate([[-1.0, 0.0, cycle.duration, cycle.duration + 1.0], cycle.times,
                        np.linspace(0.0, cycle.duration, 997)])
    q, qd = cycle.rzps(t)
    for k, tk in enumerate(t):
        q1, qd1 = cycle.rzps(float(tk))
        np.testing.assert_allclose(q1, q[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd1, qd[k], rtol=0, atol=1e-12)
