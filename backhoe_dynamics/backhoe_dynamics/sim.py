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
(eqs. 44-89), the tip and its Jacobian (eqs. 13-14) -- are evaluated at every RK4 stage,
compiled (:mod:`.maps`: y and dy/dq tabulated from the kinematics' equations), as is
the rigid body (Pinocchio's aba).  The power the cylinders put in, f . y_dot, is exactly
the power tau . q_dot the arm takes (y_dot = (dy/dq) q_dot, tau = (dy/dq)^T f: one map
on both sides), the same for the soil through J, so the maps create no energy.

Cost: a step is one compiled call for the terrain and the step's soil coefficients
(:func:`_soil_step`), four stages, each one compiled call for the maps, cylinders and
soil (:func:`_stage`) and one Pinocchio aba, and one call that combines them
(:func:`_advance`).  Every argument of a compiled call costs time on each call (about
0.1 us an array), so the stages share one work array (the state, the stages, what
they computed: W_*) and one array of constants (P_*), sliced by the offsets below.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import backhoe_kinematics as bk
from backhoe_kinematics.arm import bucket_angle
from backhoe_kinematics.linkage import CYLINDER_JOINT, torque_sum
from backhoe_kinematics.rigid_body import BackhoeModel
import numpy as np

from .compiled import njit, OPS
from .hydraulics import (cylinder_constants, cylinder_rates, load_pressure, N_PER, N_SCALAR,
                         supply_pressure)
from .maps import lengths_and_arms, M_SIZE, map_tables, tip_and_jacobian
from .params import DynamicsParams
from .soil import C_SIZE, S_SIZE, soil_constants, soil_force_into, step_coefficients
from .terrain import L_VOLUME, surface_at, Terrain, terrain_step

# The kinematics' rules, compiled for the stages (plain Python without numba).
_torque_sum = njit(torque_sum)
_bucket_angle = njit(bucket_angle)
# Classical RK4: stage i is taken at x + RK4_NODES[i] dt k[i - 1]; the step combines the
# stages with RK4_WEIGHTS (times dt / 6).
RK4_NODES = (0.0, 0.5, 0.5, 1.0)
RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)
# The state: q (4), q_dot (4), p_head (5), p_rod (5), spool (5), the load pressures'
# low-pass (5), the soil's deflection (3).
X_SOIL, X_SIZE = 28, 31
# A command packed in one array: active (1.0 or 0.0), length setpoints, feed-forwards.
CMD_ACTIVE, CMD_Y, CMD_V, CMD_SIZE = 0, 1, 6, 11
# The work array (offsets): the state x; the stages k (4, X_SIZE); the stage's state xs,
# its joint torques (4, N m), cylinder rates (5, 5: cylinder_rates'), soil force (3, N),
# lengths y (5, m), their rates (5, m/s), tip (3, m) and J_v (3, 4); the command (CMD_*);
# the step's soil coefficients (soil.C_*); scratch for the calls: the moment arms (5),
# the tip's velocity (3), the deflection's rate (3), a pose (4), the next state.
W_X = 0
W_K = W_X + X_SIZE
W_XS = W_K + 4 * X_SIZE
W_TAU = W_XS + X_SIZE
W_RATES = W_TAU + 4
W_F = W_RATES + 25
W_Y = W_F + 3
W_YD = W_Y + 5
W_TIP = W_YD + 5
W_J = W_TIP + 3
W_CMD = W_J + 12
W_SC = W_CMD + CMD_SIZE
W_ARM = W_SC + C_SIZE
W_V = W_ARM + 5
W_DZ = W_V + 3
W_Q = W_DZ + 3
W_NEXT = W_Q + 4
W_SIZE = W_NEXT + X_SIZE
# The constants (offsets): the cylinders' (N_PER, 5) and scalars (N_SCALAR) of cylinder_constants,
# the maps' (maps.M_*), the soil's (soil.S_*), 1.0 with the soil on (0.0 without), the
# maps' table (5, points, 2: maps.map_tables), flat.
P_PER, P_S = 0, 5 * N_PER
P_MAP = P_S + N_SCALAR
P_SOIL = P_MAP + M_SIZE
P_SOIL_ON = P_SOIL + S_SIZE
P_TABLE = P_SOIL_ON + 1


@dataclass
class Command:
    """Length setpoints (m) and feed-forward velocities (m/s); active=False closes the valves."""

    length: np.ndarray
    velocity: np.ndarray
    active: bool = True

    def packed(self) -> np.ndarray:
        return np.concatenate([[1.0 if self.active else 0.0], self.length, self.velocity])


# Not cached: numba's cache does not notice a change in the functions these call from
# other modules (cylinder_rates, soil_force_into, the maps), and a stale copy of them
# here computed garbage after an edit.  So they are compiled at start; those come from
# their caches.
@njit
def _stage(i, dt, qdd, w, p):
    """
    Run RK4 stage i (0..3) of a step of dt from the state in w.

    See the module docstring; but for the rigid body: k[i - 1]'s joint accelerations
    are qdd, Pinocchio's answer to stage i - 1.  Sets the stage state xs = x + h k[i - 1]
    (h = RK4_NODES[i] dt), fills k[i] but for its q_dd, and, there, the joint torques
    tau, the cylinders' rates as :func:`cylinder_rates` does, the lengths and their
    rates, the tip and J_v, and the soil force (with the soil on: the step's coefficients).
    """
    x, xs = w[W_X:W_X + X_SIZE], w[W_XS:W_XS + X_SIZE]
    k = w[W_K:W_K + 4 * X_SIZE].reshape((4, X_SIZE))
    if i == 0:
        xs[:] = x
    else:
        k[i - 1, 4:8] = qdd
        h = RK4_NODES[i] * dt
        for n in range(X_SIZE):
            xs[n] = x[n] + h * k[i - 1, n]
    y, yd, tau = w[W_Y:W_Y + 5], w[W_YD:W_YD + 5], w[W_TAU:W_TAU + 4]
    rates = w[W_RATES:W_RATES + 25].reshape((5, 5))
    arm = w[W_ARM:W_ARM + 5]
    lengths_and_arms(p[P_MAP:P_SOIL], p[P_TABLE:].reshape((5, -1, 2)), xs[0:4], y, arm)
    for c in range(5):
        yd[c] = arm[c] * xs[4 + CYLINDER_JOINT[c]]
    cmd = w[W_CMD:W_CMD + CMD_SIZE]
    cylinder_rates(xs[8:13], xs[13:18], xs[18:23], xs[23:28], y, yd, cmd[CMD_ACTIVE] != 0.0,
                   cmd[CMD_Y:CMD_Y + 5], cmd[CMD_V:CMD_V + 5],
                   p[P_PER:P_S].reshape((N_PER, 5)), p[P_S:P_MAP], rates)
    tau[0], tau[1], tau[2], tau[3] = _torque_sum(arm, rates[0])
    F = w[W_F:W_F + 3]
    F[0] = F[1] = F[2] = 0.0
    dz = w[W_DZ:W_DZ + 3]
    dz[0] = dz[1] = dz[2] = 0.0
    if p[P_SOIL_ON] != 0.0:
        tip, J = w[W_TIP:W_TIP + 3], w[W_J:W_J + 12].reshape((3, 4))
        tip_and_jacobian(p[P_MAP:P_SOIL], xs[0:4], tip, J)
        v = w[W_V:W_V + 3]
        for r in range(3):
            v[r] = 0.0
            for j in range(4):
                v[r] += J[r, j] * xs[4 + j]
        if soil_force_into(w[W_SC:W_SC + C_SIZE], tip, v, xs[X_SOIL:X_SOIL + 3], F, dz):
            for j in range(4):
                tau[j] += J[0, j] * F[0] + J[1, j] * F[1] + J[2, j] * F[2]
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


@njit
def _advance(dt, qdd, w):
    """Finish the step of dt in w (qdd: stage 3's q_dd); False, w's state kept, if it diverged."""
    x, k = w[W_X:W_X + X_SIZE], w[W_K:W_K + 4 * X_SIZE].reshape((4, X_SIZE))
    k[3, 4:8] = qdd
    out = w[W_NEXT:W_NEXT + X_SIZE]
    if not _rk4_combine(x, k, dt, out):
        return False
    x[:] = out
    return True


@njit
def _soil_step(dt, w, p, h, loose, g, pend, npend, frozen, active, load):
    """
    Advance the terrain by the step of dt about to start from w; fill its soil coefficients.

    The teeth are taken at the step's predicted midpoint q + q_dot dt / 2 (the tip goes
    into w), with phi, the bucket angle of eq. 16, there; h .. load: the terrain's
    arrays (:attr:`.terrain.Terrain.arrays`), changed in place by :func:`terrain_step`.
    Returns the bucket's load (m^3).
    """
    x, q = w[W_X:W_X + X_SIZE], w[W_Q:W_Q + 4]
    for j in range(4):
        q[j] = x[j] + 0.5 * dt * x[4 + j]
    tip = w[W_TIP:W_TIP + 3]
    tip_and_jacobian(p[P_MAP:P_SOIL], q, tip, w[W_J:W_J + 12].reshape((3, 4)))
    phi = _bucket_angle(OPS, q[1] + q[2] + q[3])
    surface, heap = terrain_step(h, loose, g, pend, npend, frozen, active, load, tip, phi,
                                 x[0], dt)
    step_coefficients(p[P_SOIL:P_SOIL_ON], surface, tip, x[1] + x[2] + x[3], heap,
                      w[W_SC:W_SC + C_SIZE])
    return load[L_VOLUME]


class Simulator:
    """The hardware stand-in.  ``step(dt)`` advances it; the properties read it out."""

    def __init__(self, geom, params: DynamicsParams, theta0=None, soil_enabled: bool = True):
        self.geom, self.params = geom, params
        self.model = BackhoeModel(geom)
        self.hyd, self.soil = params.hydraulics, params.soil
        self.soil_enabled = soil_enabled
        c = geom.cylinders
        self.A_h, self.A_r = c.area_head, c.area_rod
        per, s = cylinder_constants(geom, self.hyd)
        map_c, table = map_tables(geom)
        self._p = np.concatenate([per.ravel(), s, map_c,
                                  soil_constants(self.soil.material, params.bucket.width,
                                                 self.soil),
                                  [1.0 if soil_enabled else 0.0], table.ravel()])
        self.terrain = Terrain(self.soil, params.bucket)
        self._density = self.soil.material.density  # kg/m^3, of the load
        # The work array the compiled calls share (W_*), and views of it: the state, the
        # stage's q, q_dot and torques for Pinocchio.
        self._w = np.zeros(W_SIZE)
        self._x = self._w[W_X:W_X + X_SIZE]
        self._qs, self._vs = self._w[W_XS:W_XS + 4], self._w[W_XS + 4:W_XS + 8]
        self._tau = self._w[W_TAU:W_TAU + 4]
        self._no_qdd = np.zeros(4)  # stage 0 reads no q_dd
        theta0 = params.rest_pose if theta0 is None else np.asarray(theta0, dtype=float)
        bk.joints_to_cylinders(geom, theta0)  # raises if the pose is outside the strokes
        self.t = 0.0
        p = self.holding_pressures(theta0)
        p_f = [load_pressure(p[i], p[5 + i], per, i) for i in range(5)]  # settled: no swing
        self.x = np.concatenate([theta0, np.zeros(4), p, np.zeros(5), p_f, np.zeros(3)])
        self.set_command(Command(bk.joints_to_cylinders(geom, theta0), np.zeros(5), active=False))

    @property
    def x(self) -> np.ndarray:
        """Return the state (X_SIZE,): q, q_dot, p_head, p_rod, spool, p_f, soil deflection."""
        return self._x

    @x.setter
    def x(self, value) -> None:
        self._x[:] = value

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
        self._w[W_CMD:W_CMD + CMD_SIZE] = self._command.packed()  # what the stages read

    # -- the model -----------------------------------------------------------------
    def derivative(self, x, command: Command):
        """
        Return dx/dt at x, the rod forces (N), cylinder lengths (m), rates (m/s), soil force (N).

        The soil at x under the terrain as it is; the simulator's own state is not touched.
        """
        w = self._w.copy()
        w[W_X:W_X + X_SIZE] = x
        w[W_CMD:W_CMD + CMD_SIZE] = command.packed()
        if self.soil_enabled:
            tip = w[W_TIP:W_TIP + 3]
            tip_and_jacobian(self._p[P_MAP:P_SOIL], w[W_X:W_X + 4], tip,
                             w[W_J:W_J + 12].reshape(3, 4))
            t = self.terrain
            surface = surface_at(t.heights, t.grid, tip[0], tip[1])
            step_coefficients(self._p[P_SOIL:P_SOIL_ON], surface, tip, x[1] + x[2] + x[3],
                              t.heap_height(), w[W_SC:W_SC + C_SIZE])
        _stage(0, 0.0, self._no_qdd, w, self._p)
        m = self.model
        dx = w[W_K:W_K + X_SIZE].copy()
        dx[4:8] = m.pin.aba(m.model, m.data, w[W_XS:W_XS + 4], w[W_XS + 4:W_XS + 8],
                            w[W_TAU:W_TAU + 4])
        return (dx, w[W_RATES:W_RATES + 5].copy(), w[W_Y:W_Y + 5].copy(),
                w[W_YD:W_YD + 5].copy(), w[W_F:W_F + 3].copy())

    def step(self, dt: float = 1e-3) -> None:
        """One RK4 step of dt seconds under the current command."""
        w, p = self._w, self._p
        if self.soil_enabled:
            self._dig(dt)
        m = self.model
        aba, model, data, qs, vs, tau = m.pin.aba, m.model, m.data, self._qs, self._vs, self._tau
        qdd = self._no_qdd
        for i in range(4):
            _stage(i, dt, qdd, w, p)
            qdd = aba(model, data, qs, vs, tau)
        if not _advance(dt, qdd, w):
            raise FloatingPointError(f'simulation diverged at t = {self.t:.4f} s')
        self.t += dt

    def _dig(self, dt) -> None:
        """Advance the terrain and the bucket's load by this step; put the load on the bucket."""
        mass = _soil_step(dt, self._w, self._p, *self.terrain.arrays) * self._density
        if abs(mass - self.model.payload) > 0.5 or (mass == 0.0 < self.model.payload):
            self.model.set_payload(mass, self.params.bucket.load_com)

    def reset_terrain(self) -> None:
        """Flatten the terrain, empty the bucket."""
        self.terrain.reset()
        self.model.set_payload(0.0, self.params.bucket.load_com)

    # -- read-out ------------------------------------------------------------------
    def readout(self):
        """(lengths, rates, rod forces, soil force at the tip) at the current state."""
        _, f, y, yd, F = self.derivative(self.x, self.command)
        return y, yd, f, F

    def pump_power(self, yd) -> float:
        """
        Return the power the pump puts into the oil now (W), at rod speeds yd (m/s).

        The load-sensing pump's supply (:func:`.hydraulics.supply_pressure`) times what the
        moving rods take in (the head's area extending, the annulus retracting), while a
        valve is open.  Leakage, the relief's flow and the standby flow are not counted.
        """
        x = self._x
        spool = x[18:23]
        if not np.any(spool != 0.0):
            return 0.0
        supply = supply_pressure(x[8:13], x[13:18], spool, self._p[P_S:P_MAP])
        flow = sum(self.A_h[i] * v if v > 0.0 else self.A_r[i] * -v for i, v in enumerate(yd))
        return supply * float(flow)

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
