"""
The simulated machine: rigid arm (eq. 109) + valve-controlled cylinders + soil.

State x = [q (4, rad), q_dot (4, rad/s), p_head (5, Pa), p_rod (5, Pa), spool (5), the load
pressures' low-pass (5, Pa: the servo's pressure feedback), the soil's deflection at the tip
(3, m: horizontal and the bearing's, :func:`.soil.soil_force_into`)],
integrated by classical RK4 at a fixed step (1 ms by default): semi-implicit Euler drifts
badly in energy on this arm, whose M varies strongly with the pose.

The cylinders (valves, pump, chambers, end stops) are :mod:`.hydraulics`; their rod
forces become joint torques through the kinematics' force-to-torque map (eqs. 44-89),
never a shortcut, and the soil's force (:mod:`.soil`) at the tip through J^T.

The kinematic maps -- the cylinder lengths y(q) (eqs. 26-43), their moment arms dy/dq
(eqs. 44-89), the tip position and its Jacobian -- are evaluated once per step, about its
predicted midpoint q_m = q + q_dot dt/2, and linearised over it: y = y_m + (dy/dq)(q -
q_m), y_dot = (dy/dq) q_dot, tau = (dy/dq)^T f, the same for the tip; the rigid body
(Pinocchio's aba) is still evaluated exactly at every RK4 stage.  The power the
cylinders put in, f . y_dot, is exactly the power tau . q_dot the arm takes (one map on
both sides), so the linearisation creates no energy, and its error stays below RK4's
own: against a 0.125 ms reference over a 3 s boom-and-bucket step, 1 ms steps are off by
2.3e-6 rad (maps at every stage: 2.0e-6).  About the step's start instead, they were off
by 2.5e-4 rad (first order).

Cost: a step is one pass of the kinematic maps and four stages, each one compiled call
for the cylinders and soil (:func:`_stage`) and one Pinocchio aba.  The step's
linearisation and the command are packed in one array each (LIN_*, CMD_*), because
every argument of a compiled call costs time on each call.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import backhoe_kinematics as bk
from backhoe_kinematics.arm import bucket_angle
from backhoe_kinematics.backend import MATH
from backhoe_kinematics.linkage import CYLINDER_JOINT, pose_lengths_and_arms, torque_sum
from backhoe_kinematics.rigid_body import BackhoeModel
import numpy as np

from .compiled import njit
from .hydraulics import cylinder_constants, cylinder_rates, load_pressure
from .params import DynamicsParams
from .soil import C_SIZE, soil_constants, soil_force_into, step_coefficients
from .terrain import L_VOLUME, surface_at, Terrain

# The kinematics' rules, compiled for the stages (plain Python without numba).
_torque_sum = njit(torque_sum)
# Classical RK4: stage i is taken at x + RK4_NODES[i] dt k[i - 1]; the step combines the
# stages with RK4_WEIGHTS (times dt / 6).
RK4_NODES = (0.0, 0.5, 0.5, 1.0)
RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)
# The step's linearisation, packed in one array (see Simulator.linearise): the pose q_m
# it is taken at, the lengths y, moment arms dy/dq, tip and J_v (3 x 4, row-major) there.
LIN_Q, LIN_Y, LIN_ARM, LIN_TIP, LIN_J, LIN_SIZE = 0, 4, 9, 14, 17, 29
# The state: q (4), q_dot (4), p_head (5), p_rod (5), spool (5), the load pressures'
# low-pass (5), the soil's deflection (3).
X_SOIL, X_SIZE = 28, 31
# A command packed in one array: active (1.0 or 0.0), length setpoints, feed-forwards.
CMD_ACTIVE, CMD_Y, CMD_V, CMD_SIZE = 0, 1, 6, 11


@dataclass
class Command:
    """Length setpoints (m) and feed-forward velocities (m/s); active=False closes the valves."""

    length: np.ndarray
    velocity: np.ndarray
    active: bool = True

    def packed(self) -> np.ndarray:
        return np.concatenate([[1.0 if self.active else 0.0], self.length, self.velocity])


# Not cached: numba's cache does not notice a change in the functions this one calls
# from other modules (cylinder_rates, soil_force_into), and a stale copy of them here
# computed garbage after an edit.  So it is compiled at start; they come from their caches.
@njit
def _stage(i, x, k, qdd, dt, lin, cmd, soil_on, per, s, soil_c, rates, F, xs, tau):
    """
    Run RK4 stage i (0..3) of a step of dt from x, linearised by lin.

    See the module docstring; but for the rigid body: k[i - 1]'s joint accelerations
    are qdd, Pinocchio's answer to stage i - 1.  Sets the stage state xs = x + h k[i - 1]
    (h = RK4_NODES[i] dt), fills k[i] but for its q_dd, the joint torques tau (4, N m)
    there, the cylinders' rates (5, 5) as :func:`cylinder_rates` does and the soil force
    F (3, N).
    """
    if i == 0:
        xs[:] = x
    else:
        k[i - 1, 4:8] = qdd
        h = RK4_NODES[i] * dt
        for n in range(x.shape[0]):
            xs[n] = x[n] + h * k[i - 1, n]
    y = np.empty(5)
    yd = np.empty(5)
    for c in range(5):
        j = CYLINDER_JOINT[c]
        arm = lin[LIN_ARM + c]
        y[c] = lin[LIN_Y + c] + arm * (xs[j] - lin[LIN_Q + j])
        yd[c] = arm * xs[4 + j]
    cylinder_rates(xs[8:13], xs[13:18], xs[18:23], xs[23:28], y, yd, cmd[CMD_ACTIVE] != 0.0,
                   cmd[CMD_Y:CMD_Y + 5], cmd[CMD_V:CMD_V + 5], per, s, rates)
    tau[0], tau[1], tau[2], tau[3] = _torque_sum(lin[LIN_ARM:LIN_ARM + 5], rates[0])
    F[0] = F[1] = F[2] = 0.0
    dz = np.zeros(3)
    if soil_on:
        tip = np.empty(3)
        v = np.empty(3)
        for r in range(3):
            tip[r], v[r] = lin[LIN_TIP + r], 0.0
            for j in range(4):
                Jrj = lin[LIN_J + 4 * r + j]
                tip[r] += Jrj * (xs[j] - lin[LIN_Q + j])
                v[r] += Jrj * xs[4 + j]
        if soil_force_into(soil_c, tip, v, xs[X_SOIL:X_SOIL + 3], F, dz):
            for j in range(4):
                for r in range(3):
                    tau[j] += lin[LIN_J + 4 * r + j] * F[r]
    for j in range(4):
        k[i, j] = xs[4 + j]
    for c in range(5):
        k[i, 8 + c], k[i, 13 + c], k[i, 18 + c] = rates[1, c], rates[2, c], rates[3, c]
        k[i, 23 + c] = rates[4, c]
    k[i, X_SOIL], k[i, X_SOIL + 1], k[i, X_SOIL + 2] = dz[0], dz[1], dz[2]


@njit(cache=True)
def _rk4_combine(x, k, dt, out):
    """
    Combine the four RK4 stages k (4, n) of a step of dt from x into out (n,).

    out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4); False if any of it is not finite.
    """
    ok = True
    for i in range(x.shape[0]):
        acc = 0.0
        for j in range(4):
            acc += RK4_WEIGHTS[j] * k[j, i]
        out[i] = x[i] + dt / 6.0 * acc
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
        self._soil_c = soil_constants(self.soil.material, params.bucket.width, self.soil)
        self._sc = np.zeros(C_SIZE)  # the step's soil coefficients (soil.step_coefficients)
        self.terrain = Terrain(self.soil, params.bucket)
        # Work arrays, reused every step: the linearisation, cylinder rates, soil force,
        # RK4 stages, the stage state (and views of its q and q_dot for Pinocchio), torques.
        self._lin, self._rates, self._F = np.zeros(LIN_SIZE), np.zeros((5, 5)), np.zeros(3)
        self._k, self._xs, self._tau = np.zeros((4, X_SIZE)), np.zeros(X_SIZE), np.zeros(4)
        self._qs, self._vs = self._xs[0:4], self._xs[4:8]
        theta0 = params.rest_pose if theta0 is None else np.asarray(theta0, dtype=float)
        bk.joints_to_cylinders(geom, theta0)  # raises if the pose is outside the strokes
        self.t = 0.0
        p, per = self.holding_pressures(theta0), self._per
        p_f = [load_pressure(p[i], p[5 + i], per, i) for i in range(5)]  # settled: no swing
        self.x = np.concatenate([theta0, np.zeros(4), p, np.zeros(5), p_f, np.zeros(3)])
        self.set_command(Command(bk.joints_to_cylinders(geom, theta0), np.zeros(5), active=False))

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
        """
        Take a command.

        A setpoint outside the strokes or a NaN raises StrokeError and leaves the
        previous command in force.
        """
        if command.active:
            bk.check_lengths(self.geom, command.length)
            vel = np.asarray(command.velocity, dtype=float)
            if vel.shape != (5,) or not np.all(np.isfinite(vel)):
                raise bk.StrokeError(f'feed-forward velocity is not 5 finite numbers: {vel}')
        self.command = command

    @property
    def command(self) -> Command:
        """Return the command in force (assigning one skips set_command's checks)."""
        return self._command

    @command.setter
    def command(self, command: Command) -> None:
        self._command = Command(np.asarray(command.length, dtype=float),
                                np.asarray(command.velocity, dtype=float), command.active)
        self._cmd = self._command.packed()  # what the compiled stages read

    # -- the model -----------------------------------------------------------------
    def linearise(self, q) -> np.ndarray:
        """
        Pack the kinematic maps at q (LIN_*) for a step to be linearised about.

        q, the lengths y (5, m, eqs. 26-43), their moment arms dy/dq (5, eqs. 44-89), and
        Pinocchio's tip (3, m) and J_v (3, 4).  Into the simulator's own work array.
        """
        y, arm = pose_lengths_and_arms(self.geom, q)
        tip, J = self.model.tip_and_jacobian(q)
        np.concatenate((q, y, arm, tip, J.ravel()), out=self._lin)
        return self._lin

    def _stage(self, i, x, qdd, dt, lin, cmd):
        """Stage i of :func:`_stage`, then Pinocchio's aba (eq. 109) on it: its q_dd."""
        _stage(i, x, self._k, qdd, dt, lin, cmd, self.soil_enabled, self._per, self._s,
               self._sc, self._rates, self._F, self._xs, self._tau)
        m = self.model
        return m.pin.aba(m.model, m.data, self._qs, self._vs, self._tau)

    def derivative(self, x, command: Command):
        """
        Return dx/dt at x, the rod forces (N), cylinder lengths (m), rates (m/s), soil force (N).

        The maps are evaluated at x itself.
        """
        lin = self.linearise(np.array(x[0:4]))
        if self.soil_enabled:  # the soil at x, the terrain as it is
            t = self.terrain
            tip = lin[LIN_TIP:LIN_TIP + 3]
            self._soil_at(surface_at(t.heights, t.grid, tip[0], tip[1]), t.heap_height(), tip, x)
        qdd = self._stage(0, x, self._tau, 0.0, lin, command.packed())
        dx = self._k[0].copy()
        dx[4:8] = qdd
        y = lin[LIN_Y:LIN_Y + 5].copy()
        yd = lin[LIN_ARM:LIN_ARM + 5] * x[4:8][list(CYLINDER_JOINT)]
        return dx, self._rates[0].copy(), y, yd, self._F.copy()

    def step(self, dt: float = 1e-3) -> None:
        """One RK4 step of dt seconds under the current command."""
        x, cmd = self.x, self._cmd
        lin = self.linearise(x[0:4] + 0.5 * dt * x[4:8])  # about the step's predicted midpoint
        if self.soil_enabled:
            self._dig(lin, x, dt)
        qdd = self._stage(0, x, self._tau, dt, lin, cmd)  # (stage 0 reads no q_dd)
        qdd = self._stage(1, x, qdd, dt, lin, cmd)
        qdd = self._stage(2, x, qdd, dt, lin, cmd)
        qdd = self._stage(3, x, qdd, dt, lin, cmd)
        self._k[3, 4:8] = qdd
        x_new = np.empty(X_SIZE)
        if not _rk4_combine(x, self._k, dt, x_new):
            raise FloatingPointError(f'simulation diverged at t = {self.t:.4f} s')
        self.x = x_new
        self.t += dt

    def _dig(self, lin, x, dt) -> None:
        """Advance the terrain and the bucket's load by this step; put the load on the bucket."""
        t = self.terrain
        tip = lin[LIN_TIP:LIN_TIP + 3]
        surface, heap = t.step(tip, bucket_angle(MATH, x[1] + x[2] + x[3]), x[0], dt)
        self._soil_at(surface, heap, tip, x)
        mass = t.load[L_VOLUME] * self.soil.material.density
        if abs(mass - self.model.payload) > 0.5 or (mass == 0.0 < self.model.payload):
            self.model.set_payload(mass, self.params.bucket.load_com)

    def _soil_at(self, surface, heap, tip, x) -> None:
        """Set the stages' soil coefficients: the tip (m) under surface, heap (m) at x."""
        step_coefficients(self._soil_c, surface, tip, x[1] + x[2] + x[3], heap, self._sc)

    def reset_terrain(self) -> None:
        """Flatten the terrain, empty the bucket."""
        self.terrain.reset()
        self.model.set_payload(0.0, self.params.bucket.load_com)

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
    """
    Integrate eq. 109 alone (tau = 0, no damping) by RK4; return the energy at every step (J).

    The same RK4 as the simulator's (RK4_NODES, :func:`_rk4_combine`), on x = [q, q_dot].
    """
    x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)])
    zero, k, x_new = np.zeros(4), np.zeros((4, 8)), np.empty(8)

    def derivative(xs):
        return np.concatenate([xs[4:], model.forward_dynamics(xs[:4], xs[4:], zero)])

    energy = [model.energy(x[:4], x[4:])]
    for _ in range(int(round(t_end / dt))):
        for i, node in enumerate(RK4_NODES):
            k[i] = derivative(x if i == 0 else x + node * dt * k[i - 1])
        _rk4_combine(x, k, dt, x_new)
        x = x_new.copy()
        energy.append(model.energy(x[:4], x[4:]))
    return np.array(energy)
