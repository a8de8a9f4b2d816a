"""The simulated machine: rigid arm (eq. 109) + valve-controlled cylinders + soil.

State x = [q (4, rad), q_dot (4, rad/s), p_head (5, Pa), p_rod (5, Pa), spool (5)], integrated by
classical RK4 at a fixed step (1 ms by default): semi-implicit Euler drifts badly in
energy on this arm, whose M varies strongly with the pose.

Cylinder i (CylinderState order): rod force f = p_head A_head - p_rod A_rod - friction
+ end-stop force; joint torques through the kinematics' force-to-torque map (eqs.
44-89), never a shortcut.  Chambers: p_dot = beta / V (Q_valve -+ A y_dot - leakage -
relief), V = line volume + swept volume.  The valve is a critical-centre 4-way
proportional valve: spool u = clip(K_p (y_set - y) + v_ff / v_max, -1, 1), orifice flow
Q = K_v u sqrt(dp), fed by one load-sensing pump (supply = highest working pressure +
the valves' rated drop, at most the relief setting) whose flow is shared (all flows
scaled down together when the inflows would exceed it); the outlet is held to the flow
of the pump-limited speed, so an overrunning load cannot outrun the pump.  Relief and make-up valves
keep each chamber in [tank, relief].  The end stops are a spring and a one-way damper:
they store and dissipate energy, never make it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import backhoe_kinematics as bk

from .model import BackhoeModel
from .params import DynamicsParams


_NO_FORCE = np.zeros(3)
_P_LIN = 1e5  # Pa: the orifice law is linear below 1 bar, so flow is smooth at dp = 0


def _orifice(dp: float) -> float:
    """sign(dp) sqrt(|dp|), linear below _P_LIN."""
    if dp > _P_LIN:
        return math.sqrt(dp)
    if dp < -_P_LIN:
        return -math.sqrt(-dp)
    return dp / math.sqrt(_P_LIN)


@dataclass
class _PerCylinder:
    """The five cylinders' constants as plain floats (the derivative's inner loops)."""

    A_h: tuple
    A_r: tuple
    y_min: tuple
    y_max: tuple
    V_h0: tuple
    V_r0: tuple
    F_c: tuple
    b_v: tuple
    v_max: tuple


@dataclass
class Command:
    """Length setpoints (m) and feed-forward velocities (m/s); active=False closes the valves."""

    length: np.ndarray
    velocity: np.ndarray
    active: bool = True


def soil_force(soil, tip, tip_velocity) -> np.ndarray:
    """Force of the soil on the bucket tip (N, base frame).

    Below the ground at depth d: vertical penetration resistance k d (plus damping while
    pushing in), and a cutting resistance against the horizontal motion that grows with
    depth and with speed, c d (1 + |v_h| / v_ref), smoothed by tanh below speed_epsilon.
    """
    depth = soil.ground_height - tip[2]
    if depth <= 0.0:
        return np.zeros(3)
    vz = tip_velocity[2]
    fz = soil.stiffness * depth + (soil.damping * -vz if vz < 0.0 else 0.0)
    vh = tip_velocity[:2]
    speed = math.hypot(vh[0], vh[1])
    F = np.array([0.0, 0.0, fz])
    if speed > 0.0:
        mag = soil.cutting_coefficient * depth * (1.0 + speed / soil.cutting_speed_ref)
        mag *= math.tanh(speed / soil.speed_epsilon)
        F[:2] = -mag * vh / speed
    return F


class Simulator:
    """The hardware stand-in.  ``step(dt)`` advances it; the properties read it out."""

    def __init__(self, geom, params: DynamicsParams, theta0=None, soil_enabled: bool = True):
        self.geom, self.params = geom, params
        self.model = BackhoeModel(geom)
        self.hyd, self.soil = params.hydraulics, params.soil
        self.soil_enabled = soil_enabled
        c = geom.cylinders
        self.A_h, self.A_r = c.area_head, c.area_rod
        self.p_relief = c.relief_pressure
        # Valve size: fully open it passes the whole pump flow at the rated pressure drop.
        self.K_v = self.hyd.pump_flow / math.sqrt(self.hyd.valve_pressure_drop)
        self.v_max = self.hyd.pump_flow / self.A_h  # m/s extending at full pump flow
        t = lambda a: tuple(float(v) for v in a)  # noqa: E731
        self._k = _PerCylinder(t(self.A_h), t(self.A_r), t(c.min_length), t(c.max_length),
                               t(self.hyd.line_volume_head), t(self.hyd.line_volume_rod),
                               t(self.hyd.coulomb_friction), t(self.hyd.viscous_friction), t(self.v_max))
        theta0 = params.rest_pose if theta0 is None else np.asarray(theta0, dtype=float)
        bk.joints_to_cylinders(geom, theta0)  # raises if the pose is outside the strokes
        self.t = 0.0
        self.x = np.concatenate([theta0, np.zeros(4), self.holding_pressures(theta0), np.zeros(5)])
        self.command = Command(bk.joints_to_cylinders(geom, theta0), np.zeros(5), active=False)
        self.last_tip_force = np.zeros(3)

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
    def derivative(self, x, command: Command):
        """dx/dt and the rod forces, the cylinder lengths and rates, the soil force.

        Plain floats per cylinder: numpy's per-call cost dominated five-element arrays.
        """
        xs = x.tolist()
        q, qd = xs[0:4], xs[4:8]
        geom, hyd, k = self.geom, self.hyd, self._k
        y = bk.joints_to_cylinders(geom, q, check=False).tolist()
        arm = bk.cylinder_moment_arms(geom, y, check=False).tolist()
        rate = (qd[0], qd[0], qd[1], qd[2], qd[3])
        yd = [arm[i] * rate[i] for i in range(5)]
        # Rod forces: pressures, friction, end stops (spring plus one-way damper).
        f = [0.0] * 5
        for i in range(5):
            fi = xs[8 + i] * k.A_h[i] - xs[13 + i] * k.A_r[i]
            fi -= k.F_c[i] * math.tanh(yd[i] / hyd.friction_speed) + k.b_v[i] * yd[i]
            under, over = k.y_min[i] - y[i], y[i] - k.y_max[i]
            if under > 0:
                fi += hyd.end_stop_stiffness * under - hyd.end_stop_damping * min(yd[i], 0.0)
            elif over > 0:
                fi -= hyd.end_stop_stiffness * over + hyd.end_stop_damping * max(yd[i], 0.0)
            f[i] = fi
        tau = np.array([arm[0] * f[0] + arm[1] * f[1], arm[2] * f[2], arm[3] * f[3], arm[4] * f[4]])
        # Soil at the tip, through J^T.
        F_soil = _NO_FORCE
        if self.soil_enabled:
            tip, _ = bk.forward_kinematics(geom, q)
            if tip[2] < self.soil.ground_height:
                Jv = bk.jacobian(geom, q)[:3]
                F_soil = soil_force(self.soil, tip, Jv @ np.array(qd))
                tau = tau + Jv.T @ F_soil
        qdd = self.model.forward_dynamics(x[0:4], x[4:8], tau).tolist()
        # Valves: the servo law commands the spool, which follows with a first-order lag.
        pt, relief = hyd.tank_pressure, self.p_relief
        u = [min(max(v, -1.0), 1.0) for v in xs[18:23]]
        if command.active:
            L, V = command.length, command.velocity
            u_cmd = [min(max(hyd.position_gain * (L[i] - y[i]) + V[i] / k.v_max[i], -1.0), 1.0)
                     for i in range(5)]
        else:
            u_cmd = [0.0] * 5
        du = [(u_cmd[i] - u[i]) / hyd.spool_time_constant for i in range(5)]
        # Load-sensing pump: supply at the highest working inlet pressure plus the
        # valves' rated drop (standby when all are closed), never above the relief.
        p_in = [xs[8 + i] if u[i] > 0 else xs[13 + i] for i in range(5)]
        load = max([pt] + [p_in[i] for i in range(5) if u[i] != 0.0])
        ps = min(load + hyd.valve_pressure_drop, relief)
        # Meter-in and meter-out orifices; the outlet is held to the flow of the
        # pump-limited speed u v_max, so an overrunning load cannot outrun the pump.
        q_in, q_out = [0.0] * 5, [0.0] * 5
        for i in range(5):
            a = abs(u[i])
            if a == 0.0:
                continue
            p_out = xs[13 + i] if u[i] > 0 else xs[8 + i]
            ratio = k.A_r[i] / k.A_h[i] if u[i] > 0 else k.A_h[i] / k.A_r[i]
            q_in[i] = self.K_v * a * max(_orifice(ps - p_in[i]), 0.0)
            q_out[i] = min(self.K_v * a * max(_orifice(p_out - pt), 0.0), a * hyd.pump_flow * ratio)
        # One pump: scale all flows together if the inflows ask for more than it gives.
        inflow = sum(q_in)
        scale = hyd.pump_flow / inflow if inflow > hyd.pump_flow else 1.0
        dp_h, dp_r = [0.0] * 5, [0.0] * 5
        K_rel, beta = hyd.relief_conductance, hyd.bulk_modulus
        for i in range(5):
            ph, pr = xs[8 + i], xs[13 + i]
            if u[i] > 0:
                Q_h, Q_r = q_in[i] * scale, -q_out[i] * scale
            else:
                Q_h, Q_r = -q_out[i] * scale, q_in[i] * scale
            # Leakage across the piston, relief above its setting, make-up below tank.
            Q_leak = hyd.leakage * (ph - pr)
            rel_h = K_rel * (max(ph - relief, 0.0) - max(pt - ph, 0.0))
            rel_r = K_rel * (max(pr - relief, 0.0) - max(pt - pr, 0.0))
            V_h = k.V_h0[i] + k.A_h[i] * max(y[i] - k.y_min[i], 0.0)
            V_r = k.V_r0[i] + k.A_r[i] * max(k.y_max[i] - y[i], 0.0)
            dp_h[i] = beta / V_h * (Q_h - k.A_h[i] * yd[i] - Q_leak - rel_h)
            dp_r[i] = beta / V_r * (Q_r + k.A_r[i] * yd[i] + Q_leak - rel_r)
        dx = np.array(qd + qdd + dp_h + dp_r + du)
        return dx, np.array(f), np.array(y), np.array(yd), F_soil

    def step(self, dt: float = 1e-3) -> None:
        """One RK4 step of dt seconds under the current command."""
        x, cmd = self.x, self.command
        k1 = self.derivative(x, cmd)[0]
        k2 = self.derivative(x + 0.5 * dt * k1, cmd)[0]
        k3 = self.derivative(x + 0.5 * dt * k2, cmd)[0]
        k4 = self.derivative(x + dt * k3, cmd)[0]
        x_new = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x_new)):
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
