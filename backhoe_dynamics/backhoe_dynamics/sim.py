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
    def _orifice(self, dp):
        """sign(dp) sqrt(|dp|), linear below 1 bar so the flow stays smooth at dp = 0."""
        p_lin = 1e5
        a = np.abs(dp)
        return np.where(a > p_lin, np.sign(dp) * np.sqrt(a), dp / math.sqrt(p_lin))

    def derivative(self, x, command: Command):
        """dx/dt and the rod forces, the cylinder lengths and rates, the soil force."""
        q, qd = x[:4], x[4:8]
        p_h, p_r = x[8:13], x[13:18]
        geom, hyd = self.geom, self.hyd
        y = np.asarray(bk.joints_to_cylinders(geom, q, check=False))
        arm = np.asarray(bk.cylinder_moment_arms(geom, y, check=False))
        yd = arm * qd[[0, 0, 1, 2, 3]]
        # Rod forces: pressures, friction, end stops.
        f = p_h * self.A_h - p_r * self.A_r
        f -= hyd.coulomb_friction * np.tanh(yd / hyd.friction_speed) + hyd.viscous_friction * yd
        c = geom.cylinders
        under, over = c.min_length - y, y - c.max_length
        k, b = hyd.end_stop_stiffness, hyd.end_stop_damping
        f += np.where(under > 0, k * under - b * np.minimum(yd, 0.0), 0.0)
        f -= np.where(over > 0, k * over + b * np.maximum(yd, 0.0), 0.0)
        tau = bk.joint_torques(arm, f)
        # Soil at the tip, through J^T.
        F_soil = np.zeros(3)
        if self.soil_enabled:
            tip, _ = bk.forward_kinematics(geom, q)
            Jv = bk.jacobian(geom, q)[:3]
            F_soil = soil_force(self.soil, np.asarray(tip), Jv @ qd)
            tau = tau + Jv.T @ F_soil
        qdd = self.model.forward_dynamics(q, qd, tau)
        # Valves: the servo law commands the spool, which follows with a first-order lag.
        if command.active:
            u_cmd = np.clip(hyd.position_gain * (command.length - y) + command.velocity / self.v_max, -1.0, 1.0)
        else:
            u_cmd = np.zeros(5)
        u = np.clip(x[18:23], -1.0, 1.0)
        du = (u_cmd - u) / hyd.spool_time_constant
        pt = self.hyd.tank_pressure
        up = u > 0
        a = np.abs(u)
        # Load-sensing pump: supply at the highest working inlet pressure plus the
        # valves' rated drop (standby when all are closed), never above the relief.
        p_in = np.where(up, p_h, p_r)
        load = float(np.max(np.where(a > 0, p_in, pt)))
        ps = min(load + hyd.valve_pressure_drop, self.p_relief)
        # Meter-in and meter-out orifices; the outlet is held to the flow of the
        # pump-limited speed u v_max, so an overrunning load cannot outrun the pump.
        q_in = self.K_v * a * np.maximum(self._orifice(ps - p_in), 0.0)
        q_out = self.K_v * a * np.maximum(np.where(up, self._orifice(p_r - pt), self._orifice(p_h - pt)), 0.0)
        ratio = np.where(up, self.A_r / self.A_h, self.A_h / self.A_r)
        q_out = np.minimum(q_out, a * hyd.pump_flow * ratio)
        # One pump: scale all flows together if the inflows ask for more than it gives.
        inflow = q_in.sum()
        if inflow > hyd.pump_flow:
            s = hyd.pump_flow / inflow
            q_in, q_out = q_in * s, q_out * s
        Q_h = np.where(up, q_in, -q_out)
        Q_r = np.where(up, -q_out, q_in)
        # Leakage across the piston, relief above the relief setting, make-up below tank.
        Q_leak = hyd.leakage * (p_h - p_r)
        K = hyd.relief_conductance
        pr_ = self.p_relief
        rel_h = K * (np.maximum(p_h - pr_, 0.0) - np.maximum(pt - p_h, 0.0))
        rel_r = K * (np.maximum(p_r - pr_, 0.0) - np.maximum(pt - p_r, 0.0))
        V_h = hyd.line_volume_head + self.A_h * np.maximum(y - c.min_length, 0.0)
        V_r = hyd.line_volume_rod + self.A_r * np.maximum(c.max_length - y, 0.0)
        beta = hyd.bulk_modulus
        dp_h = beta / V_h * (Q_h - self.A_h * yd - Q_leak - rel_h)
        dp_r = beta / V_r * (Q_r + self.A_r * yd + Q_leak - rel_r)
        dx = np.concatenate([qd, qdd, dp_h, dp_r, du])
        return dx, f, y, yd, F_soil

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
