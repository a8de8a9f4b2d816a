"""
A design grade as a floor under the tip's target: no mode takes the tip below it.

ROS-free.  The grade is a plane over the reach (:class:`backhoe_kinematics.grade.
DesignGrade`): its height (m) at the swing axis in the base frame, rising by tan(slope)
per m of reach.  Targets are machine targets (mapping); lengths in m.
"""
from __future__ import annotations

from collections import deque
import math

import backhoe_kinematics as bk
import numpy as np

from .levers import CYLINDER

# Levers mode: a lever that lowers the tip onto a grade stops its target as if the
# setpoints braked at this share of their acceleration limits, so that they slow down
# over the last centimetres: an arm running down lags its setpoints, and runs on past
# setpoints that stop at the full limits by more than the centimetre of over-dig allowed
# (estimate, from full stick of boom down in lockstep: test_teleop_levers).
GRADE_BRAKE = 0.25
# 1/s: the grade's lift (GradeFloor.lift) grows by this much per second per metre the
# machine's predicted pose is below the grade (a bucket curling in the soil ahead of the
# boom) and runs down as far while it is above.  An estimate, from the report's cycle in
# lockstep with grades 0.5-0.95 m down: over-dig 4-9 mm at 10/s, up to 53 mm at 20/s
# and 21 mm at 3/s.
GRADE_GAIN = 10.0
# The target (levers: the lever targets' tip) comes down onto the grade at most this
# fast, m/s per m above it (1/GRADE_APPROACH_TIME) plus GRADE_APPROACH_SPEED, so that it
# lands in finite time.  A machine runs on past setpoints that come down (the valves'
# lag, a boom that the arm's weight drives faster than its feed-forward says): a second
# pass of the report's cycle, plunging into the cut the first left, over-dug 22-49 mm
# at grades 0.6-0.85 m down without it, 13-22 mm at 0.3 s, 4-9 mm at 0.6 s; the lever
# operator's second pass 33 mm without it, 7 mm with it (estimates, lockstep).
GRADE_APPROACH_TIME, GRADE_APPROACH_SPEED = 0.6, 0.02  # s, m/s
# s: a round trip longer than this is a clock's offset, not a link (the link's goals go
# to 400 ms): the lift (GradeFloor.lift) looks back no further.
MAX_ROUND_TRIP = 1.0
# m/s: through a link the lift (GradeFloor.lift) holds the target this much per second
# of round trip above the grade, for the tip's sag before a reading can show it: at a
# curl's onset the soil pulls the tip about 10 mm down in 120 ms, faster than a round
# trip lets the lift answer (estimate, lockstep: rate mode through 100 ms over-dug 13 mm
# without it, 4 mm with it; 7 mm at 0.05 m/s).  At most GRADE_MAX_STANDOFF (m): a
# clock's offset or an unstamped reading taken for a link costs no more of the cut than
# the over-dig allowed.
GRADE_SAG_SPEED, GRADE_MAX_STANDOFF = 0.08, 0.01


class GradeFloor:
    """The design grade under the tip's targets, and the lift that keeps the machine on it."""

    def __init__(self, geom, height: float, slope: float):
        """geom: the machine's geometry; height (m) at the swing axis; slope (rad)."""
        self.geom = geom
        # Plain floats for the 1 kHz path: (height m, rise per m of reach).
        self._floor, self._rise = float(height), math.tan(slope)
        self._lift = 0.0  # m: the integral lift (lift)
        self._lifts = deque()  # (s, m): the lift over the last round trip (lift)
        self._last = None  # m: the last target's height (approach)

    def reset(self) -> None:
        """Start the integral lift again (a new anchor)."""
        self._lift = 0.0
        self._lifts.clear()
        self._last = None

    def approach(self, target, lift: float, dt: float):
        """
        Return the target, its height coming down toward the grade + lift no faster than allowed.

        At most GRADE_APPROACH_SPEED + its height above the grade + lift over
        GRADE_APPROACH_TIME (m/s) below the last target's; rising, or with no last
        target, as it is.  Its swing, reach and bucket angle as they were.
        """
        h = float(target[1])
        if self._last is not None and h < self._last:
            room = max(-self.gap(float(target[2]), self._last, lift), 0.0)
            lowest = self._last - dt * (room / GRADE_APPROACH_TIME + GRADE_APPROACH_SPEED)
            if h < lowest:
                target = target.copy()
                target[1] = h = lowest
        self._last = h
        return target

    def gap(self, reach: float, height: float, lift: float = 0.0) -> float:
        """
        Return how far (m) a tip at reach and height (m) is below the grade + lift (< 0: above).

        The grade's height there is height + reach tan(slope).
        """
        return self._floor + lift + reach * self._rise - height

    def on(self, target, lift: float = 0.0):
        """
        Return (target, m it was below the grade): raised onto the design grade if below.

        The tip's height may not be below the grade (+ lift, m; :meth:`gap`); the
        target is raised onto it, its swing, reach and bucket angle as they were.
        """
        gap = self.gap(float(target[2]), float(target[1]), lift)
        if not gap > 0.0:
            return target, 0.0
        target = target.copy()
        target[1] += gap
        return target, gap

    def lift(self, ahead, dt: float, t: float = 0.0, round_trip: float = 0.0) -> float:
        """
        Return how far (m) to hold the target above the grade: the machine's lag into it.

        The integral (GRADE_GAIN per s) of how far the machine's pose in
        prediction_horizon (ahead) is below the grade: it grows while the machine keeps
        below a target on the grade (a bucket curling in the soil ahead of the boom) and
        runs down as the machine rises above it; never below zero.  The gap itself is not
        added: a lift that jumps with it shakes a bucket in the soil at about 4 Hz, the
        soil's push growing with the depth, and digs the shake's troughs below the grade
        (over-dig 13-15 mm at grades 0.6-0.85 m down in lockstep, 4-9 mm without).
        Through a link (round_trip s at t s, at most MAX_ROUND_TRIP) the reading cannot
        show the lift of the last round trip yet: the gap is taken less that lift (a
        Smith predictor, the machine taken to follow its target a round trip late), or
        the integral would wind past the machine's lag and ring with the link's delay
        (over-dig 17-30 mm through 100 ms in lockstep, 9-13 mm with it).  The integral
        keeps the predicted pose GRADE_SAG_SPEED times the round trip (at most
        GRADE_MAX_STANDOFF) above the grade, and that standoff is part of the lift
        returned (added to the lift alone, the integral would take it back).
        """
        round_trip = min(round_trip, MAX_ROUND_TRIP)
        standoff = min(GRADE_SAG_SPEED * round_trip, GRADE_MAX_STANDOFF)
        gap = self.gap(float(ahead[2]), float(ahead[1]), standoff)
        lifts = self._lifts
        if round_trip > 0.0:
            while len(lifts) > 1 and lifts[1][0] <= t - round_trip:
                lifts.popleft()
            if lifts:
                gap -= self._lift - lifts[0][1]
        self._lift = max(self._lift + GRADE_GAIN * gap * dt, 0.0)
        if round_trip > 0.0:
            lifts.append((t, self._lift))
        else:
            lifts.clear()
        return self._lift + standoff

    def below(self, y, lift: float) -> float:
        """Return how far (m) the tip of cylinder lengths y is below the grade + lift."""
        theta = bk.cylinders_to_joints(self.geom, y, check=False)
        tip, _ = bk.forward_kinematics(self.geom, theta)
        return self.gap(math.hypot(tip[0], tip[1]), float(tip[2]), lift)

    def stop_levers(self, y0, y1, lift: float, brake):
        """
        Return the lever targets y1, or the step from y0 cut short at the grade.

        The cylinders whose part of the step lowers the tip stop together where it would
        pass below the grade (lift m above it, as in the other modes) once the setpoints
        have braked (brake: m each runs on past its target at its acceleration limit);
        the others go on, so a boom raised while the stick runs in still rises.  Neither
        the targets nor where they brake to may be below: a boom's run-on upward does not
        let the stick's target go under.  Bisection, on the tip's height from the forward
        kinematics (eqs. 1-16).
        """
        def under(y) -> bool:
            return self.below(y, lift) > 0.0 or self.below(y + brake, lift) > 0.0

        if not under(y1):
            return y1
        lower = np.zeros(5)
        for i in self._lowering(y0, y1, lift, self.below(y0, lift)):
            lower[i] = y1[i] - y0[i]
        rest = y1 - lower
        if under(rest):
            return rest
        lo, hi = 0.0, 1.0
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            if under(rest + mid * lower):
                hi = mid
            else:
                lo = mid
        return rest + lo * lower

    def hold_levers(self, y_now, y, lift: float):
        """
        Return the lever targets y, those that would sink the machine further held where it is.

        While the machine's tip (cylinder lengths y_now, m) is below the grade + lift (m),
        a function whose target would take it lower stays at the machine's length: a
        bucket curled at full lever in the soil drives the arm down past a boom at its
        relief, whatever the targets' tip says (the lever operator's curl over-dug 28 mm
        without it, 6-9 mm with it, lockstep).
        """
        start = self.below(y_now, lift)
        if not start > 0.0:
            return y
        out = y.copy()
        for i in self._lowering(y_now, y, lift, start):
            out[i] = y_now[i]
        return out

    def _lowering(self, y0, y1, lift: float, start: float) -> list:
        """
        Return the indices of the cylinders (CYLINDER) whose own move from y0 to y1 lowers the tip.

        start: :meth:`below` of y0 (m, lift m above the grade); each cylinder alone at its
        length in y1, the others at y0's.
        """
        out = []
        for i in CYLINDER:
            one = y0.copy()
            one[i] = y1[i]
            if self.below(one, lift) > start:
                out.append(i)
        return out

    def approach_levers(self, y0, lift: float, dt: float) -> float:
        """
        Return the lift (m) under the lever targets' next step: down no faster than allowed.

        The rule of :meth:`approach` for the levers, whose targets are lengths: the tip
        of the last targets y0 may come down in dt (s) by at most GRADE_APPROACH_SPEED +
        its height above the grade + lift over GRADE_APPROACH_TIME (m/s); the floor that
        :meth:`stop_levers` stops at is raised to there.  A boom let down at full stick
        onto a cut the last pass left would run 4 cm past it.
        """
        room = max(-self.below(y0, lift), 0.0)
        drop = dt * (room / GRADE_APPROACH_TIME + GRADE_APPROACH_SPEED)
        return lift + max(room - drop, 0.0)

    def raise_boom(self, y, lift: float, boom_up: int, lo, hi):
        """
        Return the lever targets y, the boom's raised until their tip is on the grade + lift.

        The levers' floor where it must lift (:meth:`lift`: the machine held below its
        targets on the grade, a bucket curling in the soil): the boom alone, the way
        boom_up (+1 or -1, its cylinder's, levers.cylinder_senses) runs it, within its
        stroke less the margins (lo, hi: the five cylinders', m); the other functions as
        the levers put them.  Bisection, on the tip's height from the forward kinematics
        (eqs. 1-16).
        """
        if self.below(y, lift) <= 0.0:
            return y
        boom = CYLINDER[0]
        near, far = float(y[boom]), float(hi[boom] if boom_up > 0 else lo[boom])
        out = y.copy()
        for _ in range(12):
            out[boom] = mid = 0.5 * (near + far)
            if self.below(out, lift) > 0.0:
                near = mid
            else:
                far = mid
        out[boom] = far
        return out
