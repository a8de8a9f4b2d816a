"""
The report's desired digging trajectory: a digging cycle in the machine's space.

Waypoints of the bucket tip (horizontal distance r from the swing axis and height z,
m, base frame), bucket angle phi (eq. 16, rad) and swing theta_1 (rad), joined by
minimum-jerk blends so that velocity and acceleration are zero at every waypoint.
The default cycle is laid out for the JD 47 (ground 14 in = 0.3556 m below the boom
pivot); ``scale`` stretches it in r and z for a bigger machine.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class Waypoint:
    name: str
    r: float  # m
    z: float  # m
    phi: float  # rad
    swing: float  # rad
    duration: float  # s, from the previous waypoint


_D = math.radians
# Laid out so that the JD 47 can follow it under teleop (test_trajectory): every pose is
# inside the strokes less the teleop's margins (backhoe_teleop's touch_jd47.yaml), and
# each segment asks at most 0.85 of a cylinder's teleop speed limit at its peak.
DIGGING_CYCLE = (
    Waypoint('ready', 1.8, 0.0, _D(30), 0.0, 0.0),
    Waypoint('reach out', 2.6, -0.2, _D(150), 0.0, 5.5),
    Waypoint('plunge', 2.5, -0.9, _D(120), 0.0, 2.0),
    Waypoint('drag', 1.6, -1.0, _D(60), 0.0, 3.0),
    Waypoint('curl', 1.3, -0.7, _D(-20), 0.0, 2.5),
    Waypoint('lift', 1.6, 0.0, _D(10), 0.0, 3.2),
    Waypoint('swing', 1.6, 0.0, _D(10), _D(60), 1.5),
    Waypoint('dump', 2.2, 0.0, _D(100), _D(60), 2.2),
    Waypoint('swing back', 2.2, 0.0, _D(100), 0.0, 1.5),
    Waypoint('return', 1.8, 0.0, _D(30), 0.0, 2.0),
)


def _min_jerk(s):
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def _min_jerk_rate(s):
    return 30.0 * s * s * (1.0 - s) ** 2


class Trajectory:
    """Tip position, bucket angle and their rates as functions of time (s)."""

    def __init__(self, waypoints=DIGGING_CYCLE, scale: float = 1.0):
        self.waypoints = tuple(waypoints)
        self.times = np.cumsum([w.duration for w in self.waypoints])
        self._ends = self.times.tolist()
        self._q = np.array([[w.r * scale, w.z * scale, w.phi, w.swing] for w in self.waypoints])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def phase(self, t: float) -> str:
        """Name of the waypoint being approached at time t."""
        k = int(np.searchsorted(self.times, t, side='right'))
        return self.waypoints[min(k, len(self.waypoints) - 1)].name

    def rzps(self, t):
        """
        Return (q, q_dot) at times t: q (…, 4) = (r m, z m, phi rad, swing rad), and rates.

        The cycle in the machine's own coordinates (reach from the swing axis, height,
        bucket angle of eq. 16, swing theta_1), per s.
        """
        last = len(self.times) - 1
        if isinstance(t, float):  # one time (the player's operator, at 1 kHz): no arrays
            t = min(max(t, 0.0), self.duration)
            k = min(max(bisect.bisect_right(self._ends, t), 1), last)
        else:
            t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
            k = np.clip(np.searchsorted(self.times, t, side='right'), 1, last)
        t0, t1 = self.times[k - 1], self.times[k]
        s = (t - t0) / (t1 - t0)
        q0, q1 = self._q[k - 1], self._q[k]
        dq = q1 - q0
        q = q0 + np.asarray(_min_jerk(s))[..., None] * dq
        qd = np.asarray(_min_jerk_rate(s) / (t1 - t0))[..., None] * dq
        return q, qd

    def sample(self, t):
        """(tip position (…, 3) m, phi (…) rad, tip velocity (…, 3) m/s) at times t."""
        q, qd = self.rzps(t)
        r, z, phi, sw = (q[..., i] for i in range(4))
        rd, zd, _, swd = (qd[..., i] for i in range(4))
        c, s = np.cos(sw), np.sin(sw)
        v = np.stack([rd * c - r * s * swd, rd * s + r * c * swd, zd], axis=-1)
        return self.tip(q), phi, v

    @staticmethod
    def tip(q):
        """Return the tip position (…, 3) m of q (…, 4) = (r, z, phi, swing) of :meth:`rzps`."""
        r, z, sw = q[..., 0], q[..., 1], q[..., 3]
        return np.stack([r * np.cos(sw), r * np.sin(sw), z], axis=-1)

    def waypoint_tips(self) -> list:
        """Return (name, bucket tip position (3,) m) of each waypoint, scaled as sampled."""
        return list(zip((w.name for w in self.waypoints), self.sample(self.times)[0]))


def digging_cycle(scale: float = 1.0) -> Trajectory:
    """
    Return the default digging cycle, ``scale`` times the JD 47's size.

    Reach out, plunge, drag, curl, lift, swing, dump, swing back, return.
    """
    return Trajectory(DIGGING_CYCLE, scale)
