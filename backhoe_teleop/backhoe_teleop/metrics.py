"""
A teleoperation session's figures, from time series.

What ``backhoe_bag metrics``, ``make demo`` and the closed-loop tests report.  ROS-free.

Each series is (times (n,) s, values (n, 3)) on one clock.  Units SI: m, s, N, J.
"""
from __future__ import annotations

import math

import numpy as np

from .force import compression_force, soil_from_rendered, soil_on_stylus

IN_SOIL = 1.0  # N: a soil force on the bucket above this and the bucket is in the soil
# The cut along a design grade: where the tip came within CUT_BAND (m) of it, in bins of
# CUT_BIN (m) of reach (grade_figures).
CUT_BAND, CUT_BIN = 0.03, 0.05
# What the stylus renders besides the soil (felt_figures): its content above FELT_BAND
# (Hz), where a shake of the machine shows and a cut's seconds-long push does not, over
# the session and over its worst FELT_WINDOW (s).
FELT_BAND, FELT_WINDOW = 3.0, 2.0


def soil_contact(soil_forces) -> np.ndarray:
    """Whether the bucket is in the soil, from the soil's force on it ((n, 3), N)."""
    return np.linalg.norm(np.asarray(soil_forces, dtype=float), axis=1) > IN_SOIL


def _at(times, t_series, values):
    """Values of a series at the given times: the latest sample at or before each."""
    idx = np.clip(np.searchsorted(t_series, times, side='right') - 1, 0, len(t_series) - 1)
    return np.asarray(values)[idx]


def waypoint_misses(tips, waypoints) -> dict:
    """
    Return {name: how close (m) the tips came to it} of waypoints (name, tip), in order.

    tips: (n, 3) m in time order.  The waypoints are visited in their order: each miss
    is the distance at its own time, the times in order and chosen to make the misses'
    sum least, so that a bucket that never swung back is not credited with the swing
    back's point for having passed it on the way out.
    """
    tips = np.asarray(tips, dtype=float).reshape(-1, 3)
    if not waypoints or not len(tips):
        return {}
    D = np.stack([np.linalg.norm(tips - np.asarray(p, dtype=float), axis=1)
                  for _, p in waypoints])
    index = np.arange(len(tips))
    cost, back = D[0], []
    for d in D[1:]:  # cost[i]: the least sum with this waypoint at time i
        best = np.minimum.accumulate(cost)
        back.append(np.maximum.accumulate(np.where(cost == best, index, 0)))
        cost = d + best
    i = [int(np.argmin(cost))]
    for b in reversed(back):
        i.append(int(b[i[-1]]))
    return {name: float(D[k, j]) for k, ((name, _), j) in enumerate(zip(waypoints, i[::-1]))}


def grade_figures(tips, grade) -> dict:
    """
    Return the cut's floor against a design grade: over-dig, under-dig, the cut's length.

    tips: (n, 3) m, the bucket tip's path; grade: a
    :class:`backhoe_kinematics.grade.DesignGrade`.  over_dig_m: the most the tip went
    below the grade anywhere (0: never).  The cut along the grade is the reaches where
    the tip came within CUT_BAND of it (from the swing axis), in CUT_BIN-long bins; each
    bin's floor is the lowest the tip went there, and under_dig_m the most a floor stayed
    above the grade over the cut's length, cut_length_m (None, None: it never came near).
    """
    tips = np.asarray(tips, dtype=float).reshape(-1, 3)
    reach = np.hypot(tips[:, 0], tips[:, 1])
    above = tips[:, 2] - grade.height_at(reach)
    out = {'over_dig_m': float(max(-above.min(), 0.0)) if len(tips) else None,
           'under_dig_m': None, 'cut_length_m': None}
    near = np.abs(above) <= CUT_BAND
    if near.any():
        lo, hi = reach[near].min(), reach[near].max()
        edges = np.arange(lo, hi + CUT_BIN, CUT_BIN)
        inside = (reach >= lo) & (reach <= hi)
        bins = np.digitize(reach[inside], edges)
        floors = [above[inside][bins == b].min() for b in np.unique(bins)]
        out.update(under_dig_m=float(max(max(floors), 0.0)), cut_length_m=float(hi - lo))
    return out


def _high_passed(x, dt: float, band: float) -> np.ndarray:
    """Return x ((n, k), sampled every dt s) less its content below band (Hz), zero phase."""
    n = len(x)
    X = np.fft.rfft(np.concatenate([x, x[::-1]]), axis=0)  # mirrored: no jump at the ends
    X[np.fft.rfftfreq(2 * n, dt) < band] = 0.0
    return np.fft.irfft(X, 2 * n, axis=0)[:n]


def felt_figures(params, force, soil, tip, rendered=None) -> dict:
    """
    Return what the stylus gave besides the soil and the machine's limits, and its error.

    params: the session's TeleopParams; force: (times, (n, 3) N) on the stylus; soil:
    (times, (n, 3) N) the simulator's soil force on the bucket, base frame; tip: (times,
    (n, 3) m), whose azimuth is the swing; rendered: (times, (n, 3) N), the force's soil
    part (the teleop's estimate of the soil through the map).  felt_not_soil_rms_n: the
    RMS above FELT_BAND of the stylus force less the soil's force through the map
    (soil_on_stylus), on a uniform grid at the force's median period;
    felt_not_soil_max_n: the same over the worst FELT_WINDOW.  soil_force_error_share: over
    the in-soil samples, the RMS of |the soil force that the rendered force stands for
    (soil_from_rendered) - the soil's|, over the working load (full_scale): the
    endpoint-force figure of Parker, Salcudean & Lawrence 1993 (IEEE ICRA, a teleoperated
    log loader).  None where a series is missing.
    """
    out = dict.fromkeys(('felt_not_soil_rms_n', 'felt_not_soil_max_n',
                         'soil_force_error_share'))
    if any(x is None or len(x[0]) < 2 for x in (force, soil, tip)):
        return out
    t, F = np.asarray(force[0], dtype=float), np.asarray(force[1], dtype=float)
    on_bucket, at = _at(t, *soil), _at(t, *tip)
    Fc = compression_force(params)
    expected = np.array([soil_on_stylus(params, Fc, math.atan2(p[1], p[0]), -f)
                         for f, p in zip(on_bucket, at)])
    dt = float(np.median(np.diff(t)))
    if dt > 0 and t[-1] - t[0] > 1.0 / FELT_BAND:
        grid = np.arange(t[0], t[-1], dt)
        rest = np.column_stack([np.interp(grid, t, (F - expected)[:, i]) for i in range(3)])
        power = np.sum(_high_passed(rest, dt, FELT_BAND) ** 2, axis=1)
        w = max(min(int(round(FELT_WINDOW / dt)), len(power)), 1)
        windows = np.convolve(power, np.ones(w) / w, mode='valid')
        out.update(felt_not_soil_rms_n=float(np.sqrt(power.mean())),
                   felt_not_soil_max_n=float(np.sqrt(windows.max())))
    if rendered is None or not len(rendered[0]):
        return out
    t_r = np.asarray(rendered[0], dtype=float)
    on_bucket = _at(t_r, *soil)
    inside = soil_contact(on_bucket)
    if inside.any():
        stands_for = np.array([soil_from_rendered(params, f, Fc) for f in
                               np.linalg.norm(np.asarray(rendered[1])[inside], axis=1)])
        err = stands_for - np.linalg.norm(on_bucket[inside], axis=1)
        out['soil_force_error_share'] = float(np.sqrt(np.mean(err ** 2)) / params.full_scale)
    return out


def session_metrics(tip, target, force, max_force: float, in_soil=None,
                    energy=None, load=None, intent=None, waypoints=None, grade=None) -> dict:
    """
    Return the session's figures (a JSON-ready dict; None where a series is missing).

    tip: the machine's bucket tip; target: the teleop's target tip; force: the wrench
    fed back to the stylus (N); in_soil: (times, bools), the bucket in the soil
    (soil_contact); energy: (times, J) of the passivity observer; load: (times, (n, 2)) of
    the simulator's bucket, the volume dumped (m^3) and the dumps so far; intent: the
    operator's intended tip (haptic_player's), against which the tip is put as against
    the target; waypoints: (name, tip (3,) m) of the cycle played, how close the tip came
    to each in their order (waypoint_misses) and the largest of those.  The tip is compared
    with the target at each target's time (the latest tip at or before it).  The cycle
    time is the span of the targets (the deadman held and the teleop driving).  The
    share at the device limit counts the force samples within 0.1 % of max_force, over
    all and over those in the soil.  Soil moved: what the bucket poured out over the
    session, per dump (a cycle) and per hour of the load's time span.  With a design
    grade (a DesignGrade): the cut's floor against it (:func:`grade_figures`).
    """
    out = {'tip_target_rms_m': None, 'tip_target_max_m': None, 'cycle_time_s': None,
           'force_peak_n': None, 'force_mean_n': None, 'force_at_limit_share': None,
           'force_at_limit_share_in_soil': None, 'in_soil_share': None,
           'passivity_energy_min_j': None, 'targets': 0, 'soil_moved_m3': None,
           'soil_moved_per_cycle_m3': None, 'soil_moved_per_hour_m3': None, 'dumps': 0,
           'tip_intent_rms_m': None, 'tip_intent_max_m': None, 'waypoint_miss_m': None,
           'waypoint_miss_max_m': None, 'over_dig_m': None, 'under_dig_m': None,
           'cut_length_m': None}
    if tip is not None and grade is not None and len(tip[0]):
        out.update(grade_figures(tip[1], grade))
    if tip is not None and target is not None and len(tip[0]) and len(target[0]):
        t_g, g = target
        err = np.linalg.norm(_at(t_g, *tip) - np.asarray(g), axis=1)
        out.update(tip_target_rms_m=float(np.sqrt(np.mean(err ** 2))),
                   tip_target_max_m=float(err.max()), targets=int(len(t_g)),
                   cycle_time_s=float(t_g[-1] - t_g[0]))
    if tip is not None and intent is not None and len(tip[0]) and len(intent[0]):
        t_i, g = intent
        err = np.linalg.norm(_at(t_i, *tip) - np.asarray(g), axis=1)
        out.update(tip_intent_rms_m=float(np.sqrt(np.mean(err ** 2))),
                   tip_intent_max_m=float(err.max()))
    if tip is not None and waypoints and len(tip[0]):
        misses = waypoint_misses(tip[1], waypoints)
        out.update(waypoint_miss_m=misses, waypoint_miss_max_m=max(misses.values()))
    if force is not None and len(force[0]):
        t_f, f = force
        mag = np.linalg.norm(np.asarray(f), axis=1)
        at_limit = mag >= max_force * (1.0 - 1e-3)
        out.update(force_peak_n=float(mag.max()), force_mean_n=float(mag.mean()),
                   force_at_limit_share=float(at_limit.mean()))
        if in_soil is not None and len(in_soil[0]):
            soil = _at(t_f, in_soil[0], np.asarray(in_soil[1], dtype=bool))
            out['in_soil_share'] = float(soil.mean())
            if soil.any():
                out['force_at_limit_share_in_soil'] = float(at_limit[soil].mean())
    if energy is not None and len(energy[0]):
        out['passivity_energy_min_j'] = float(np.min(energy[1]))
    if load is not None and len(load[0]) > 1:
        t_l, (dumped, dumps) = load[0], np.asarray(load[1], dtype=float).T
        moved, n = float(dumped[-1] - dumped[0]), int(round(dumps[-1] - dumps[0]))
        span = float(t_l[-1] - t_l[0])
        out.update(soil_moved_m3=moved, dumps=n,
                   soil_moved_per_cycle_m3=moved / n if n else None,
                   soil_moved_per_hour_m3=moved / span * 3600.0 if span > 0 else None)
    return out


def r_squared(observed, predicted) -> float:
    """Coefficient of determination of observed against predicted (1: a perfect fit)."""
    o, p = np.asarray(observed, dtype=float), np.asarray(predicted, dtype=float)
    spread = float(np.sum((p - p.mean()) ** 2))
    return 1.0 - float(np.sum((o - p) ** 2)) / spread if spread > 0 else math.nan


def step_figures(t, x, moved: float = 0.002, window: float = 0.2) -> dict:
    """
    Return how the stylus settled after a step of the intent (hand.StepIntent).

    t (n,) s, increasing; x (n, 3) m, the stylus' positions then.  Its wobble is the RMS
    (m) of its motion about its running mean over window (s), resampled at 1 kHz first
    (across processes the poses come unevenly): what is left once a hand holds still, a
    step settled, a sustained oscillation not.  From when the stylus first came ``moved``
    (m) off its first position: the wobble over the first 2 s, from 2 to 5 s, and from
    5 s to 0.2 s before the end (where the running mean is whole), and the range (m, the
    largest of the axes') over that last window.
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    off = np.linalg.norm(x - x[0], axis=1) > moved
    if not off.any():
        raise ValueError(f'the stylus never came {moved * 1e3:g} mm off its start: no step')
    at = float(t[np.argmax(off)])
    end = float(t[-1]) - 0.2
    if end < at + 5.5:
        raise ValueError(f'{end - at:.1f} s after the step: at least 5.5 s are needed')
    grid = np.arange(t[0], t[-1], 1e-3)
    xs = np.column_stack([np.interp(grid, t, x[:, i]) for i in range(3)])
    w = max(1, round(window / 1e-3))
    mean = np.column_stack([np.convolve(xs[:, i], np.ones(w) / w, mode='same')
                            for i in range(3)])
    power = np.sum((xs - mean) ** 2, axis=1)

    def wobble(t0, t1):
        return float(np.sqrt(np.mean(power[(grid >= t0) & (grid < t1)])))

    late = (t >= at + 5.0) & (t < end)
    return {'step_at_s': at,
            'wobble_settling_m': wobble(at, at + 2.0),
            'wobble_middle_m': wobble(at + 2.0, at + 5.0),
            'wobble_late_m': wobble(at + 5.0, end),
            'range_late_m': float(np.ptp(x[late], axis=0).max())}


def link_figures(sent, received) -> dict:
    """
    Return one direction of a link's figures: its one-way delay (s) and the share lost.

    sent, received: (stamps, times) of the messages on the two sides, each stamp one
    message's (the link never changes one), times when each side had it, on one clock.
    The delay of each message received is its time there less its time sent.
    """
    s_stamp, s_time = (np.asarray(a, dtype=float) for a in sent)
    r_stamp, r_time = (np.asarray(a, dtype=float) for a in received)
    d = np.zeros(0)
    if len(s_stamp) and len(r_stamp):
        order = np.argsort(s_stamp, kind='stable')
        keys = s_stamp[order]
        i = np.clip(np.searchsorted(keys, r_stamp), 0, len(keys) - 1)
        found = keys[i] == r_stamp
        d = r_time[found] - s_time[order][i[found]]
    if not len(d):  # nothing came through (1: all lost), or nothing was sent (None)
        return {'delay_median_s': None, 'delay_p99_s': None, 'delay_max_s': None,
                'lost_share': 1.0 if len(s_stamp) else None}
    return {'delay_median_s': float(np.median(d)), 'delay_p99_s': float(np.percentile(d, 99)),
            'delay_max_s': float(d.max()), 'lost_share': float(1.0 - len(d) / len(s_stamp))}


def cadence(times, start=None, end=None) -> dict:
    """
    Return how regularly a stream came: its rate and the gaps between its messages.

    times: when each message came (s, one clock), those within [start, end] counted
    (None: all).  rate_hz: messages a second; gap_p99_s, gap_max_s: the 99th percentile
    and the longest time between two in a row (a stall of the stream is its longest).
    None where fewer than two came.
    """
    t = np.sort(np.asarray(times, dtype=float))
    if start is not None and end is not None:
        t = t[(t >= start) & (t <= end)]
    if len(t) < 2 or t[-1] <= t[0]:
        return dict.fromkeys(('rate_hz', 'gap_p99_s', 'gap_max_s'))
    gaps = np.diff(t)
    return {'rate_hz': float((len(t) - 1) / (t[-1] - t[0])),
            'gap_p99_s': float(np.percentile(gaps, 99)), 'gap_max_s': float(gaps.max())}


def format_metrics(m: dict) -> str:
    """Return the figures as text, one per line, in mm, s, N and J."""
    def mm(v):
        return 'n/a' if v is None else f'{v * 1e3:.0f} mm'

    def num(v, unit, fmt='.2f'):
        return 'n/a' if v is None else f'{v:{fmt}} {unit}'

    def litres(v):
        return 'n/a' if v is None else f'{v * 1e3:.1f} L'

    def pct(v):
        return 'n/a' if v is None else f'{v * 100:.1f} %'

    def ms(v):
        return 'n/a' if v is None else f'{v * 1e3:.1f} ms'

    lines = [
        f"tip vs target: RMS {mm(m['tip_target_rms_m'])}, max {mm(m['tip_target_max_m'])} "
        f"({m['targets']} targets)",
        f"tip vs the operator's intent: RMS {mm(m['tip_intent_rms_m'])}, "
        f"max {mm(m['tip_intent_max_m'])}",
        f"cycle time: {num(m['cycle_time_s'], 's', '.1f')}",
        f"waypoints: the tip came within {mm(m['waypoint_miss_max_m'])} of each"
        + ('' if not m['waypoint_miss_m'] else ' (' + ', '.join(
            f'{k} {v * 1e3:.0f}' for k, v in m['waypoint_miss_m'].items()) + ' mm)'),
        f"force fed back: peak {num(m['force_peak_n'], 'N')}, mean {num(m['force_mean_n'], 'N')}",
        f"at the device limit: {pct(m['force_at_limit_share'])} of all samples, "
        f"{pct(m['force_at_limit_share_in_soil'])} of those in the soil "
        f"(in the soil {pct(m['in_soil_share'])})",
        f"passivity observer minimum: {num(m['passivity_energy_min_j'], 'J', '.4f')}",
        f"soil moved: {litres(m['soil_moved_m3'])} in {m['dumps']} dump(s), "
        f"{litres(m['soil_moved_per_cycle_m3'])} per cycle, "
        f"{num(m['soil_moved_per_hour_m3'], 'm^3/h')}",
    ]
    if m.get('felt_not_soil_rms_n') is not None:
        lines.append(
            f'felt besides the soil above {FELT_BAND:g} Hz: RMS '
            f"{num(m['felt_not_soil_rms_n'], 'N', '.3f')}, "
            f"{num(m['felt_not_soil_max_n'], 'N', '.3f')} over the worst {FELT_WINDOW:g} s; "
            f"soil force error RMS {pct(m['soil_force_error_share'])} of the working load")
    if m.get('over_dig_m') is not None:
        lines.append(
            f"design grade: over-dig {mm(m['over_dig_m'])} at most, under-dig "
            f"{mm(m['under_dig_m'])} at most over the cut's {mm(m['cut_length_m'])}")
    lines += [f"link {way}: one way median {ms(f['delay_median_s'])}, p99 "
              f"{ms(f['delay_p99_s'])}, max {ms(f['delay_max_s'])}; lost {pct(f['lost_share'])}"
              for way, f in m.get('link', {}).items()]
    lines += [f"while driving, {topic}: {num(f['rate_hz'], 'Hz', '.0f')}, gaps p99 "
              f"{ms(f['gap_p99_s'])}, max {ms(f['gap_max_s'])}"
              for topic, f in m.get('loop', {}).items()]
    return '\n'.join(lines)
