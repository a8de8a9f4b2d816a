"""
A rule-based operator on the levers: the study's stand-in for a person with a gamepad.

ROS-free.  It walks the cycle's waypoints in order, and for each it moves one or two
levers at a time toward the waypoint's joints, as a person on valve levers does:

- the waypoint's joints are the reverse kinematics of its tip and bucket angle (eqs.
  17-25); each function's way to go is its joint's (swing, rad) or its cylinder's
  (boom, stick, bucket, m) error, in seconds at the lever's full rate;
- every DECIDE s it picks the function with the most time to go, and the second one
  too when that has at least half as much (two hands, two levers);
- each picked lever is pushed by the error over EASE s of its full rate (full stick far
  away, easing off near), at least past the dead band; the others are let go;
- the waypoint is reached when every function is within its tolerance (TOLERANCE), or
  given up when no function came STALL_PROGRESS nearer in STALL s (a bucket held in the
  soil); then the next one.

It sees the machine as the caller says (its joints and lengths), and drives the pad's
axes through a lever pattern, so the pattern is its own round trip: it pushes functions,
not sticks, and every pattern gives it the same machine.
"""
from __future__ import annotations

import math

import backhoe_kinematics as bk
import numpy as np

from .levers import CYLINDER, cylinder_senses

DECIDE = 0.25  # s between two choices of levers (a person's reaction time, estimate)
EASE = 0.4  # s: a lever is pushed by the error over this much of its full rate (estimate)
TOLERANCE = (0.03, 0.01, 0.01, 0.01)  # swing rad; boom, stick, bucket cylinder m
STALL, STALL_PROGRESS = 1.5, 0.005  # s; and m (rad for the swing) of progress that counts
N_AXES = 8  # a pad's axes (joy_linux's Xbox layout: two sticks, triggers, the pad)


class LeverOperator:
    """Step it with what it sees; it returns the pad's axes."""

    def __init__(self, geom, teleop_params, pattern, cycle):
        self.geom, self.pattern = geom, pattern
        self.full = np.asarray(teleop_params.lever_rate, dtype=float)
        self.dead_band = teleop_params.lever_dead_band
        self.senses = cylinder_senses(geom)
        self.goals = []  # per waypoint: (swing rad, boom, stick, bucket cylinder m)
        for w in cycle.waypoints:
            tip = cycle.tip(np.array([w.r, w.z, w.phi, w.swing]))
            theta = bk.reverse_kinematics(geom, tip, w.phi)
            y = bk.joints_to_cylinders(geom, theta)
            self.goals.append(np.array([theta[0], *y[list(CYLINDER)]]))
        self.index = 0  # the waypoint approached
        self.picked = ()  # the functions' indices whose levers are pushed
        self.next_choice = 0.0
        self.best = None  # (time, |errors|) of the last progress

    @property
    def done(self) -> bool:
        return self.index >= len(self.goals)

    def restart(self) -> None:
        """Walk the waypoints again from the first (the next cycle)."""
        self.index, self.picked, self.best = 0, (), None

    def step(self, t: float, theta, y) -> list:
        """
        Return the pad's axes at t (s), seeing the machine's joints (rad) and lengths (m).

        All zero when done.
        """
        axes = [0.0] * N_AXES
        if self.done:
            return axes
        now = np.array([theta[0], *np.asarray(y)[list(CYLINDER)]])
        error = self.goals[self.index] - now
        if np.all(np.abs(error) <= TOLERANCE) or self._stalled(t, np.abs(error)):
            self.index += 1
            self.picked, self.best, self.next_choice = (), None, t
            if self.done:
                return axes
            error = self.goals[self.index] - now
        to_go = np.abs(error) / self.full
        to_go[np.abs(error) <= TOLERANCE] = 0.0
        if t >= self.next_choice:
            order = np.argsort(-to_go)
            first, second = int(order[0]), int(order[1])
            self.picked = (first,) + ((second,) if to_go[second] >= 0.5 * to_go[first] > 0 else ())
            self.next_choice = t + DECIDE
        for f in self.picked:
            if to_go[f] == 0.0:
                continue
            # The function's own way: the swing's is its joint's; a cylinder's is its
            # sense (the cylinder runs sense times the function's way).
            way = error[f] if f == 0 else error[f] * self.senses[f - 1]
            push = min(abs(way) / (self.full[f] * EASE), 1.0)
            push = max(push, self.dead_band + 0.1)
            axes[self.pattern.axis[f]] = math.copysign(push, way) * self.pattern.sense[f]
        return axes

    def _stalled(self, t: float, err) -> bool:
        """Whether no function came nearer its goal by STALL_PROGRESS of it in STALL s."""
        if self.best is None or np.any(err < self.best[1] - STALL_PROGRESS):
            self.best = (t, err.copy())
            return False
        return t - self.best[0] > STALL
