"""
The limits on the cylinders' setpoints: what the machine can do, in every mode.

ROS-free.  Lengths in m, rates in m/s, per cylinder (the report's order: two swing,
boom, stick, bucket).
"""
from __future__ import annotations

import math

import numpy as np


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class SetpointLimits:
    """A machine's limits on its setpoints: strokes less margins, speeds, accelerations, pump."""

    def __init__(self, cylinders, params):
        """cylinders: the geometry's; params: TeleopParams (its setpoints' part)."""
        lo = cylinders.min_length + params.stroke_margin
        hi = cylinders.max_length - params.stroke_margin
        # Plain floats: this runs once a pose (1 kHz).
        self.y_range = (lo.tolist(), hi.tolist())
        self.a_limit = params.acceleration_limit.tolist()
        self.v_limit = params.speed_limit.tolist()
        self.areas = (cylinders.area_head.tolist(), cylinders.area_rod.tolist())
        self.together = params.rate_scaling == 'together'
        self.pump_flow = params.pump_flow

    def step(self, y0, v0, y_target, last_target, dt: float):
        """
        Return (setpoints, their rates) on the way from y0 to y_target in dt (s).

        Each setpoint closes on its target no faster than lets it stop there at its
        acceleration limit, relative to the target's own rate since last_target (the target
        of the step before; None: none) (v_rel^2 <= 2 a d, d the way left; near the target
        only, so the rates' direction below is kept on the way): a setpoint that only rose
        at that limit would run past the target and back, and the machine, fed the
        setpoints' rates, would swing about a target the leash holds near it (the swing of a
        loaded machine in rate mode with the readings tens of milliseconds late, in
        lockstep.DEMO).  The rates the step asks are then scaled all together, so that no
        cylinder passes its speed limit and the cylinders' flows together (extending: head
        area, retracting: annulus) do not pass the pump's: the tip keeps its direction
        instead of each cylinder saturating on its own (rate_scaling 'each', kept to
        compare: each at its speed limit, the pump unheeded, no closing rule).  Then each is
        limited to what its cylinder can do -- acceleration, and a speed from which it can
        still stop before its margin (v^2 <= 2 a d), so that the rod is not driven into its
        end stop -- and never outside the strokes less the margin (a cylinder that starts in
        the margin is only let out of it).
        """
        y0s, yts = y0.tolist(), y_target.tolist()
        if dt <= 0:
            return y0.copy(), np.zeros(5)
        want = [(yt - y) / dt for yt, y in zip(yts, y0s)]
        if last_target is not None and self.together:
            want = self._closing(want, y0s, yts, last_target, dt)
        want, k = self._scaled(want)
        bounds = [(max(v - a * dt, -math.sqrt(2.0 * a * max(y - lo, 0.0))),
                   min(v + a * dt, math.sqrt(2.0 * a * max(hi - y, 0.0))))
                  for y, v, a, lo, hi in zip(y0s, v0.tolist(), self.a_limit, *self.y_range)]
        v = [_clip(k * vw, *b) for vw, b in zip(want, bounds)]
        if self.together:
            # The two swing cylinders move one joint: the one held back holds the other
            # back as much, or they push against each other through the swing.
            f = min((v[i] / (k * want[i]) for i in (0, 1) if abs(k * want[i]) > 1e-9),
                    default=1.0)
            if f < 1.0:
                for i in (0, 1):
                    v[i] = _clip(max(f, 0.0) * k * want[i], *bounds[i])
        y_out, v_out = [0.0] * 5, [0.0] * 5
        for i, (y, vi, lo, hi) in enumerate(zip(y0s, v, *self.y_range)):
            yn = _clip(y + vi * dt, min(lo, y), max(hi, y))
            y_out[i], v_out[i] = yn, (yn - y) / dt
        return np.array(y_out), np.array(v_out)

    def _closing(self, want, y0s, yts, last_target, dt):
        """Return the rates want, each slowed to stop at its target (v_rel^2 <= 2 a d)."""
        want = list(want)
        for i, (yt, y, a) in enumerate(zip(yts, y0s, self.a_limit)):
            v_t = (yt - last_target[i]) / dt  # the target's own rate
            rel, cap = want[i] - v_t, math.sqrt(2.0 * a * abs(yt - y))
            if rel * (yt - y) > 0 and abs(rel) > cap:
                want[i] = v_t + math.copysign(cap, rel)
        return want

    def _scaled(self, want):
        """
        Return (the rates want, the share of them every speed limit and the pump allow).

        'each' (not together): each rate clipped to its speed limit, and all of it.
        """
        if not self.together:
            return [_clip(v, -vmax, vmax) for v, vmax in zip(want, self.v_limit)], 1.0
        k, flow = 1.0, 0.0
        for v, vmax, a_head, a_rod in zip(want, self.v_limit, *self.areas):
            if abs(v) > vmax:
                k = min(k, vmax / abs(v))
            flow += (a_head if v > 0 else a_rod) * abs(v)
        if flow * k > self.pump_flow:
            k = self.pump_flow / flow
        return want, k
