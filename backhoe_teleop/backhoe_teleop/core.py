"""
The teleop's controller: stylus pose -> bucket target -> cylinder setpoints, and force.

ROS-free; the teleop node is a thin layer over :class:`Teleop`.  It composes the map
between the stylus and the machine (:mod:`.mapping`), the hold rules (:mod:`.holds`),
the design grade's floor (:mod:`.floor`), the setpoints' limits (:mod:`.limits`) and
the force rendered (:mod:`.force`), with the reverse kinematics of the report.  Its
parameters: :mod:`.params`.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

import backhoe_kinematics as bk
from backhoe_kinematics.arm import arm_plane, plane_to_joints
from backhoe_kinematics.linkage import pose_lengths
from backhoe_kinematics.parameters import ParameterError
from backhoe_kinematics.rigid_body import BackhoeModel
from backhoe_kinematics.sensing import joint_state, SensorError, tip_velocity_and_force
import numpy as np

from .floor import GRADE_BRAKE, GradeFloor
from .force import (compression_force, MomentumObserver, PassivityController,
                    soil_on_stylus, tracking_force, wall_force, within)
from .holds import machine_problem, operator_problem, pose_problem
from .levers import CYLINDER, cylinder_senses, lever_rates, load_lever_pattern
from .limits import SetpointLimits
from .mapping import AXIS_SIGN, device_to_machine, target_tip, tip_gap
from .params import check_teleop_params, TeleopParams


def _round_trip(state_late: float) -> float:
    """Return the link's round trip (s), taken as twice how late the readings come (s)."""
    return 2.0 * state_late


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass
class Output:
    length: np.ndarray | None  # setpoints, m; None: nothing to send (no cylinder state ever)
    velocity: np.ndarray  # feed-forward, m/s
    wrench: np.ndarray  # force on the stylus, N, device frame
    target: np.ndarray | None  # the reachable machine target sent (None when holding)
    hold: str | None  # why the machine holds, or None
    energy: float = 0.0  # J: the passivity observer, since the last anchor
    damping: float = 0.0  # N s/m: the passivity controller's damping of this step
    soil: np.ndarray | None = None  # N at the stylus: the soil's part of the wrench, mapped


class Teleop:
    """
    The controller between the stylus and the cylinders.

    Every call of :meth:`step` gives setpoints.  Holds (the setpoints are the measured
    lengths and the force is zero) when: the estop, the deadman released, no device
    pose, an old pose, a NaN pose, a pose that jumped (more than max_pose_step), and
    after the machine's state was lost until the deadman is pressed again.  An old
    cylinder state keeps the last setpoints; none for state_lost_timeout (or none ever)
    sends none at all.  Leaving a hold re-anchors the mapping on the measured pose (a
    clutch: no jump), and the setpoints ramp from the measured lengths at the
    cylinders' speed limits.  Only a stall (an old pose, or an old cylinder state) that
    resumes with the stylus within max_pose_step of where it stopped keeps the mapping it
    had: a loaded machine's short stalls do not each shift it by the machine's lag at
    that moment, nor in rate mode the stylus' rest point by its offset.
    """

    def __init__(self, geom, params: TeleopParams):
        if params.geometry != geom.name:
            raise ParameterError(geom.source, f'the teleop parameters are for {params.geometry}, '
                                 f'not {geom.name}', 'name')
        self.geom = geom
        self.model = BackhoeModel(geom)  # G(q) of eq. 111, to take the arm's own weight off
        self.observer = MomentumObserver(self.model)
        self.passivity = PassivityController()
        lo, hi = geom.joint_range
        self._joint_range = (lo.tolist(), hi.tolist())  # plain floats for the 1 kHz checks
        self._senses = cylinder_senses(geom)  # levers: the way each cylinder runs
        self._levers = None  # levers mode: the functions' targets, lengths (5,) m
        self.set_params(params)
        self.anchor = None  # (device (4,), machine target (4,)) of the clutch
        self.last_y = None
        self.last_y_target = None  # the limiter's last target, for the target's rate
        self.state_lost = False  # until the deadman's next press, after losing the state
        self.last_v = np.zeros(5)
        self.last_reachable = None
        self.rate_target = None  # rate mode: the target the stylus' rate integrates
        self._path = deque()  # (t, wanted target): the stylus' path while leashed (_leash)
        self._stalled = None  # (anchor, last stylus position) when the pose stream stalled
        self.last_t = None
        self.last_device = None
        self._measured = (None, None)  # (key, measured()'s answer) of the last reading

    @property
    def energy(self) -> float:
        """J: the passivity observer since the last anchor (Hannaford & Ryu 2002)."""
        return self.passivity.energy

    def set_params(self, params: TeleopParams) -> None:
        """
        Take new parameters, at start or while running; ValueError if they are bad.

        A new mapping, mode or margin re-anchors at the next pose (a clutch), so a
        change while driving moves nothing by itself.
        """
        problem = check_teleop_params(params)
        if problem is not None:
            raise ValueError(f'{problem[0]}: {problem[1]}')
        if params.geometry != self.geom.name:
            raise ValueError(f'geometry: {params.geometry!r} is not {self.geom.name!r}')
        old, self.p = getattr(self, 'p', None), params
        self.limits = SetpointLimits(self.geom.cylinders, params)
        self.y_lo, self.y_hi = (np.array(r) for r in self.limits.y_range)
        self._Fc = compression_force(params)
        self.pattern = load_lever_pattern(params.lever_pattern)
        self.floor = (GradeFloor(self.geom, params.grade_height, params.grade_slope)
                      if params.grade_enabled else None)
        self._measured = (None, None)  # the rendered force depends on the map
        self.observer.reset()
        if old is not None and (old.mode != params.mode or np.any(old.scale != params.scale)
                                or np.any(old.centre != params.centre)
                                or np.any(old.stroke_margin != params.stroke_margin)
                                or old.lever_pattern != params.lever_pattern):
            self.anchor = self._stalled = None

    # -- kinematics of targets ----------------------------------------------------
    def measured_target(self, theta) -> np.ndarray:
        reach, height, phi = arm_plane(self.geom, theta)
        return np.array([float(theta[0]), height, reach, phi])

    def setpoints_for(self, target, bucket_to_its_stop=False):
        """
        Return cylinder lengths for a target.

        None if no pose inside the strokes (less the margin) reaches it.
        bucket_to_its_stop: the bucket's angle may be past its cylinder's stroke, the
        length returned then that stroke's end (less the margin).
        """
        # The reverse displacement analysis in the arm's plane (eqs. 18-25) and the
        # target's swing as theta_1, without eq. 17's folding of it.  Plain floats and
        # no exceptions: this runs once a pose (1 kHz), more on the boundary.
        sw, h, r, phi = (float(v) for v in target)
        if not all(map(math.isfinite, (sw, h, r, phi))):
            return None
        theta = (sw, *plane_to_joints(self.geom, r, h, phi))
        free = 1 if bucket_to_its_stop else 0  # the bucket's joint and cylinder unchecked
        # Inside the joint range the strokes allow (where the bucket's four-bar closes),
        # then inside the strokes less the margin; NaN fails both comparisons.
        if not all(lo <= t <= hi for t, lo, hi in zip(theta[:4 - free], *self._joint_range)):
            return None
        y = pose_lengths(self.geom, theta)
        if not all(lo <= v <= hi for v, lo, hi in zip(y[:5 - free], *self.limits.y_range)):
            return None
        if free:
            if not math.isfinite(y[4]):  # the four-bar does not close
                return None
            y[4] = _clip(y[4], self.limits.y_range[0][4], self.limits.y_range[1][4])
        return np.array(y)

    def reachable(self, wanted):
        """
        Return the wanted target, or the reachable one nearest to it, and its setpoints.

        When only the bucket's angle is past its cylinder's stroke, the target with the
        bucket at that stroke's end (eqs. 7-12 from that length): a bucket curled to its
        stop carries its load through the swing, and every target on the way from the
        last reachable one asks the same curl, so a bisection toward them would hold the
        swing too.  Else the nearest on the way from the last reachable target
        (bisection).
        """
        y = self.setpoints_for(wanted)
        if y is not None or self.last_reachable is None:
            return wanted, y
        y = self.setpoints_for(wanted, bucket_to_its_stop=True)
        if y is not None:
            return self.measured_target(bk.cylinders_to_joints(self.geom, y, check=False)), y
        lo, hi = 0.0, 1.0
        base = self.last_reachable
        best = (base, self.setpoints_for(base))
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            cand = base + mid * (wanted - base)
            yc = self.setpoints_for(cand)
            if yc is None:
                hi = mid
            else:
                lo, best = mid, (cand, yc)
        return best

    # -- the loop -------------------------------------------------------------------
    def step(self, t, pose=None, pose_time=None, enable=False, estop=False,
             state=None, state_time=None, state_late=0.0) -> Output:
        """
        Return the Output of one step at t (s).

        pose: (position (3,), pitch) or None; state: (lengths (5,) m, forces (5,) N[,
        velocities (5,) m/s]) or None, a reading without velocities taken as still;
        state_time: when the reading was taken, in t's clock; state_late: how late its
        stamp says it came (s; a link's one-way delay, :meth:`_leash`).  The leash, the
        clutch and the force of the machine's lag start from the machine's pose predicted
        from the reading to t (its joint velocities times its age, at most
        prediction_horizon, the pose taken on the chord to the horizon's): a reading tens
        of milliseconds old on a loaded machine would otherwise leash the target to where
        the machine was, and a swing running past its target would be caught late.
        """
        age, held = self._machine_hold(t, state, state_time)
        if held is not None:
            return held
        y_meas = state[0]
        reason = (self._operator_hold(enable, estop)
                  or pose_problem(self.p, t, pose, pose_time, self.last_device))
        if reason is not None:
            if reason != 'device pose too old':
                self._stalled = None
            elif self.anchor is not None:  # the stream stalled while driving
                self._stalled = (self.anchor, self.last_device)
            return self._hold(y_meas, reason)
        try:
            _, F_dig, measured_target, target_ahead, v_tip = self._now(state, state_time, age)
        except SensorError as exc:
            return self._hold(y_meas, f'cylinder state unusable: {exc}')
        # Plain floats from here to the limiter: this runs once a pose (1 kHz).
        device = (*map(float, pose[0]), float(pose[1]))
        dt = self._clutch(t, device, measured_target, y_meas)
        wanted, below = self._wanted(device, dt, measured_target)
        round_trip = _round_trip(state_late)
        memory = 0.0 if self.p.mode == 'rate' else self.p.leash_memory * round_trip
        leashed, feed_forward = self._leash(wanted, measured_target, v_tip, t, memory)
        # The target above the grade by the integral of how far the machine's pose in
        # prediction_horizon is below it (GradeFloor.lift): one held below it is brought
        # up; and coming down onto it at a speed the machine lands at (approach).
        if self.floor is not None:
            lift = self.floor.lift(target_ahead, dt, t, round_trip)
            leashed = self.floor.approach(self.floor.on(leashed, lift)[0], lift, dt)
        target, y_target = self.reachable(leashed)
        if y_target is None:  # not even the last reachable target is: hold where we are
            return self._hold(y_meas, 'no reachable target')
        self.last_reachable = target
        y_cmd, v_cmd = self._limit(y_target, dt)
        self.last_y, self.last_v, self.last_t = y_cmd, v_cmd, t
        # What the stylus asks and what the machine does: its lag behind the target and
        # the leash; walls where the target left the reachable set or met the grade.
        wall = None
        if target is not leashed or below > 0.0:
            wall = target - leashed
            wall[1] += below
        F_dev, alpha = self._stylus_force(F_dig, device, dt,
                                          (measured_target - target) + (leashed - wanted), wall)
        return Output(y_cmd, v_cmd * feed_forward, F_dev.copy(), target, None, self.energy,
                      alpha, F_dig)

    def _clutch(self, t, device, measured_target, y_meas) -> float:
        """
        Return the step's dt (s); leaving a hold, anchor the mapping first (dt 0).

        The clutch anchors the stylus' pose on the machine's measured target, or, where a
        stalled stream resumed within max_pose_step of where it stopped, keeps the
        mapping it had and in rate mode the target it had (the anchor's would pull the
        machine back toward where the stylus was first pressed).
        """
        if self.anchor is not None:
            return 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        self.anchor = (device, measured_target)
        stalled, self._stalled = self._stalled, None
        if (stalled is not None and stalled[1] is not None
                and math.dist(stalled[1], device[:3]) <= self.p.max_pose_step):
            self.anchor = stalled[0]
        else:
            self.last_reachable = self.rate_target = measured_target
        self.passivity.reset()
        self._path.clear()
        self.last_y = self._on_stroke(y_meas)
        self.last_v = np.zeros(5)
        if self.floor is not None:
            self.floor.reset()
        return 0.0

    def _wanted(self, device, dt, measured_target):
        """
        Return (the machine target the stylus asks, m it asks below the grade).

        Position: the stylus' offset from the anchor, mapped (hybrid: the swing at a
        rate, :meth:`_swing_at_rate`); rate: the offset beyond the dead band sets the
        target's velocity (:meth:`_integrate`).  Onto the grade's floor, if one is set.
        """
        p = self.p
        a_dev, a_machine = self.anchor
        below = 0.0
        if p.mode in ('position', 'hybrid'):
            d = [s * (x - x0) for s, x, x0 in zip(AXIS_SIGN, device, a_dev)]
            wanted = a_machine + p.scale * np.array(d)
            if p.mode == 'hybrid':
                wanted[0] = self._swing_at_rate(device[0] - a_dev[0], dt, measured_target)
            if self.floor is not None:
                wanted, below = self.floor.on(wanted)
            return wanted, below
        off = np.array(device) - np.array(a_dev)
        mag = math.hypot(*off[:3])
        gain = max(mag - p.rate_dead_band, 0.0) / mag if mag > 0 else 0.0
        rate = p.rate_gain * device_to_machine(p, off[:3] * gain, off[3]) / p.scale
        wanted = self._integrate(rate * dt, measured_target)
        if self.floor is not None:
            wanted = self.floor.on(wanted)[0]
            self.rate_target, floored = self.floor.on(self.rate_target)
            if floored > 0.0:  # held on the grade: the floor pushes back the stylus' push
                below = max(-off[1] * gain * p.scale[1], 0.0)
        return wanted, below

    def _stylus_force(self, F_dig, device, dt, lag, wall):
        """
        Return (force (3,) N on the stylus, the passivity controller's damping N s/m).

        The soil's, rendered (F_dig, the compressive map); the machine's lag (machine
        units), pulling the stylus toward the machine; a wall (machine units, or None);
        then the passivity controller and the device's limit.
        """
        p = self.p
        v_dev = (np.zeros(3) if self.last_device is None or dt == 0
                 else np.array([(x - x0) / dt for x, x0 in zip(device, self.last_device)]))
        F_dev = F_dig
        if p.tracking_stiffness > 0:
            F_dev = F_dev + tracking_force(p, lag)
        if wall is not None:
            F_wall = wall_force(p, wall, v_dev)
            if F_wall is not None:
                F_dev = F_dev + F_wall
        F_dev, alpha = self.passivity(F_dev, v_dev, dt, p.max_passivity_damping)
        self.last_device = device[:3]
        return within(F_dev, p.max_force), alpha

    def step_levers(self, t, axes=None, axes_time=None, enable=False, estop=False,
                    state=None, state_time=None, state_late=0.0) -> Output:
        """
        Return the Output of one step at t (s) in levers mode: a gamepad's sticks as levers.

        axes: a Joy's axes, or None; axes_time: when they came, in t's clock; state,
        state_time and state_late as for :meth:`step`.  Holds as :meth:`step` for the
        machine's state, the estop and the deadman, and for no Joy, one older than
        joy_timeout, one without an axis of the pattern, a NaN axis.  Each function's
        target runs at its lever's rate (:func:`backhoe_teleop.levers.lever_rates`), the
        swing's as a joint: no coordinated motion.  It leads the machine by at most
        lever_lead of its full rate, so a function that cannot follow (the bucket stalled
        in the soil) does not wind up, and a released lever stops the machine near where
        it is.  The setpoints follow the targets through the limits of every mode
        (:class:`backhoe_teleop.limits.SetpointLimits`: acceleration, the strokes less the
        margins, the pump's flow shared).  With a grade, a lever that would take the tip
        below it stops at it (:meth:`backhoe_teleop.floor.GradeFloor.stop_levers`), coming
        down onto it no faster than the stylus modes' targets
        (:meth:`~backhoe_teleop.floor.GradeFloor.approach_levers`); while the machine is
        below it no lever takes it lower (:meth:`~backhoe_teleop.floor.GradeFloor.
        hold_levers`), and where it is held below targets on it the boom's target rises
        with the floor's lift (:meth:`~backhoe_teleop.floor.GradeFloor.raise_boom`), the
        link's delay taken as in :meth:`step`.  No force on a stylus: Output.soil is the
        soil's force mapped as for one, for a pad's rumble.
        """
        p = self.p
        age, held = self._machine_hold(t, state, state_time)
        if held is not None:
            return held
        y_meas = state[0]
        reason = self._operator_hold(enable, estop)
        rates = None
        if reason is None:
            if axes is None or axes_time is None:
                reason = 'no Joy'
            elif t - axes_time > p.joy_timeout:
                reason = 'Joy too old'
            else:
                rates = lever_rates(self.pattern, p.lever_rate, p.lever_dead_band, axes)
                reason = rates if isinstance(rates, str) else None
        if reason is not None:
            return self._hold(y_meas, reason)
        try:
            st, F_dig, measured_target, target_ahead, _ = self._now(state, state_time, age)
        except SensorError as exc:
            return self._hold(y_meas, f'cylinder state unusable: {exc}')
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        if self.anchor is None:  # leaving a hold: the targets where the machine is
            self.anchor = ((), measured_target)
            self.last_y = self._levers = self._on_stroke(y_meas)
            self.last_v = np.zeros(5)
            dt = 0.0
            if self.floor is not None:
                self.floor.reset()
        # The machine now (its lengths predicted over the reading's age), and how far
        # each function's target may lead it.
        k = min(max(age, 0.0), p.prediction_horizon)
        y_now = np.asarray(y_meas, dtype=float)
        if len(state) > 2:
            y_now = y_now + k * np.asarray(state[2], dtype=float)
        theta_now = st.theta + k * st.theta_dot
        lead = p.lever_lead * p.lever_rate
        swing = self._swing_of(self._levers) + rates[0] * dt
        lo, hi = self._joint_range[0][0], self._joint_range[1][0]
        swing = _clip(_clip(swing, theta_now[0] - lead[0], theta_now[0] + lead[0]), lo, hi)
        y = self._levers.copy()
        y[:2] = bk.joints_to_cylinders(self.geom, [swing, *theta_now[1:]], check=False)[:2]
        for i, rate, sense, ahead in zip(CYLINDER, rates[1:], self._senses, lead[1:]):
            y[i] = _clip(y[i] + sense * rate * dt, y_now[i] - ahead, y_now[i] + ahead)
        y = np.clip(y, self.y_lo, self.y_hi)
        if self.floor is not None:  # where the setpoints stop, braking gently
            v = self.last_v
            brake = v * np.abs(v) / (2.0 * GRADE_BRAKE * np.asarray(self.limits.a_limit))
            lift = self.floor.lift(target_ahead, dt, t, _round_trip(state_late))
            floor = self.floor.approach_levers(self._levers, lift, dt)
            y = self.floor.stop_levers(self._levers, y, floor, brake)
            y = self.floor.hold_levers(y_now, y, lift)
            y = self.floor.raise_boom(y, lift, self._senses[0], self.y_lo, self.y_hi)
        self._levers = y
        y_cmd, v_cmd = self._limit(y, dt)
        self.last_y, self.last_v, self.last_t = y_cmd, v_cmd, t
        target = self.measured_target(bk.cylinders_to_joints(self.geom, y_cmd, check=False))
        return Output(y_cmd, v_cmd, np.zeros(3), target, None, soil=F_dig)

    def _swing_of(self, y):
        """Return the swing angle theta_1 (rad) of cylinder lengths (eqs. 1-6)."""
        return float(bk.cylinders_to_joints(self.geom, y, check=False)[0])

    def _machine_hold(self, t, state, state_time):
        """
        Return (the reading's age at t, s; the hold of a machine lost or too old, or None).

        The rules: :func:`backhoe_teleop.holds.machine_problem`.  Lost: no setpoints at
        all, and the deadman's next press to resume; too old: the last setpoints.
        """
        age, reason, lost = machine_problem(self.p, t, state, state_time)
        if reason is None:
            return age, None
        if lost:  # the machine is gone: command nothing
            self.state_lost = self.state_lost or self.last_y is not None
            self.last_y = None
            self._stalled = None
        elif self.anchor is not None:  # the machine's readings stalled while driving
            self._stalled = (self.anchor, self.last_device)
        return age, self._hold(None, reason)

    def _operator_hold(self, enable, estop):
        """Return why the operator's side holds (:func:`backhoe_teleop.holds.operator_problem`)."""
        reason, self.state_lost = operator_problem(self.state_lost, enable, estop)
        return reason

    def _now(self, state, state_time, age):
        """
        Return :meth:`measured` of a reading, its measured target predicted to now.

        Where the machine is now, not where the reading saw it (age s ago): along the
        chord to the pose at the prediction horizon, computed once per reading (poses
        come at 1 kHz).  SensorError for an unusable reading.
        """
        st, F_dig, measured_target, target_ahead, v_tip = self.measured(
            np.asarray(state[0], dtype=float), state[1], state_time,
            state[2] if len(state) > 2 else None)
        if age > 0.0 and self.p.prediction_horizon > 0.0:
            k = min(age / self.p.prediction_horizon, 1.0)
            measured_target = measured_target + k * (target_ahead - measured_target)
        return st, F_dig, measured_target, target_ahead, v_tip

    def _swing_at_rate(self, offset, dt, measured):
        """
        Return hybrid mode's swing target (rad), moved at the stylus' rate, and keep it.

        offset: the stylus' x from its anchor (m); beyond rate_dead_band it asks rate_gain
        rad/s per m, as in rate mode (rate control did best for the swing and position
        control in the arm's plane: Robotics 13(11) 163, 2024).  It stays within the
        leash of the machine's swing (an angle of leash m at the tip's reach), or comes
        nearer to it, and inside the swing's joint range: no windup.
        """
        p = self.p
        beyond = math.copysign(max(abs(offset) - p.rate_dead_band, 0.0), offset)
        swing = self.rate_target[0] + AXIS_SIGN[0] * p.rate_gain * beyond * dt
        sw = float(measured[0])
        near = max(p.leash / max(float(measured[2]), p.leash), abs(self.rate_target[0] - sw))
        swing = _clip(swing, sw - near, sw + near)
        swing = _clip(swing, self._joint_range[0][0], self._joint_range[1][0])
        self.rate_target = self.rate_target.copy()
        self.rate_target[0] = swing
        return swing

    def _integrate(self, step, measured):
        """
        Return the rate mode's target moved by step, and keep it.

        It moves as far as it stays within the leash of the machine (or comes nearer to
        it: no windup while the machine cannot follow) and inside the reachable set, axis
        by axis where the whole step does not, so that one axis held (the bucket
        stalled in the soil, curled to its end) does not hold the others.  A step out of
        the reachable set is returned (the wall pushes back).  It is never dragged along
        by the machine, so a machine that runs past it (the swing's inertia) is brought
        back.
        """
        base = self.rate_target
        near = max(self.p.leash, tip_gap(base, measured))
        cand = base + step
        if tip_gap(cand, measured) <= near and self.setpoints_for(cand) is not None:
            self.rate_target = cand
            return cand
        wall = False
        for i in range(4):
            trial = self.rate_target.copy()
            trial[i] = cand[i]
            if tip_gap(trial, measured) > near:
                continue
            if self.setpoints_for(trial) is None:
                wall = True
            else:
                self.rate_target = trial
        return cand if wall else self.rate_target

    def _leash(self, wanted, measured, v_tip, t=0.0, memory=0.0):
        """
        Return (target, share of the setpoints' rate to send as feed-forward).

        wanted, measured: machine targets; v_tip: the measured tip's velocity (3,) m/s;
        t (s); memory (s): how much of the stylus' path a leashed target follows.
        The target is the wanted one, or the one toward it with its tip at the leash:
        the machine is asked at most the leash ahead of where it is, so a machine that
        cannot follow (a stalled bucket, the pump shared out) is not left behind by its
        target, and the operator feels the gap instead (the tracking force).  A leashed
        target moves with the machine, so the feed-forward feeds the machine's own motion
        back to it.  Away from the wanted target (a swing run past it) that is a relay,
        a sustained swing about a still stylus, so the share falls as the machine falls
        behind, sqrt(leash / gap) (from the closed loop in lockstep, test_haptic_loop).
        Toward it, the share rises to 1 with the cosine between the tip's velocity and
        the way to the wanted tip: with less, a machine left far behind (after a stall)
        would crawl after it, its lead only the leash (a swing whose readings come tens of
        milliseconds late, lockstep.DEMO).  Through a link (memory > 0) a leashed target
        aims at the oldest wanted target of the last memory s that the machine has not yet
        come within the leash of, not at the stylus: a machine that comes late passes the
        operator's corners rather than cutting them (a swing there and back).
        """
        path = self._path
        if memory > 0.0 and tip_gap(wanted, measured) > self.p.leash:
            path.append((t, wanted))
            while len(path) > 1 and (path[0][0] < t - memory
                                     or tip_gap(path[0][1], measured) <= self.p.leash):
                path.popleft()
            wanted = path[0][1]
        else:
            path.clear()
        gap = tip_gap(wanted, measured)
        if gap <= self.p.leash:
            return wanted, 1.0
        share = math.sqrt(self.p.leash / gap)
        speed = math.hypot(*v_tip)
        if speed > 0.0:
            way = (w - m for w, m in zip(target_tip(wanted), target_tip(measured)))
            along = sum(v * d for v, d in zip(v_tip.tolist(), way))
            share += (1.0 - share) * max(along / (gap * speed), 0.0)
        return measured + (self.p.leash / gap) * (wanted - measured), share

    def _limit(self, y_target, dt):
        """Return (setpoints, their rates) from the last ones toward y_target (SetpointLimits)."""
        last, self.last_y_target = self.last_y_target, y_target.tolist()
        return self.limits.step(self.last_y, self.last_v, y_target, last, dt)

    def measured(self, y, f, state_time, yd=None):
        """
        Return (joint state, soil force (3,) N, measured target, it ahead, tip velocity).

        y lengths (m), f forces (N), yd velocities (m/s, None: still).  The soil force in
        device axes after the compressive map; the measured target in machine axes
        (swing, height, reach, phi), and ahead the pose the joints' velocities reach in
        prediction_horizon; the tip's velocity (3,) m/s in the base frame.

        Computed once per reading (the device's poses come faster than the sensors'
        readings); raises SensorError for an unusable one.
        """
        yd = np.zeros(5) if yd is None else np.asarray(yd, dtype=float)
        key = (state_time, y.tobytes(), np.asarray(f, dtype=float).tobytes(), yd.tobytes())
        if key != self._measured[0]:
            st = joint_state(self.geom, y, yd, f,
                             sensor_overrange=self.geom.cylinders.sensor_overrange)
            # The soil's push on the bucket, so the operator feels the soil, not the steel.
            # The bucket's load is not taken off (the teleop does not know it): a full
            # bucket is felt.
            tau_load = self.observer.external_torque(st, state_time, self.p.observer_gain)
            v_tip, F_tip = tip_velocity_and_force(self.geom, st.theta, st.theta_dot, tau_load)
            F_soil = soil_on_stylus(self.p, self._Fc, float(st.theta[0]), F_tip)
            ahead = self.measured_target(st.theta + st.theta_dot * self.p.prediction_horizon)
            self._measured = (key, (st, F_soil, self.measured_target(st.theta), ahead, v_tip))
        return self._measured[1]

    def _hold(self, y_meas, reason) -> Output:
        self.anchor = None
        self.passivity.reset()
        self.last_v = np.zeros(5)
        self.last_t = None
        self.last_device = None
        if y_meas is None:
            y = self.last_y  # no (fresh) measurement: keep the last setpoint, or send none
        else:
            y = self.last_y = self._on_stroke(y_meas)  # hold exactly where the machine is
        return Output(y, np.zeros(5), np.zeros(3), None, reason)

    def _on_stroke(self, y):
        c = self.geom.cylinders
        return np.clip(np.asarray(y, dtype=float), c.min_length, c.max_length)
