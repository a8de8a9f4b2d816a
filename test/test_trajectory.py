"""The digging cycle: reachable inside the strokes all the way round, and smooth."""
from __future__ import annotations

import numpy as np

import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import DIGGING_CYCLE, digging_cycle


def test_cycle_stays_inside_the_strokes(geom):
    scale = geom.dh.a.sum() / bk.load_geometry("jd47").dh.a.sum()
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
    assert cycle.phase(0.5) == "reach out"
