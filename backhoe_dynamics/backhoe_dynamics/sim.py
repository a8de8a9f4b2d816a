"""The simulated machine: rigid arm (eq. 109) + valve-controlled cylinders + soil.

State x = [q (4, rad), q_dot (4, rad/s), p_head (5, Pa), p_rod (5, Pa), spool (5)], integrated by
classical RK4 at a fixed step (1 ms by default): semi-implicit Euler drifts badly in
energy on this arm, whose M varies strongly with the pose.

The cylinders (valves, pump, chambers, end stops) are :mod:`.hydraulics`; their rod
forces become joint torques through the kinematics' force-to-torque map (eqs. 44-89),
never a shortcut, and the soil's force (:mod:`.soil`) at the tip through J^T.

The kinematic maps -- the cylinder lengths y(q) (eqs. 26-43), their moment arms dy/dq
(eqs. 44-89), the tip position and its Jacobian -- are evaluated once per step, about its
predicted midpoint q_m = q + q_dot dt/2, and linearised over it: y = y_m + (dy/dq)(q -
q_m), y_dot = (dy/dq) q_dot, tau = (dy/dq)^T f, the same for the tip; the rigid body
(Pinocchio's aba) is still evaluated at every RK4 stage.  The power the cylinders put
in, f . y_dot, is exactly the power tau . q_dot the arm takes (one map on both sides), so
the linearisation creates no energy, and its error stays below RK4's own: against a
0.125 ms reference over a 3 s boom-and-bucket step, 1 ms steps are off by 2.0e-6 rad
either way (maps at every stage, or linearised).  About the step's start instead, they
were off by 2.5e-4 rad (first order).  It makes a step four times cheaper.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import backhoe_kinematics as bk
from backhoe_kinematics.linkage import pose_lengths_and_arms

from .hydraulics import cylinder_constants, cylinder_rates, njit
from .model import BackhoeModel
from .params import DynamicsParams
from .soil import soil_constants, soil_force_into


_NO_TIP = np.zeros(3)
_NO_JACOBIAN = np.zeros((3, 4))
_SOIL_REACH = 0.05  # m: the tip moves less than this in a step (50 m/s at 1 ms)
_CYLINDER_JOINT = (0, 0, 1, 2, 3)  # the joint each cylinder drives (CylinderState order)


@dataclass
class Command:
    """Length setpoints (m) and feed-forward velocities (m/s); active=False closes the valves."""

    length: np.ndarray
    velocity: np.ndarray
    active: bool = True


# Not cached: numba's cache does not notice a change in the functions this one calls
# from other modules (cylinder_rates, soil_force_into), and a stale copy of them here
# computed garbage after an edit.  So it is compiled at start; they come from their caches.
@njit
def _stage_forces(x, q0, y0, arm0, tip0, J0, soil_on, soil_c, active, y_set, v_ff, per, s,
                  rates, tau, F, dx):
    """Cylinders and soil at the stage state x of a step linearised at q0 (see the module
    docstring): fills rates (4, 5) as :func:`cylinder_rates` does, the joint torques tau
    (4, N m), the soil force F (3, N), and dx (23) but for q_dd, dx[4:8]."""
    y = np.empty(5)
    yd = np.empty(5)
    for i in range(5):
        j = 0 if i < 2 else i - 1
        y[i] = y0[i] + arm0[i] * (x[j] - q0[j])
        yd[i] = arm0[i] * x[4 + j]
    cylinder_rates(x[8:13], x[13:18], x[18:23], y, yd, active, y_set, v_ff, per, s, rates)
    tau[0] = arm0[0] * rates[0, 0] + arm0[1] * rates[0, 1]
    for j in range(1, 4):
        tau[j] = arm0[j + 1] * rates[0, j + 1]
    F[0] = F[1] = F[2] = 0.0
    if soil_on:
        tip = np.empty(3)
        v = np.empty(3)
        for k in range(3):
            tip[k], v[k] = tip0[k], 0.0
            for j in range(4):
                tip[k] += J0[k, j] * (x[j] - q0[j])
                v[k] += J0[k, j] * x[4 + j]
        if soil_force_into(soil_c, tip, v, F):
            for j in range(4):
                tau[j] += J0[0, j] * F[0] + J0[1, j] * F[1] + J0[2, j] * F[2]
    for j in range(4):
        dx[j] = x[4 + j]
    for i in range(5):
        dx[8 + i], dx[13 + i], dx[18 + i] = rates[1, i], rates[2, i], rates[3, i]


@njit(cache=True)
def _advance(x, h, k, out):
    """out = x + h k (an RK4 stage's state)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + h * k[i]


@njit(cache=True)
def _rk4_combine(x, k, dt, out):
    """out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4); False if any of it is not finite."""
    ok = True
    for i in range(x.shape[0]):
        out[i] = x[i] + dt / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        ok = ok and math.isfinite(out[i])
    return ok


class Simulator:
    """The hardware stand-in.  ``step(dt)`` advances it; the properties read it out."""

    def __init__(self, geom, params: DynamicsParams, theta0=None, soil_enabled: bool = True):
        self.geom, self.params = geom, params
        self.model = BackhoeModel(geom)
        self.hyd, self.soil = params.hydraulics, params.soil
        self.soil_enabled = soil_enabled
        c = geom.cylinders
        self.A_h, self.A_r = c.area_head, c.area_rod
        self._per, self._s = cylinder_constants(geom, self.hyd)
        self._soil_c = soil_constants(self.soil)
        # Work arrays, reused every step: cylinder rates, torques, soil force, RK4 stages.
        self._rates, self._tau, self._F = np.zeros((4, 5)), np.zeros(4), np.zeros(3)
        self._k, self._xs = np.zeros((4, 23)), np.zeros(23)
        theta0 = params.rest_pose if theta0 is None else np.asarray(theta0, dtype=float)
        bk.joints_to_cylinders(geom, theta0)  # raises if the pose is outside the strokes
        self.t = 0.0
        self.x = np.concatenate([theta0, np.zeros(4), self.holding_pressures(theta0), np.zeros(5)])
        self.command = Command(bk.joints_to_cylinders(geom, theta0), np.zeros(5), active=False)

    # -- set-up --------------------------------------------------------------------
    def holding_pressures(self, theta) -> np.ndarray:
        """Chamber pressures that hold the arm still against gravity at theta."""
        y = bk.joints_to_cylinders(self.geom, theta)
        arm = np.asarray(bk.cylinder_moment_arms(self.geom, y))
        G = self.model.gravity(theta)
        f = np.array([0.0, 0.0, G[1] / arm[2], G[2] / arm[3], G[3] / arm[4]])
        pt = self.hyd.tank_pressure + 1e5  # a little over tank on the unloaded side
        p_h = np.where(f >= 0, (f + pt * self.A_r) / self.A_h, pt)
        p_r = np.where(f >= 0, pt, (pt * self.A_h - f) / self.A_r)
        # Swing: both chambers at the same moderate pressure (no load about z0).
        p_h[:2], p_r[:2] = 2e6, 2e6 * self.A_h[:2] / self.A_r[:2]
        return np.concatenate([p_h, p_r])

    def set_command(self, command: Command) -> None:
        """Take a command; a setpoint outside the strokes or a NaN raises StrokeError and
        leaves the previous command in force."""
        if command.active:
            bk.check_lengths(self.geom, command.length)
            vel = np.asarray(command.velocity, dtype=float)
            if vel.shape != (5,) or not np.all(np.isfinite(vel)):
                raise bk.StrokeError(f"feed-forward velocity is not 5 finite numbers: {vel}")
        self.command = Command(np.asarray(command.length, dtype=float),
                               np.asarray(command.velocity, dtype=float), command.active)

    # -- the model -----------------------------------------------------------------
    def linearise(self, q) -> tuple:
        """The kinematic maps at q, to linearise a step about: (q, y (5, m), dy/dq (5),
        tip (3, m), J_v (3, 4), whether the soil can be reached within the step)."""
        geom = self.geom
        y, arm = pose_lengths_and_arms(geom, q)
        tip, J, near = _NO_TIP, _NO_JACOBIAN, False
        if self.soil_enabled:
            tip = bk.forward_kinematics(geom, q)[0]
            near = bool(tip[2] < self.soil.ground_height + _SOIL_REACH)
            if near:
                J = np.ascontiguousarray(bk.jacobian(geom, q)[:3])
        return np.array(q, dtype=float), y, arm, tip, J, near

    def rates(self, x, lin, command: Command, dx=None) -> np.ndarray:
        """dx/dt at x (into dx, when given), with the kinematic maps of lin (from
        :meth:`linearise`)."""
        dx = np.empty(23) if dx is None else dx
        _stage_forces(x, *lin, self._soil_c, command.active, command.length, command.velocity,
                      self._per, self._s, self._rates, self._tau, self._F, dx)
        dx[4:8] = self.model.forward_dynamics(x[0:4], x[4:8], self._tau)
        return dx

    def derivative(self, x, command: Command):
        """dx/dt at x (the maps evaluated at x itself), the rod forces (N), the cylinder
        lengths (m) and rates (m/s), the soil force (N)."""
        lin = self.linearise(x[0:4])
        dx = self.rates(x, lin, command)
        yd = lin[2] * x[4:8][list(_CYLINDER_JOINT)]
        return dx, self._rates[0].copy(), lin[1], yd, self._F.copy()

    def step(self, dt: float = 1e-3) -> None:
        """One RK4 step of dt seconds under the current command."""
        x, cmd, k, xs = self.x, self.command, self._k, self._xs
        lin = self.linearise(x[0:4] + 0.5 * dt * x[4:8])  # about the step's predicted midpoint
        self.rates(x, lin, cmd, k[0])
        _advance(x, 0.5 * dt, k[0], xs)
        self.rates(xs, lin, cmd, k[1])
        _advance(x, 0.5 * dt, k[1], xs)
        self.rates(xs, lin, cmd, k[2])
        _advance(x, dt, k[2], xs)
        self.rates(xs, lin, cmd, k[3])
        x_new = np.empty(23)
        if not _rk4_combine(x, k, dt, x_new):
            raise FloatingPointError(f"simulation diverged at t = {self.t:.4f} s")
        self.x = x_new
        self.t += dt

    # -- read-out ------------------------------------------------------------------
    def readout(self):
        """(lengths, rates, rod forces, soil force at the tip) at the current state."""
        _, f, y, yd, F = self.derivative(self.x, self.command)
        return y, yd, f, F

    @property
    def theta(self) -> np.ndarray:
        return self.x[:4].copy()

    @property
    def theta_dot(self) -> np.ndarray:
        return self.x[4:8].copy()


def integrate_free(model: BackhoeModel, q0, qd0, t_end: float, dt: float):
    """tau = 0, no damping: RK4 on eq. 109 alone; returns the energy at every step (J)."""
    q, qd = np.asarray(q0, dtype=float).copy(), np.asarray(qd0, dtype=float).copy()
    zero = np.zeros(4)

    def f(q, qd):
        return qd, model.forward_dynamics(q, qd, zero)

    energy = [model.energy(q, qd)]
    for _ in range(int(round(t_end / dt))):
        a1, b1 = f(q, qd)
        a2, b2 = f(q + 0.5 * dt * a1, qd + 0.5 * dt * b1)
        a3, b3 = f(q + 0.5 * dt * a2, qd + 0.5 * dt * b2)
        a4, b4 = f(q + dt * a3, qd + dt * b3)
        q = q + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        qd = qd + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        energy.append(model.energy(q, qd))
    return np.array(energy)
