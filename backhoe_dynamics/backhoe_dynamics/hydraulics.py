"""
The five valve-controlled cylinders: rod forces and the rates of pressures and spools.

Cylinder i (CylinderState order): rod force f = p_head A_head - p_rod A_rod - friction +
end-stop force.  Chambers: p_dot = beta / V (Q_valve -+ A y_dot - leakage - relief),
V = line volume + swept volume.  The valve is a critical-centre 4-way proportional
valve: spool u = clip(K_p (y_set - y) + v_ff / v_max - K_pf (p_L - p_f), -1, 1), followed
with a first-order lag, where p_L = p_head - p_rod A_rod / A_head is the load pressure and
p_f its low-pass over T_pf: dynamic pressure feedback, which bleeds the chamber like a
leak while the load pressure swings (the oil column's mode with the arm's inertia) and
not at all under a steady load, so the setpoint is still held without error.

Orifice flow Q = K_v u sqrt(dp), fed by one load-sensing pump (supply = highest working
pressure + the valves' rated drop, at most the relief setting) whose flow is shared (all
flows scaled down together when the inflows would exceed it); the outlet is held to the
flow of the pump-limited speed, so an overrunning load cannot outrun the pump.  Relief
and make-up valves keep each chamber in [tank, relief].  The end stops are a spring and
a one-way damper: they store and dissipate energy, never make it; the spring is the
cylinder's steel load path (:func:`end_stop_stiffness`).

:func:`cylinder_rates` is the simulator's inner loop, four times per physics step: it is
compiled by numba when numba is installed and runs as plain Python otherwise (about
ten times slower), with the same results.
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import njit

# Rows of the per-cylinder constants array (see cylinder_constants).
A_H, A_R, Y_MIN, Y_MAX, V_H0, V_R0, F_C, B_V, V_MAX, K_POS, K_STOP, K_PF, T_PF, N_PER = range(14)
# Entries of the scalar constants array.
(BETA, P_TANK, P_RELIEF, Q_PUMP, DP_VALVE, K_VALVE, T_SPOOL, LEAKAGE, K_RELIEF,
 B_STOP, V_FRICTION, N_SCALAR) = range(12)
P_LIN = 1e5  # Pa: the orifice law is linear below 1 bar, so flow is smooth at dp = 0


def end_stop_stiffness(geom, hyd) -> np.ndarray:
    """
    Return each end stop's stiffness (5, N/m): E x rod section / max length.

    The piston bottoms on steel; what gives is the load path, the rod in compression
    (pins and barrel in series, stiffer, are left out: an upper bound).
    """
    c = geom.cylinders
    return hyd.end_stop_modulus * (math.pi / 4.0) * c.rod**2 / c.max_length


def cylinder_constants(geom, hyd) -> tuple[np.ndarray, np.ndarray]:
    """
    (per-cylinder constants (N_PER, 5), scalars (N_SCALAR,)) in SI, for :func:`cylinder_rates`.

    The valve is sized so that fully open it passes the whole pump flow at the rated
    pressure drop; v_max is the extending speed at full pump flow.
    """
    c = geom.cylinders
    per = np.zeros((N_PER, 5))
    per[A_H], per[A_R] = c.area_head, c.area_rod
    per[Y_MIN], per[Y_MAX] = c.min_length, c.max_length
    per[V_H0], per[V_R0] = hyd.line_volume_head, hyd.line_volume_rod
    per[F_C], per[B_V] = hyd.coulomb_friction, hyd.viscous_friction
    per[V_MAX] = hyd.pump_flow / c.area_head
    per[K_POS] = hyd.position_gain
    per[K_STOP] = end_stop_stiffness(geom, hyd)
    per[K_PF] = hyd.pressure_feedback_gain
    per[T_PF] = hyd.pressure_feedback_time_constant
    s = np.zeros(N_SCALAR)
    s[BETA], s[P_TANK], s[P_RELIEF] = hyd.bulk_modulus, hyd.tank_pressure, float(c.relief_pressure)
    s[Q_PUMP], s[DP_VALVE] = hyd.pump_flow, hyd.valve_pressure_drop
    s[K_VALVE] = hyd.pump_flow / math.sqrt(hyd.valve_pressure_drop)
    s[T_SPOOL], s[LEAKAGE] = hyd.spool_time_constant, hyd.leakage
    s[K_RELIEF] = hyd.relief_conductance
    s[B_STOP] = hyd.end_stop_damping
    s[V_FRICTION] = hyd.friction_speed
    return per, s


@njit(cache=True)
def _orifice(dp):
    """sign(dp) sqrt(|dp|), linear below P_LIN."""
    if dp > P_LIN:
        return math.sqrt(dp)
    if dp < -P_LIN:
        return -math.sqrt(-dp)
    return dp / math.sqrt(P_LIN)


@njit(cache=True)
def load_pressure(p_h, p_r, per, i):
    """Cylinder i's load pressure p_L (Pa): the pressures' net force over the head's area."""
    return p_h - p_r * per[A_R, i] / per[A_H, i]


@njit(cache=True)
def supply_pressure(p_h, p_r, spool, s):
    """
    Return the load-sensing pump's supply pressure (Pa).

    The highest working inlet pressure of an open valve (the head's extending, the rod
    side's retracting) plus the valves' rated drop (standby when all are closed), never
    above the relief.  p_h, p_r: chamber pressures (Pa); spool: openings; s: the scalars
    of :func:`cylinder_constants`.
    """
    load = s[P_TANK]
    for i in range(5):
        if spool[i] > 0.0:
            load = max(load, p_h[i])
        elif spool[i] < 0.0:
            load = max(load, p_r[i])
    return min(load + s[DP_VALVE], s[P_RELIEF])


@njit(cache=True)
def cylinder_rates(p_h, p_r, spool, p_f, y, yd, active, y_set, v_ff, per, s, out):
    """
    Rod forces and state rates of the five cylinders.

    p_h, p_r: chamber pressures (Pa); spool: openings (-1..1); p_f: the load pressures'
    low-pass (Pa); y, yd: lengths (m) and rates (m/s); active: follow (y_set (m), v_ff
    (m/s)) or close the valves; per, s: from :func:`cylinder_constants`.  Fills out
    (5, 5): rod force (N), dp_head/dt and dp_rod/dt (Pa/s), spool rate (1/s), dp_f/dt
    (Pa/s).
    """
    pt, relief = s[P_TANK], s[P_RELIEF]
    # Rod forces: pressures, friction, end stops (spring plus one-way damper).
    for i in range(5):
        f = p_h[i] * per[A_H, i] - p_r[i] * per[A_R, i]
        f -= per[F_C, i] * math.tanh(yd[i] / s[V_FRICTION]) + per[B_V, i] * yd[i]
        under, over = per[Y_MIN, i] - y[i], y[i] - per[Y_MAX, i]
        if under > 0.0:
            f += per[K_STOP, i] * under - s[B_STOP] * min(yd[i], 0.0)
        elif over > 0.0:
            f -= per[K_STOP, i] * over + s[B_STOP] * max(yd[i], 0.0)
        out[0, i] = f
    # Valves: the servo law commands the spool, which follows with a first-order lag.
    for i in range(5):
        u = min(max(spool[i], -1.0), 1.0)
        p_swing = load_pressure(p_h[i], p_r[i], per, i) - p_f[i]
        out[4, i] = p_swing / per[T_PF, i]
        u_cmd = 0.0
        if active:
            u_cmd = (per[K_POS, i] * (y_set[i] - y[i]) + v_ff[i] / per[V_MAX, i]
                     - per[K_PF, i] * p_swing)
            u_cmd = min(max(u_cmd, -1.0), 1.0)
        out[3, i] = (u_cmd - u) / s[T_SPOOL]
    ps = supply_pressure(p_h, p_r, spool, s)
    # Meter-in and meter-out orifices; the outlet is held to the flow of the pump-limited
    # speed |u| v_max, so an overrunning load cannot outrun the pump.  Flows are signed
    # into the head (q_h, held in out[1] until the pressure rates replace them) and into
    # the rod side (q_r, in out[2]).
    q_h, q_r = out[1], out[2]
    inflow = 0.0
    for i in range(5):
        q_h[i] = q_r[i] = 0.0
        u = min(max(spool[i], -1.0), 1.0)
        a = abs(u)
        if a == 0.0:
            continue
        if u > 0.0:
            q_in = s[K_VALVE] * a * max(_orifice(ps - p_h[i]), 0.0)
            q_out = min(s[K_VALVE] * a * max(_orifice(p_r[i] - pt), 0.0),
                        a * s[Q_PUMP] * per[A_R, i] / per[A_H, i])
            q_h[i], q_r[i] = q_in, -q_out
        else:
            q_in = s[K_VALVE] * a * max(_orifice(ps - p_r[i]), 0.0)
            q_out = min(s[K_VALVE] * a * max(_orifice(p_h[i] - pt), 0.0),
                        a * s[Q_PUMP] * per[A_H, i] / per[A_R, i])
            q_h[i], q_r[i] = -q_out, q_in
        inflow += q_in
    # One pump: scale all flows together if the inflows ask for more than it gives.
    scale = s[Q_PUMP] / inflow if inflow > s[Q_PUMP] else 1.0
    for i in range(5):
        ph, pr = p_h[i], p_r[i]
        # Leakage across the piston, relief above its setting, make-up below tank.
        q_leak = s[LEAKAGE] * (ph - pr)
        rel_h = s[K_RELIEF] * (max(ph - relief, 0.0) - max(pt - ph, 0.0))
        rel_r = s[K_RELIEF] * (max(pr - relief, 0.0) - max(pt - pr, 0.0))
        V_h = per[V_H0, i] + per[A_H, i] * max(y[i] - per[Y_MIN, i], 0.0)
        V_r = per[V_R0, i] + per[A_R, i] * max(per[Y_MAX, i] - y[i], 0.0)
        out[1, i] = s[BETA] / V_h * (q_h[i] * scale - per[A_H, i] * yd[i] - q_leak - rel_h)
        out[2, i] = s[BETA] / V_r * (q_r[i] * scale + per[A_R, i] * yd[i] + q_leak - rel_r)
