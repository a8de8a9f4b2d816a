"""Dynamics benchmarks: physics step cost, real-time factors, integrator energy error."""
from __future__ import annotations

import time

from backhoe_dynamics.params import load_dynamics_params
from backhoe_dynamics.sim import Command, integrate_free, Simulator
import backhoe_kinematics as bk
from backhoe_kinematics.rigid_body import BackhoeModel
import numpy as np
from timing import interleaved_per_call_us


def _semi_implicit_euler_energy(model, q0, qd0, t_end, dt):
    q, qd = q0.copy(), qd0.copy()
    E = [model.energy(q, qd)]
    for _ in range(int(round(t_end / dt))):
        qd = qd + dt * model.forward_dynamics(q, qd, np.zeros(4))
        q = q + dt * qd
        E.append(model.energy(q, qd))
    return np.array(E)


ABA_RTF = 'real-time factor at 1 kHz: bare Pinocchio aba (RK4, 4 calls/step)'


def _drift(E) -> float:
    """Return an energy series' largest drift from its start, relative to it."""
    return float(np.max(np.abs(E - E[0])) / abs(E[0]))


def run(geometry='jd47') -> dict:
    geom = bk.load_geometry(geometry)
    params = load_dynamics_params(geometry)
    out = {}
    # One physics step: hydraulics, linkage, soil, RK4 (4 derivative evaluations).
    sim = Simulator(geom, params)
    y0 = sim.readout()[0]
    target = y0.copy()
    target[2] = geom.cylinders.max_length[2] - 0.01  # boom down into the soil: all terms busy
    sim.set_command(Command(target, np.zeros(5)))
    for _ in range(200):
        sim.step()
    # Bare Pinocchio aba, the same RK4 (four calls a step), timed in turn with the step:
    # best of 6 rounds, 500 steps each (3 s of the digging stroke, the tip in the soil).
    model = BackhoeModel(geom)
    q, qd, tau = sim.theta, sim.theta_dot, np.zeros(4)
    best = interleaved_per_call_us({
        'step': (sim.step, 500),
        'aba': (lambda: model.forward_dynamics(q, qd, tau), 2000)})
    step, aba_step = best['step'] * 1e-6, 4 * best['aba'] * 1e-6
    out['physics step (hydraulics + linkage + soil, RK4) [us]'] = step * 1e6
    out['real-time factor at 1 kHz: ours'] = 1e-3 / step
    out[ABA_RTF] = 1e-3 / aba_step
    try:
        import roboticstoolbox as rtb

        links = [rtb.RevoluteDH(a=float(geom.dh.a[i]), alpha=float(geom.dh.alpha[i]),
                                d=float(geom.dh.d[i]), m=float(l.mass), r=l.com.tolist(),
                                I=np.asarray(l.inertia)) for i, l in enumerate(geom.links)]
        robot = rtb.DHRobot(links, gravity=[0, 0, -geom.gravity])  # the acceleration vector
        # Check its dynamics against Pinocchio before timing it (it has had bugs).
        rng = np.random.default_rng(0)
        lo, hi = geom.joint_range
        err = 0.0
        for _ in range(20):
            qq = lo + (hi - lo) * rng.random(4)
            vv = rng.normal(size=4)
            tt = rng.normal(scale=100, size=4)
            diff = robot.accel(qq, vv, tt) - model.forward_dynamics(qq, vv, tt)
            err = max(err, float(np.max(np.abs(diff))))
        out['rtb accel vs pinocchio aba, max |diff| [rad/s^2]'] = err
        T = 0.2
        t0 = time.perf_counter()
        robot.fdyn(T, q, qd0=qd, dt=1e-3)
        out['real-time factor at 1 kHz: rtb fdyn (RK45, dt 1 ms)'] = T / (time.perf_counter() - t0)
    except ImportError as exc:
        out['rtb'] = f'not installed ({exc})'
    # Energy error of the integrator, tau = 0, no damping, 10 s.
    lo, hi = geom.joint_range
    q0, qd0 = 0.5 * (lo + hi), np.array([0.3, 0.5, -0.5, 1.0])
    for dt in (1e-3, 5e-4):
        E = integrate_free(model, q0, qd0, 10.0, dt)
        out[f'RK4 energy error over 10 s at {dt * 1e3:g} ms [relative]'] = _drift(E)
    E = _semi_implicit_euler_energy(model, q0, qd0, 10.0, 1e-3)
    out['semi-implicit Euler energy error over 10 s at 1 ms [relative]'] = _drift(E)
    return out
