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
  soil); then the next one;
- with a design grade, a waypoint's tip below it is taken on it, and when the tip is on
  the grade and held there (the teleop's floor stopping the levers that would take it
  under), the boom is feathered up, a lever just past its dead band, so that the stick
  and bucket go on along the grade, as a person lifts the boom to keep the cut moving.

It sees the machine as the caller says (its joints and lengths), and drives the pad's
axes through a lever pattern, so the pattern is its own round trip: it pushes functions,
not sticks, and every pattern gives it the same machine.
"""
from __future__ import annotations

import math

import backhoe_kinematics as bk
from backhoe_kinematics.grade import DesignGrade
import numpy as np

from .levers import CYLINDER, cylinder_senses

DECIDE = 0.25  # s between two choices of levers (a person's reaction time, estimate)
EASE = 0.4  # s: a lever is pushed by the error over this much of its full rate (estimate)
TOLERANCE = (0.03, 0.01, 0.01, 0.01)  # swing rad; boom, stick, bucket cylinder m
STALL, STALL_PROGRESS = 1.5, 0.005  # s; and m (rad for the swing) of progress that counts
# With a grade: the tip within GRADE_BAND (m) above it and moved less than CREEP (m) in
# DECIDE s is held on it (estimates; a person sees the bucket stop, not millimetres).
GRADE_BAND, CREEP = 0.02, 0.02
N_AXES = 8  # a pad's axes (joy_linux's Xbox layout: two sticks, triggers, the pad)


class LeverOperator:
    """Step it with what it sees; it returns the pad's axes."""

    def __init__(self, geom, teleop_params, pattern, cycle):
        self.geom, self.pattern = geom, pattern
        self.full = np.asarray(teleop_params.lever_rate, dtype=float)
        self.least = teleop_params.lever_dead_band + 0.1  # the least push that moves one
        self.senses = cylinder_senses(geom)
        p = teleop_params
        self.grade = (DesignGrade(p.grade_height, p.grade_slope) if p.grade_enabled
                      else None)
        self.on_grade = []  # per waypoint: whether its tip is on the grade
        self.goals = []  # per waypoint: (swing rad, boom, stick, bucket cylinder m)
        for w in cycle.waypoints:
            z = w.z
            if self.grade is not None:
                floor = float(self.grade.height_at(w.r))
                self.on_grade.append(z <= floor)
                z = max(z, floor)
            tip = cycle.tip(np.array([w.r, z, w.phi, w.swing]))
            theta = bk.reverse_kinematics(geom, tip, w.phi)
            y = bk.joints_to_cylinders(geom, theta)
            self.goals.append(np.array([theta[0], *y[list(CYLINDER)]]))
        self.index = 0  # the waypoint approached
        self.picked = ()  # the functions' indices whose levers are pushed
        self.next_choice = 0.0
        self.best = None  # (time, |errors|) of the last progress
        self.feather = False  # the boom feathered up (_held_on_the_grade)
        self.last_tip = None  # (reach, height) m at the last choice, on a grade

    @property
    def done(self) -> bool:
        return self.index >= len(self.goals)

    def restart(self) -> None:
        """Walk the waypoints again from the first (the next cycle)."""
        self.index, self.picked, self.best = 0, (), None
        self.feather, self.last_tip = False, None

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
            self.feather = self._held_on_the_grade(theta)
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
            push = max(push, self.least)
            axes[self.pattern.axis[f]] = math.copysign(push, way) * self.pattern.sense[f]
        if 1 not in self.picked and self.feather:
            # A feathered boom up (function 1): the levers the grade holds move on along it.
            axes[self.pattern.axis[1]] = self.least * self.pattern.sense[1]
        return axes

    def _held_on_the_grade(self, theta) -> bool:
        """
        Whether to feather the boom up: the waypoint on the grade, the tip near it and held.

        Held: it moved less than CREEP since the last choice; once feathering, on while
        the tip stays within GRADE_BAND of the grade (eqs. 1-16 for the tip).
        """
        if self.grade is None or not self.on_grade[self.index]:
            self.last_tip = None
            return False
        tip, _ = bk.forward_kinematics(self.geom, theta)
        reach = math.hypot(tip[0], tip[1])
        near = tip[2] - float(self.grade.height_at(reach)) < GRADE_BAND
        last, self.last_tip = self.last_tip, np.array([reach, tip[2]])
        if not near:
            return False
        if self.feather:
            return True
        return last is not None and np.hypot(*(self.last_tip - last)) < CREEP

    def _stalled(self, t: float, err) -> bool:
        """Whether no function came nearer its goal by STALL_PROGRESS of it in STALL s."""
        if self.best is None or np.any(err < self.best[1] - STALL_PROGRESS):
            self.best = (t, err.copy())
            return False
        return t - self.best[0] > STALL
