"""backhoe_dynamics core: the Lagrangian model against the report, and the hydraulics."""
from __future__ import annotations

import dataclasses
import math
import os

from backhoe_dynamics.params import load_dynamics_params
from backhoe_dynamics.sim import Command, integrate_free, Simulator
from backhoe_dynamics.soil import soil_constants, soil_force
import backhoe_kinematics as bk
from backhoe_kinematics.arm import frames
from backhoe_kinematics.rigid_body import BackhoeModel
import numpy as np
import pytest


@pytest.fixture(scope='module', params=['jd47', 'bobcat435'])
def machine(request):
    geom = bk.load_geometry(request.param)
    return geom, BackhoeModel(geom)


def _poses(geom, n=40, seed=0):
    lo, hi = geom.joint_range
    return lo + (hi - lo) * np.random.default_rng(seed).random((n, 4))


def _appendix_planar(geom, q):
    """
    M(2..4, 2..4) and G(2..4) as printed in the report's appendix (Matlab output).

    With p_i the COM of link i from joint axis i (frame-i axes) and I_i33 about it.
    """
    a, L, g = geom.dh.a, geom.links, geom.gravity
    p = {i: L[i - 1].com + np.array([a[i - 1], 0.0, 0.0]) for i in (2, 3, 4)}
    m2, m3, m4 = L[1].mass, L[2].mass, L[3].mass
    p2x, p2y = p[2][:2]
    p3x, p3y = p[3][:2]
    p4x, p4y = p[4][:2]
    I233, I333, I433 = L[1].inertia[2, 2], L[2].inertia[2, 2], L[3].inertia[2, 2]
    a2, a3 = a[1], a[2]
    _, q2, q3, q4 = q
    c, s = math.cos, math.sin
    M22 = (m2*p2y**2+m2*p2x**2+m3*a2**2+m3*p3y**2+m3*p3x**2+I433+I233-2*m3*p3y*a2*s(q3)
           + 2*m3*p3x*a2*c(q3)+I333+m4*a2**2+m4*p4x**2+m4*a3**2+m4*p4y**2+2*m4*a3*a2*c(q3)
           - 2*m4*p4y*a3*s(q4)+2*m4*p4x*a3*c(q4)+2*m4*p4x*a2*c(q4+q3)-2*m4*p4y*a2*s(q4+q3))
    M23 = (m3*p3y**2+m3*a2*p3x*c(q3)+I433+m4*a2*p4x*c(q4+q3)-2*m4*p4y*a3*s(q4)
           + 2*m4*p4x*a3*c(q4)+m4*p4y**2+m4*a3**2+m4*p4x**2-m4*a2*p4y*s(q4+q3)
           + m4*a2*a3*c(q3)+I333+m3*p3x**2-m3*a2*p3y*s(q3))
    M24 = (m4*p4x**2+I433+m4*a3*p4x*c(q4)-m4*a3*p4y*s(q4)+m4*p4y**2+m4*a2*p4x*c(q4+q3)
           - m4*a2*p4y*s(q4+q3))
    M33 = (m4*p4y**2+m4*p4x**2+m4*a3**2+2*m4*p4x*a3*c(q4)-2*m4*p4y*a3*s(q4)+I433+I333
           + m3*p3x**2+m3*p3y**2)
    M34 = m4*a3*p4x*c(q4)-m4*a3*p4y*s(q4)+I433+m4*p4x**2+m4*p4y**2
    M44 = m4*p4y**2+I433+m4*p4x**2
    G2 = (m2*g*c(q2)*p2x-m2*g*s(q2)*p2y+m3*g*p3x*c(q3+q2)-m3*g*p3y*s(q3+q2)+m3*g*c(q2)*a2
          - m4*g*p4y*s(q4+q3+q2)+m4*g*a3*c(q3+q2)+m4*g*c(q2)*a2+m4*g*p4x*c(q4+q3+q2))
    G3 = (m3*g*p3x*c(q3+q2)-m3*g*p3y*s(q3+q2)+m4*g*p4x*c(q4+q3+q2)
          - m4*g*p4y*s(q4+q3+q2)+m4*g*a3*c(q3+q2))
    G4 = m4*g*p4x*c(q4+q3+q2)-m4*g*p4y*s(q4+q3+q2)
    M = np.array([[M22, M23, M24], [M23, M33, M34], [M24, M34, M44]])
    return M, np.array([G2, G3, G4])


def test_planar_terms_against_the_report_appendix(machine):
    geom, model = machine
    for q in _poses(geom):
        M_ref, G_ref = _appendix_planar(geom, q)
        np.testing.assert_allclose(model.mass_matrix(q)[1:, 1:], M_ref, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(model.gravity(q)[1:], G_ref, rtol=1e-10, atol=1e-9)
        assert abs(model.gravity(q)[0]) < 1e-9  # G(1) = 0: swing axis vertical


def test_mass_matrix_is_eq_100(machine):
    """M = sum_i Jv_i^T m_i Jv_i + Jw_i^T I_i Jw_i, link Jacobians at the COMs (eqs. 93-100)."""
    geom, model = machine
    for q in _poses(geom, 15):
        T = frames(geom, q)
        M = np.zeros((4, 4))
        for i, link in enumerate(geom.links):
            R, o = T[i + 1][:3, :3], T[i + 1][:3, 3]
            c = o + R @ link.com
            Jv, Jw = np.zeros((3, 4)), np.zeros((3, 4))
            for j in range(i + 1):
                z, oj = T[j][:3, 2], T[j][:3, 3]
                Jv[:, j] = np.cross(z, c - oj)
                Jw[:, j] = z
            I0 = R @ link.inertia @ R.T
            M += link.mass * Jv.T @ Jv + Jw.T @ I0 @ Jw
        np.testing.assert_allclose(model.mass_matrix(q), M, rtol=1e-10, atol=1e-9)


def test_mass_matrix_spd_and_mdot_minus_2c_skew(machine):
    geom, model = machine
    rng = np.random.default_rng(2)
    for q in _poses(geom, 15):
        M = model.mass_matrix(q)
        assert np.allclose(M, M.T) and np.linalg.eigvalsh(M).min() > 0
        qd = rng.normal(size=4)
        h = 1e-6
        Mdot = (model.mass_matrix(q + h * qd) - model.mass_matrix(q - h * qd)) / (2 * h)
        C = model.coriolis_matrix(q, qd)
        S = Mdot - 2 * C
        assert np.max(np.abs(S + S.T)) < 1e-5 * max(1.0, np.max(np.abs(Mdot)))
        np.testing.assert_allclose(C @ qd, model.velocity_terms(q, qd), atol=1e-9)
        # And eq. 109: forward dynamics inverts M qdd + V + G = tau.
        tau = rng.normal(scale=100.0, size=4)
        qdd = model.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(M @ qdd + model.velocity_terms(q, qd) + model.gravity(q), tau,
                                   atol=1e-8)


def test_tip_and_jacobian_are_the_kinematics_ones(machine):
    """
    Pinocchio's tip frame is the kinematics' forward_kinematics tip and jacobian.

    The simulator uses that frame for the soil; the jacobian's top rows, eqs. 13-25.
    """
    geom, model = machine
    for q in _poses(geom, 15):
        tip, J = model.tip_and_jacobian(q)
        np.testing.assert_allclose(tip, bk.forward_kinematics(geom, q)[0], atol=1e-12)
        np.testing.assert_allclose(J, bk.jacobian(geom, q)[:3], atol=1e-12)


def test_energy_is_conserved_by_rk4_at_1ms(machine):
    geom, model = machine
    lo, hi = geom.joint_range
    q0 = 0.5 * (lo + hi)
    E = integrate_free(model, q0, np.array([0.3, 0.5, -0.5, 1.0]), 10.0, 1e-3)
    assert np.max(np.abs(E - E[0])) / abs(E[0]) < 1e-4


@pytest.fixture(scope='module')
def jd47():
    return bk.load_geometry('jd47'), load_dynamics_params('jd47')


def _run(sim, seconds, record=None):
    out = []
    for _ in range(int(round(seconds / 1e-3))):
        sim.step(1e-3)
        if record is not None:
            out.append(record(sim))
    return np.array(out)


@pytest.mark.parametrize('i, end',
                         [(2, 'max'), (2, 'min'), (3, 'max'), (3, 'min'), (4, 'max'), (4, 'min')])
def test_step_reaches_the_setpoint_within_the_speed_limit(jd47, i, end):
    geom, params = jd47
    sim = Simulator(geom, params, soil_enabled=False)
    c = geom.cylinders
    y0 = sim.readout()[0]
    target = y0.copy()
    target[i] = c.max_length[i] - 0.005 if end == 'max' else c.min_length[i] + 0.005
    sim.set_command(Command(target, np.zeros(5)))
    y = _run(sim, 5.0, lambda s: s.readout()[0][i])
    v = np.abs(np.diff(y)) / 1e-3
    # Pump-limited speed: all the pump's flow into the inlet chamber.
    area = sim.A_h[i] if end == 'max' else sim.A_r[i]
    v_limit = params.hydraulics.pump_flow / area
    # The oil column's compliance lets an overrunning load run briefly ahead (<= 15 %).
    assert v.max() <= 1.15 * v_limit
    assert abs(y[-1] - target[i]) < 1e-3
    assert y.min() >= c.min_length[i] and y.max() <= c.max_length[i]  # never into the stops
    assert np.max(np.abs(np.asarray(sim.readout()[0])[[2, 3, 4]] - target[[2, 3, 4]])) < 2e-3


@pytest.mark.parametrize('name, seconds', [('jd47', 8.0), ('bobcat435', 15.0)])
@pytest.mark.parametrize('swing', [-0.3, 0.05, 0.3])
def test_swing_step_settles_without_hunting(name, seconds, swing):
    """
    A swing of the arm (both swing cylinders, as joints_to_cylinders gives them).

    The cylinders reach their setpoints and then stay within 1 mm of them, still (the swing
    carries the whole arm's inertia on the oil's spring; a too high valve gain hunts).
    bobcat435's borrowed swing carries 43 times the inertia on the same cylinders, at a
    lower gain: it gets longer (its parameter file).
    """
    geom, params = bk.load_geometry(name), load_dynamics_params(name)
    sim = Simulator(geom, params, soil_enabled=False)
    theta = sim.theta.copy()
    theta[0] += swing
    target = bk.joints_to_cylinders(geom, theta)
    sim.set_command(Command(target, np.zeros(5)))
    err = _run(sim, seconds, lambda s: s.readout()[0][:2] - target[:2])
    assert np.abs(err[-3000:]).max() < 1e-3  # the last 3 s


@pytest.mark.parametrize('feedback', [True, False], ids=['pressure-feedback', 'none'])
def test_the_loaded_arm_does_not_ring_on_its_oil(jd47, feedback):
    """
    The arm out, 96 kg in the bucket (a full load of loam), a 5 mm step of the boom's setpoint.

    The tip's vertical speed rings at the oil columns' 6-7 Hz mode.  The servo's dynamic
    pressure feedback (hydraulics.py) damps it to under 1 mm/s RMS half a second after the
    step; without it the ring is still 3-5 mm/s there (measured), and what a stylus coupled
    to the tip would feel.
    """
    geom, params = jd47
    if not feedback:
        params = dataclasses.replace(params, hydraulics=dataclasses.replace(
            params.hydraulics, pressure_feedback_gain=np.zeros(5)))
    theta = np.array([0.0, 0.636, 4.739, 4.227])  # the demo's swing to the dump, loaded
    sim = Simulator(geom, params, theta0=theta, soil_enabled=False)
    sim.model.set_payload(96.0, params.bucket.load_com)
    y = bk.joints_to_cylinders(geom, theta)
    sim.set_command(Command(y, np.zeros(5)))
    _run(sim, 1.0)
    y[2] += 0.005
    sim.set_command(Command(y, np.zeros(5)))
    z = _run(sim, 1.2, lambda s: bk.forward_kinematics(geom, s.theta)[0][2])
    vz = np.diff(z) / 1e-3
    n = 150  # ms: about one period of the mode, so the moving mean keeps what is not ringing
    ring = vz[n:] - np.convolve(vz, np.ones(n) / n, mode='valid')[:-1]
    late = float(np.std(ring[500:1000]))  # 0.65-1.15 s after the step
    assert (late < 1e-3) == feedback, f'{late * 1e3:.2f} mm/s'


def test_setpoint_past_the_stroke_is_refused(jd47):
    geom, params = jd47
    sim = Simulator(geom, params, soil_enabled=False)
    good = Command(sim.readout()[0], np.zeros(5))
    sim.set_command(good)
    for k, bad in ((3, geom.cylinders.max_length[3] + 0.01), (2, float('nan'))):
        length = good.length.copy()
        length[k] = bad
        with pytest.raises(bk.StrokeError):
            sim.set_command(Command(length, np.zeros(5)))
        np.testing.assert_array_equal(sim.command.length, good.length)  # old command kept


def test_holding_a_loaded_pose_sags_no_more_than_the_oil_compresses(jd47):
    """
    Valves closed, 200 kg more in the bucket (at its centre of mass).

    Each cylinder gives by what the oil's bulk modulus allows for the added force (plus the
    leakage over the time).
    """
    geom, params = jd47
    hyd = params.hydraulics
    sim = Simulator(geom, params, soil_enabled=False)
    _run(sim, 0.2)
    y_before, _, f_before, _ = sim.readout()
    bucket = geom.links[3]
    heavier = dataclasses.replace(bucket, mass=bucket.mass + 200.0)
    loaded = dataclasses.replace(geom, links=(*geom.links[:3], heavier))
    sim.model = BackhoeModel(loaded)  # the arm the hydraulics now hold
    _run(sim, 3.0)
    y_after, yd, f_after, _ = sim.readout()
    c = geom.cylinders
    # It holds: no motion left but the creep of the leakage across the pistons.
    assert np.all(np.abs(yd) <= hyd.leakage * 2 * c.relief_pressure / sim.A_r + 1e-4)
    for i in (2, 3, 4):
        # Series stiffness of the two oil columns at this length.
        V_h = hyd.line_volume_head[i] + sim.A_h[i] * (y_before[i] - c.min_length[i])
        V_r = hyd.line_volume_rod[i] + sim.A_r[i] * (c.max_length[i] - y_before[i])
        k = hyd.bulk_modulus * (sim.A_h[i] ** 2 / V_h + sim.A_r[i] ** 2 / V_r)
        df = abs(f_after[i] - f_before[i])
        leak = hyd.leakage * 2 * c.relief_pressure * 3.2 / sim.A_r[i]  # the most leakage could do
        sag = abs(y_after[i] - y_before[i])
        assert df > 10.0  # the load reached this cylinder
        assert sag <= 1.2 * df / k + leak


def test_soil_resists_more_with_depth_and_not_in_the_air(jd47):
    _, params = jd47
    c = soil_constants(params.soil.material, params.bucket.width, params.soil)
    g = params.soil.ground_height
    psi = math.radians(60.0) - math.pi  # phi 60 deg: a rake of 60 deg
    v = np.array([-0.2, 0.0, 0.0])
    cutting = (-params.soil.failure_travel, 0.0, 0.0)  # failed: dragging inward
    above = soil_force(c, g, [2.0, 0.0, g + 0.01], v, psi, cutting)
    assert np.all(above == 0)  # air
    shallow = soil_force(c, g, [2.0, 0.0, g - 0.1], v, psi, cutting)
    deep = soil_force(c, g, [2.0, 0.0, g - 0.3], v, psi, cutting)
    assert deep[0] > shallow[0] > 0  # against the drag toward the machine
    assert abs(deep[1]) < 1e-9  # no sideways force in a cut along the arm's plane
    travel = params.soil.failure_travel
    pressed = soil_force(c, g, [2.0, 0.0, g - 0.3], np.zeros(3), psi, (0.0, 0.0, travel))
    assert pressed[0] == 0 and pressed[2] > 0  # pushed in, now still: the bearing alone
    assert soil_force(c, g, [2.0, 0.0, g - 0.3], np.zeros(3), psi)[2] == 0  # never pushed in
    held = soil_force(c, g, [2.0, 0.0, g - 0.3], np.zeros(3), psi, (-0.005, 0.0, 0.0))
    assert 0 < held[0] < deep[0]  # a stalled blade is held: half the travel, part of the force
    with pytest.raises(ValueError, match='3 values'):  # the compiled kernel does not check
        soil_force(c, g, [2.0, 0.0, g - 0.3], v, psi, (-0.005, 0.0))


def test_bucket_driven_into_the_soil_feels_it(jd47):
    """
    Plunge the tip below the ground with the boom.

    The soil's force on the tip grows with its depth below the terrain on the way down;
    lifted out again, it is zero.
    """
    from backhoe_dynamics.terrain import surface_at

    geom, params = jd47
    sim = Simulator(geom, params)
    y0 = sim.readout()[0]
    down = y0.copy()
    down[2] = geom.cylinders.max_length[2] - 0.01  # extending the boom lowers it
    sim.set_command(Command(down, np.zeros(5)))

    def depth_and_force(s):
        tip = bk.forward_kinematics(geom, s.theta)[0]
        surface = surface_at(s.terrain.heights, s.terrain.grid, tip[0], tip[1])
        return surface - tip[2], np.linalg.norm(s.readout()[3])
    rec = _run(sim, 2.2, depth_and_force)  # the way down (then it stalls, a metre deep)
    depth, F = rec[:, 0], rec[:, 1]
    below = depth > 0
    assert below.any() and np.all(F[~below] == 0) and np.all(F[below] > 0)
    assert np.corrcoef(depth[below], F[below])[0, 1] > 0.9
    sim.set_command(Command(y0, np.zeros(5)))
    _run(sim, 4.0)
    assert bk.forward_kinematics(geom, sim.theta)[0][2] > params.soil.ground_height
    assert np.all(sim.readout()[3] == 0)


def _random_states(geom, n, rng):
    """
    Return simulator states spread over the stroke box.

    poses, speeds, pressures, spools, the load pressures' low-pass, the soil's deflection.
    """
    for _ in range(n):
        q = bk.cylinders_to_joints(geom, bk.random_cylinder_lengths(geom, 1, rng)[0])
        x = np.concatenate([q, rng.normal(0, 0.3, 4), rng.uniform(0.2e6, 25e6, 10),
                            rng.uniform(-1, 1, 5), rng.uniform(-10e6, 25e6, 5),
                            rng.uniform(-0.01, 0.01, 2),
                            rng.uniform(0.0, 0.02, 1)])
        yield x


def test_the_stages_maps_are_the_kinematics(machine):
    """
    The simulator's compiled maps (maps.py) against the kinematics' equations.

    Over each joint's range and the margin beyond it: lengths within 1e-12 m, moment
    arms 1e-11 m/rad, the tip and J_v as forward_kinematics and jacobian; beyond the
    table they go on linearly.
    """
    from backhoe_dynamics.maps import lengths_and_arms, map_tables, MARGIN, tip_and_jacobian
    from backhoe_kinematics.linkage import pose_lengths_and_arms

    geom, _ = machine
    mc, table = map_tables(geom)
    lo, hi = geom.joint_range
    q = lo - MARGIN + (hi - lo + 2 * MARGIN) * np.random.default_rng(5).random((2000, 4))
    y_ref, arm_ref = pose_lengths_and_arms(geom, q)
    y, arm, tip, J = np.zeros(5), np.zeros(5), np.zeros(3), np.zeros((3, 4))
    for k in range(len(q)):
        lengths_and_arms(mc, table, q[k], y, arm)
        np.testing.assert_allclose(y, y_ref[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm, arm_ref[k], rtol=0, atol=1e-11)
        tip_and_jacobian(mc, q[k], tip, J)
        np.testing.assert_allclose(tip, bk.forward_kinematics(geom, q[k])[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, bk.jacobian(geom, q[k])[:3], rtol=0, atol=1e-12)
    beyond = hi + MARGIN + 0.01  # 10 mrad past the table's end
    lengths_and_arms(mc, table, beyond, y, arm)
    end_y, end_arm = table[:, -1, 0], table[:, -1, 1]
    joint = [0, 0, 1, 2, 3]
    np.testing.assert_allclose(arm, end_arm, rtol=0, atol=0)
    np.testing.assert_allclose(y, end_y + end_arm * (beyond[joint] - (hi + MARGIN)[joint]),
                               rtol=0, atol=1e-12)


def test_derivative_goes_through_the_force_to_torque_map(jd47):
    """
    The simulator's qdd is Pinocchio's forward dynamics under its own torques.

    The torques: the kinematics' cylinder_forces_to_joint_torques (eqs. 44-89) of the
    rod forces, plus J^T of the soil force; at states with the tip in the air and in
    the soil.
    """
    geom, params = jd47
    sim = Simulator(geom, params)
    model = BackhoeModel(geom)
    rng = np.random.default_rng(3)
    in_soil = 0
    for x in _random_states(geom, 200, rng):
        dx, f, y, yd, F = sim.derivative(x, Command(bk.joints_to_cylinders(geom, x[:4]),
                                                    np.zeros(5)))
        q, qd = x[:4], x[4:8]
        assert np.allclose(y, bk.joints_to_cylinders(geom, q), atol=1e-12)
        tau = bk.cylinder_forces_to_joint_torques(geom, y, f) + bk.jacobian(geom, q)[:3].T @ F
        assert np.allclose(dx[4:8], model.forward_dynamics(q, qd, tau), rtol=1e-9, atol=1e-9)
        # Power in from the cylinders and the soil = power taken by the joints.
        tip_v = bk.jacobian(geom, q)[:3] @ qd
        assert math.isclose(f @ yd + F @ tip_v, tau @ qd, rel_tol=1e-9, abs_tol=1e-6)
        in_soil += bool(np.any(F != 0))
    assert in_soil > 10  # some of the poses had the tip in the soil


def test_1ms_steps_are_as_accurate_as_finer_ones(jd47):
    """
    RK4 with the tabulated maps at every stage (see sim.py).

    1 ms steps stay within 1e-5 rad of 0.125 ms steps over a 3 s boom and bucket move.
    """
    geom, params = jd47

    def run(dt):
        sim = Simulator(geom, params, soil_enabled=False)
        target = sim.readout()[0].copy()
        target[2] = geom.cylinders.max_length[2] - 0.01
        target[4] -= 0.1
        target[0] += 0.01
        sim.set_command(Command(target, np.zeros(5)))
        out = []
        for k in range(int(round(3.0 / dt))):
            sim.step(dt)
            if (k + 1) % int(round(0.01 / dt)) == 0:
                out.append(sim.theta)
        return np.array(out)

    coarse, fine = run(1e-3), run(0.125e-3)
    assert np.ptp(fine, axis=0).max() > 0.1  # the arm really moved
    assert np.abs(coarse - fine).max() < 1e-5


def test_the_nodes_catch_up_steps_are_as_accurate_as_its_own(jd47):
    """
    dynamics_sim, behind wall time, steps COARSE times its dt.

    Over a 3 s stroke of the boom into the soil and the swing, 2 ms steps stay within 0.5 mm
    of the cylinder lengths 1 ms steps give (0.12 mm when measured).
    """
    from backhoe_dynamics.node import COARSE

    geom, params = jd47

    def run(dt):
        sim = Simulator(geom, params)
        target = sim.readout()[0].copy()
        target[2] = geom.cylinders.max_length[2] - 0.01
        swung = sim.theta + np.array([0.3, 0.0, 0.0, 0.0])
        target[:2] = bk.joints_to_cylinders(geom, swung)[:2]  # the two swing together
        sim.set_command(Command(target, np.zeros(5)))
        out = []
        for k in range(int(round(3.0 / dt))):
            sim.step(dt)
            if (k + 1) % int(round(0.01 / dt)) == 0:
                out.append(sim.readout()[0])
        return np.array(out), sim

    own, sim = run(1e-3)
    coarse, _ = run(COARSE * 1e-3)
    assert np.ptp(own, axis=0).max() > 0.1 and np.any(sim.readout()[3] != 0)  # moved, in soil
    assert np.abs(coarse - own).max() < 5e-4


@pytest.mark.skipif(os.environ.get('BACKHOE_PROFILE') == 'lab-pc-no-numba',
                    reason='the profile without numba (tools/setup.sh) has no compiled kernels')
def test_compiled_kernels_equal_the_plain_python_ones(jd47):
    """
    Numba compiles the simulator's inner loops (make setup installs it).

    The compiled and the plain-Python versions of each agree.
    """
    from backhoe_dynamics.hydraulics import cylinder_constants, cylinder_rates
    from backhoe_dynamics.soil import C_SIZE, soil_constants, soil_force_into, step_coefficients

    assert hasattr(cylinder_rates, 'py_func'), 'numba is not compiling cylinder_rates'
    geom, params = jd47
    per, s = cylinder_constants(geom, params.hydraulics)
    sc = soil_constants(params.soil.material, params.bucket.width, params.soil)
    rng = np.random.default_rng(4)
    for x in _random_states(geom, 100, rng):
        y = bk.joints_to_cylinders(geom, x[:4])
        yd, y_set, v_ff = rng.normal(0, 0.2, 5), y + rng.normal(0, 0.05, 5), rng.normal(0, 0.1, 5)
        for active in (True, False):
            a, b = np.zeros((5, 5)), np.zeros((5, 5))
            cylinder_rates(*x[8:28].reshape(4, 5), y, yd, active, y_set, v_ff, per, s, a)
            cylinder_rates.py_func(*x[8:28].reshape(4, 5), y, yd, active, y_set, v_ff, per, s, b)
            assert np.allclose(a, b, rtol=1e-12, atol=1e-9)
        tip, v = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        psi, heap = rng.uniform(-4, 1), rng.uniform(0, 0.5)  # m high at the blade
        sa, sb = np.zeros(C_SIZE), np.zeros(C_SIZE)
        step_coefficients(sc, 0.0, tip, psi, heap, sa)
        step_coefficients.py_func(sc, 0.0, tip, psi, heap, sb)
        assert np.allclose(sa, sb, rtol=1e-9, atol=1e-9)
        Fa, Fb, za, zb = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
        z = np.append(rng.uniform(-0.01, 0.01, 2), rng.uniform(0.0, 0.02))
        compiled = soil_force_into(sa, tip, v, z, Fa, za)
        assert compiled == soil_force_into.py_func(sa, tip, v, z, Fb, zb)
        assert np.allclose(za, zb, rtol=1e-12)
        assert np.allclose(Fa, Fb, rtol=1e-12)


def test_malformed_dynamics_file_is_a_clear_error(tmp_path):
    bad = tmp_path / 'd.yaml'
    bad.write_text('geometry: jd47\nhydraulics: {bulk_modulus: 1.0e9}\nsoil: {}\n')
    with pytest.raises(bk.ParameterError, match='d.yaml'):
        load_dynamics_params(bad)


def test_an_end_stop_is_the_cylinders_steel_and_the_sensor_reads_past_it(jd47):
    """
    Pushed 1 mm into its end stop.

    A rod is held by the stop's steel (E x rod section / max length); the simulated sensor
    reads the rod's true length there, and the kinematics of that reading is the simulator's
    joint angle.
    """
    from backhoe_dynamics.hydraulics import cylinder_constants, cylinder_rates, end_stop_stiffness
    from backhoe_kinematics.sensing import arm_state

    geom, params = jd47
    c = geom.cylinders
    k = end_stop_stiffness(geom, params.hydraulics)
    rod_section = np.pi / 4 * c.rod**2
    np.testing.assert_allclose(k, 2.0e11 * rod_section / c.max_length)
    assert np.all((k > 1e8) & (k < 3e8))  # N/m: a 1 mm give at 100-300 kN
    # The stop's force alone: chambers at tank, no motion, no command.
    per, s = cylinder_constants(geom, params.hydraulics)
    y = 0.5 * (c.min_length + c.max_length)
    y[4] = c.max_length[4] + 1e-3
    pt = np.full(5, params.hydraulics.tank_pressure)
    out = np.zeros((5, 5))
    cylinder_rates(pt, pt, np.zeros(5), np.zeros(5), y, np.zeros(5), False, y, np.zeros(5), per, s,
                   out)
    f_tank = pt * c.area_head - pt * c.area_rod
    assert out[0, 4] - f_tank[4] == pytest.approx(-k[4] * 1e-3, rel=1e-9)
    # The simulator there: its reading is the true length, and the kinematics agrees.
    theta = bk.cylinders_to_joints(geom, y, check=False)
    sim = Simulator(geom, params, theta0=bk.cylinders_to_joints(geom, np.minimum(y, c.max_length)),
                    soil_enabled=False)
    sim.x[0:4] = theta
    y_read, _, f, _ = sim.readout()
    assert y_read[4] == pytest.approx(c.max_length[4] + 1e-3, abs=1e-12)
    lo, hi = c.sensor_range
    assert lo[4] < y_read[4] < hi[4]
    st = arm_state(geom, y_read, np.zeros(5), f, sensor_overrange=c.sensor_overrange)
    np.testing.assert_allclose(st.theta, sim.theta, atol=1e-12)
