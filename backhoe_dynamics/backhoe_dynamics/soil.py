"""
The soil: the cutting resistance on the bucket from soil mechanics, and what the bucket holds.

Cutting (:func:`cutting_force`): the fundamental earthmoving equation (Reece 1964) in the
wedge form of McKyes (1985, "Soil Cutting and Tillage", ch. 4) as Luengo, Singh & Cannon
(1998) use it for an excavator bucket.  A blade of width w at rake angle rho (from the
horizontal, on the side it moves away from) at depth of cut d pushes a wedge of soil
that fails along a plane at beta from the horizontal.  On the wedge: its weight and a
surcharge Q(beta) on it, the blade's push (at the soil-tool friction angle delta to the
blade's normal, plus the adhesion c_a along it) and the soil below the failure plane
(at the internal friction angle phi to the plane's normal, plus the cohesion c along
it).  Their balance gives the blade force, linear in each term:

    F(beta) = w (gamma d^2 N_gamma + c d N_c + c_a d N_a) + Q(beta) N_Q,   gamma = rho_s g,

and the soil fails on the beta that needs the least horizontal force.  For a smooth
vertical blade in cohesionless soil that is Rankine's passive pressure, with wall
friction Coulomb's passive wedge (test_soil).

The surcharge is McKyes' pressure on the wedge's top, d (cot rho + cot beta) long, not a
fixed load (:func:`surcharge_load`): the soil pushed ahead stands against the blade as a
heap at the angle of repose, its pressure gamma (h_s - x tan repose) at x ahead of the
blade, so a longer wedge carries more of it, up to the whole heap.  With a uniform
pressure q (a repose of 0) that is McKyes' q d N_q term exactly (test_soil).

On the simulated tip (:func:`soil_force_into`, in the RK4 stages): below the terrain by
d, the horizontal force against the tip's horizontal motion and the vertical one the
wedge puts on the blade (rake from the bucket's pose), with the step's coefficients
(F = C_2 d^2 + C_1 d, from the wedge at the step's start, :func:`step_coefficients`),
taken up by the soil's elastic deflection before it fails (a state of the simulator);
and a bearing resistance, up to k d (+ damping while pushing in), taken up by pushing in
and given back as the blade moves on, that holds a bucket pressed into the ground, which
the wedge (a cutting model) does not.
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import njit

G = 9.80665  # m/s^2 (standard gravity)
# Entries of the soil's constants array (see soil_constants).
(S_GAMMA, S_COHESION, S_PHI, S_DELTA, S_ADHESION, S_WIDTH, S_RHO_MIN, S_RHO_MAX, S_K, S_B,
 S_TRAVEL, S_RELEASE, S_REPOSE, S_SIZE) = range(14)
# Entries of a step's coefficients (see step_coefficients), read by soil_force_into.
C_ON, C_SURFACE, C_H2, C_H1, C_V2, C_V1, C_K, C_B, C_TRAVEL, C_RELEASE, C_SIZE = range(11)
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)
TOLERANCE = 1e-8  # rad, on the failure angle
# With a heap the force can have a second minimum where the wedge's top first covers all of
# it: the least of a scan at this many angles is bracketed before the golden section.
_SCAN = 16


def soil_constants(soil, bucket_width: float, bearing) -> np.ndarray:
    """Pack a SoilMaterial, the bucket's width (m) and the bearing terms for the kernels."""
    c = np.zeros(S_SIZE)
    c[S_GAMMA] = soil.density * G
    c[S_COHESION], c[S_PHI] = soil.cohesion, soil.friction_angle
    c[S_DELTA], c[S_ADHESION] = soil.tool_friction_angle, soil.adhesion
    c[S_WIDTH] = bucket_width
    c[S_RHO_MIN], c[S_RHO_MAX] = bearing.rake_range
    c[S_K], c[S_B] = bearing.stiffness, bearing.damping
    c[S_TRAVEL], c[S_RELEASE] = bearing.failure_travel, bearing.release_time
    c[S_REPOSE] = math.tan(soil.repose_angle)  # the slope of the heap pushed ahead
    return c


def critical_height(soil) -> float:
    """
    Height (m) a vertical cut in the intact soil stands to: 4 c / gamma tan(45 deg + phi / 2).

    Rankine's active pressure is negative (tension) down to 2 c / (gamma sqrt(K_a)), and
    a vertical cut stands to twice that (Terzaghi; Das, "Principles of Geotechnical
    Engineering", the critical height of a cut); 0 for a soil without cohesion.
    """
    gamma = soil.density * G
    return 4.0 * soil.cohesion / gamma * math.tan(0.25 * math.pi + 0.5 * soil.friction_angle)


@njit(cache=True)
def surcharge_load(c, top, h_s):
    """
    Weight (N) of the heap ahead of the blade that bears on the wedge's top.

    The top runs top = d (cot rho + cot beta) (m) forward from where the blade meets the
    surface; the heap's pressure there is gamma (h_s - x tan repose) (McKyes' q, uniform
    for a repose of 0), integrated over the part of the top the heap covers.  h_s (m):
    the heap's height at the blade (:meth:`.terrain.Terrain.heap_height`).
    """
    if not h_s > 0.0:
        return 0.0
    slope = c[S_REPOSE]
    covered = top if slope <= 0.0 else min(top, h_s / slope)
    return c[S_GAMMA] * c[S_WIDTH] * covered * (h_s - 0.5 * slope * covered)


@njit(cache=True)
def _wedge_constants(c, rho):
    """
    Return the wedge's terms that do not depend on beta: (u_x, u_z, cot rho, tan phi).

    u = (sin rho, cos rho) + tan(delta) (cos rho, -sin rho): the direction of the
    blade's normal push on the wedge with the friction against the soil sliding up it,
    at rake rho (rad).
    """
    sr, cr, t_delta = math.sin(rho), math.cos(rho), math.tan(c[S_DELTA])
    return sr + t_delta * cr, cr - t_delta * sr, cr / sr, math.tan(c[S_PHI])


@njit(cache=True)
def _wedge(sb, cb, k, out):
    """
    Blade force per unit of each term at failure angle beta: out = (H, V) x 4 terms.

    sb, cb: sin(beta), cos(beta).

    Terms: weight (per gamma w d^2), cohesion (per c w d), adhesion (per c_a w d),
    surcharge (per Q).  H: the horizontal push the blade needs (+: into the soil), V:
    the vertical force the blade puts on the soil (+: up).  k: the terms of
    :func:`_wedge_constants`.  False if the wedge has no solution at this beta.
    """
    ux, uz, cot_rho, t_phi = k
    # Blade on the wedge: N_b u + C_a (cr, -sr), friction and adhesion against the soil
    # sliding up it.  Soil below on the wedge: N_f s - C (cb, sb), s = (-sb, cb) -
    # tan(phi) (cb, sb).  Weight and surcharge (0, -(W + Q)).  Balance: N_b u + N_f s =
    # R, per term.
    sx, sz = -sb - t_phi * cb, cb - t_phi * sb
    det = ux * sz - uz * sx
    if not det > 1e-9:
        return False
    cot_beta = cb / sb
    for term in range(4):
        if term == 0:  # W = 1/2 gamma w d^2 (cot rho + cot beta)
            rx, rz = 0.0, 0.5 * (cot_rho + cot_beta)
        elif term == 1:  # C = c w d / sin(beta) along (cb, sb)
            rx, rz = cot_beta, 1.0
        elif term == 2:  # C_a = c_a w d / sin(rho) along (cr, -sr), moved over
            rx, rz = -cot_rho, 1.0
        else:  # Q
            rx, rz = 0.0, 1.0
        n_b = (rx * sz - rz * sx) / det
        out[2 * term], out[2 * term + 1] = n_b * ux, n_b * uz
    out[4] += cot_rho  # the adhesion is part of the blade's force too
    out[5] -= 1.0
    return True


@njit(cache=True)
def _horizontal(beta, k, c, d, h_s, work):
    """Return the horizontal force (N) the blade needs with the soil failing at beta."""
    sb, cb = math.sin(beta), math.cos(beta)
    if not _wedge(sb, cb, k, work):
        return math.inf
    w = c[S_WIDTH]
    return (w * (c[S_GAMMA] * d * d * work[0] + c[S_COHESION] * d * work[2]
                 + c[S_ADHESION] * d * work[4])
            + surcharge_load(c, _top(d, k, sb, cb), h_s) * work[6])


@njit(cache=True)
def _top(d, k, sb, cb):
    """Return the length (m) of the wedge's top, d (cot rho + cot beta); k: _wedge_constants'."""
    return d * (k[2] + cb / sb)


@njit(cache=True)
def failure_angle(c, rho, d, h_s):
    """Return the failure plane's angle beta (rad) that needs the least horizontal force."""
    return _least_force_angle(c, _wedge_constants(c, rho), d, h_s)


@njit(cache=True)
def _least_force_angle(c, k, d, h_s):
    """
    :func:`failure_angle` with the rake's terms k (:func:`_wedge_constants`) given.

    Brent's minimisation (golden sections and parabolas through the last three
    points) to TOLERANCE: the force is least there, so it is off by a part in 1e14.
    """
    work = np.empty(8)
    lo, hi = 1e-3, 0.5 * math.pi - 1e-3
    if h_s > 0.0:
        width = (hi - lo) / _SCAN
        least, k_least = math.inf, 0
        for n in range(_SCAN + 1):
            f = _horizontal(lo + n * width, k, c, d, h_s, work)
            if f < least:
                least, k_least = f, n
        lo, hi = lo + max(k_least - 1, 0) * width, lo + min(k_least + 1, _SCAN) * width
    x = w = v = lo + (1.0 - _GOLDEN) * (hi - lo)
    fx = fw = fv = _horizontal(x, k, c, d, h_s, work)
    step = last = 0.0  # this step and the one before the last
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if abs(x - mid) <= 2.0 * TOLERANCE - 0.5 * (hi - lo):
            break
        p = q = 0.0
        if abs(last) > TOLERANCE:  # a parabola through x, w and v
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            before, last = last, step
        else:
            before = 0.0
        if abs(p) < abs(0.5 * q * before) and q * (lo - x) < p < q * (hi - x):
            step = p / q  # its vertex, unless that is within TOLERANCE of the bracket
            if x + step - lo < 2.0 * TOLERANCE or hi - x - step < 2.0 * TOLERANCE:
                step = TOLERANCE if x < mid else -TOLERANCE
        else:  # a golden section of the larger part
            last = (hi - x) if x < mid else (lo - x)
            step = (1.0 - _GOLDEN) * last
        u = x + (step if abs(step) >= TOLERANCE else math.copysign(TOLERANCE, step))
        fu = _horizontal(u, k, c, d, h_s, work)
        if fu <= fx:
            if u < x:
                hi = x
            else:
                lo = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                lo = u
            else:
                hi = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x


@njit(cache=True)
def _cutting_terms(c, rho, d, h_s, out):
    """
    Fill out = (H2, H1, V2, V1, H_Q, V_Q) at the least-force beta; return beta.

    The soil's own terms by power of d, and the surcharge's force (N) at that beta.
    """
    work = np.empty(8)
    k = _wedge_constants(c, rho)
    beta = _least_force_angle(c, k, d, h_s)
    sb, cb = math.sin(beta), math.cos(beta)
    _wedge(sb, cb, k, work)
    w = c[S_WIDTH]
    out[0] = w * c[S_GAMMA] * work[0]
    out[1] = w * (c[S_COHESION] * work[2] + c[S_ADHESION] * work[4])
    out[2] = w * c[S_GAMMA] * work[1]
    out[3] = w * (c[S_COHESION] * work[3] + c[S_ADHESION] * work[5])
    Q = surcharge_load(c, _top(d, k, sb, cb), h_s)
    out[4], out[5] = Q * work[6], Q * work[7]
    return beta


def cutting_force(constants, rake: float, depth: float, heap: float = 0.0) -> tuple:
    """
    Return (H, V, beta): the fundamental earthmoving equation for one cut.

    H (N): the horizontal force the blade needs; V (N): the vertical force it puts on
    the soil (+ up, so the soil pushes the blade down by V); beta (rad): the failure
    plane.  constants from :func:`soil_constants`; rake (rad), depth of cut (m), heap:
    the height (m) at the blade of the soil pushed ahead (:func:`.terrain.heap_length`).
    """
    t = np.empty(6)
    beta = _cutting_terms(np.asarray(constants, dtype=float), float(rake), float(depth),
                          float(heap), t)
    d = float(depth)
    return t[0] * d * d + t[1] * d + t[4], t[2] * d * d + t[3] * d + t[5], beta


@njit(cache=True)
def step_coefficients(c, surface, tip, psi, heap, out):
    """
    Fill a step's coefficients out (C_*) for a tip (3, m) and the surface above it (m).

    psi = theta_2 + theta_3 + theta_4: the bucket's x4, pivot to teeth, is (cos psi, sin
    psi) in the arm's plane (eq. 16).  The teeth cut along x4's horizontal part, and the
    blade runs back from them to the pivot: its rake is atan2(-sin psi, |cos psi|),
    clipped to the range the wedge is valid over (a bucket whose teeth point up cuts as
    at the lowest).  Taken from the bucket's pose alone, not from the way the tip moves,
    so that a tip jittering back and forth meets the same resistance both ways.
    heap: the height (m) at the blade of the soil pushed ahead (:func:`surcharge_load`).
    """
    out[C_K], out[C_B], out[C_TRAVEL], out[C_RELEASE] = c[S_K], c[S_B], c[S_TRAVEL], c[S_RELEASE]
    out[C_SURFACE] = surface
    d = surface - tip[2]
    out[C_ON] = 1.0 if d > 0.0 else 0.0
    if d <= 0.0:
        return
    rho = math.atan2(-math.sin(psi), abs(math.cos(psi)))
    rho = min(max(rho, c[S_RHO_MIN]), c[S_RHO_MAX])
    t = np.empty(6)
    _cutting_terms(c, rho, d, heap, t)
    out[C_H2], out[C_H1], out[C_V2], out[C_V1] = t[0], t[1], t[2], t[3]
    # The surcharge's share, folded into the linear term at this depth: exact at the
    # step's start, where it is taken.
    out[C_H1] += t[4] / d
    out[C_V1] += t[5] / d


@njit(cache=True)
def soil_force_into(sc, tip, v, z, out, dz):
    """
    Put the soil's force on the tip (N, base frame) into out (3,); return whether in the soil.

    sc: the step's coefficients (:func:`step_coefficients`); tip (m), v (m/s) at this
    stage; z (3,) the soil's deflection (m), a state of the simulator, whose rate goes
    into dz (3,).  The soil takes the blade's push elastically until it fails:

        dz_h/dt = v_h - (|v_h| + v_up) z_h / travel,    F_h = -H(d) z_h / travel,

    (Dahl's friction model in two dimensions): |z_h| never passes the failure travel, the
    force grows over that travel to the wedge's H and holds there while the blade cuts,
    and a stalled blade is held by the soil instead of being let go (a resistance that
    needs motion would let the arm chatter against it); a blade lifted out of its cut
    leaves the wedge over the same travel.  The wedge's vertical force is mobilised as
    the horizontal one, |z_h| / travel of it.

    The bearing, k d at most (what holds a bucket pressed into the ground), is taken up
    by pushing in and given back as the blade moves on or up:

        dz_3/dt = v_down - (v_down + v_up + |v_h|) z_3 / travel,    F_z = k d z_3 / travel,

    so a bucket pressed down is held, and one dragging level at depth is not pushed up
    the whole way (a spring on the depth would have the boom spend its relief pressure
    holding the bucket down through the drag).  Out of the soil z relaxes to 0 over
    release_time.
    """
    out[0] = out[1] = out[2] = 0.0
    d = sc[C_SURFACE] - tip[2] if sc[C_ON] != 0.0 else 0.0
    if d <= 0.0:
        for i in range(3):
            dz[i] = -z[i] / sc[C_RELEASE]
        return False
    travel = sc[C_TRAVEL]
    speed = math.hypot(v[0], v[1])
    down, up = max(-v[2], 0.0), max(v[2], 0.0)
    dz[0] = v[0] - (speed + up) * z[0] / travel
    dz[1] = v[1] - (speed + up) * z[1] / travel
    dz[2] = down - (down + up + speed) * z[2] / travel
    H = (sc[C_H2] * d + sc[C_H1]) * d / travel
    V = (sc[C_V2] * d + sc[C_V1]) * d * math.hypot(z[0], z[1]) / travel
    out[0], out[1] = -H * z[0], -H * z[1]
    out[2] = -V + sc[C_K] * d * z[2] / travel + sc[C_B] * down
    return True


def soil_force(constants, surface, tip, tip_velocity, psi, deflection=(0.0, 0.0, 0.0),
               heap=0.0):
    """
    Force of the soil on the bucket tip (N, base frame) under a flat surface (m).

    deflection: the soil's (3,) m of :func:`soil_force_into`; ValueError if not 3 values.
    heap: the height (m) at the blade of the soil pushed ahead.
    """
    tip, v = np.asarray(tip, dtype=float), np.asarray(tip_velocity, dtype=float)
    z = np.asarray(deflection, dtype=float)
    if z.shape != (3,):  # the compiled kernel would read past a shorter one
        raise ValueError(f'deflection {z.tolist()}: (horizontal x, y, bearing), 3 values')
    sc, out, dz = np.zeros(C_SIZE), np.zeros(3), np.zeros(3)
    step_coefficients(np.asarray(constants, dtype=float), float(surface), tip, float(psi),
                      float(heap), sc)
    soil_force_into(sc, tip, v, z, out, dz)
    return out
