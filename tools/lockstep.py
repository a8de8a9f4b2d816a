"""
The closed haptic loop in lockstep at 1 kHz, without ROS.

Operator -> teleop core -> simulator -> teleop core -> operator, with a delay on the force
path.  The machine's speed plays no part, so tests can put numbers on tracking, rendering
and stability.  A Transport puts the rates and delays of processes and DDS between them.
"""
from __future__ import annotations

from collections import deque
import dataclasses

from backhoe_dynamics.params import load_dynamics_params
from backhoe_dynamics.sim import Command, Simulator
import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.core import Output
from backhoe_teleop.hand import load_operator_params, simulated_operator, StepIntent
from backhoe_teleop.holds import reading_time
from backhoe_teleop.lever_operator import LeverOperator, N_AXES
from backhoe_teleop.levers import load_lever_pattern
from backhoe_teleop.link import DelayLine, LinkSettings, one_way
from backhoe_teleop.mapping import target_to_pose
from backhoe_teleop.metrics import felt_figures, session_metrics, soil_contact
import numpy as np

DT = 1e-3
# The closed loop's goals, each figure of goal_figures at most this: tip vs target RMS
# and max (m), the cycle's time over its nominal, the worst waypoint's miss (m), the
# share of in-soil time at the device's limit.
LOOP_GOALS = {'tip_target_rms_m': 0.05, 'tip_target_max_m': 0.15, 'cycle_x': 1.5,
              'waypoint_miss_max_m': 0.05, 'force_at_limit_share_in_soil': 0.05}
# Stable after a step of the intent (metrics.step_figures): 5 s on, the stylus within
# STEP_WOBBLE (m) RMS of its running mean (the Touch resolves 0.055 mm), not growing from
# the 2-5 s window (10 % and 0.02 mm of slack), and within STEP_RANGE (m): no drift.
STEP_WOBBLE, STEP_RANGE = 0.5e-3, 3e-3


def unsettled(f: dict) -> list:
    """Return what of a step's figures (metrics.step_figures) misses its goal ([]: none)."""
    late, middle, spread = f['wobble_late_m'], f['wobble_middle_m'], f['range_late_m']
    misses = []
    if not late < STEP_WOBBLE:
        misses.append(f'wobble {late * 1e3:.3f} mm after 5 s')
    if not late <= 1.1 * middle + 0.02e-3:
        misses.append(f'growing: {middle * 1e3:.3f} then {late * 1e3:.3f} mm')
    if not spread < STEP_RANGE:
        misses.append(f'range {spread * 1e3:.2f} mm after 5 s')
    return misses


# s the demo's operator keeps the last pose after the cycle before releasing the
# deadman (haptic_player's linger): the end of what its metrics judge.
LINGER = 1.0


@dataclasses.dataclass(frozen=True)
class Transport:
    """
    Rates and links between the parts, in s; the default is lockstep (every step, none).

    state_period: the simulator's readings (1 / its publish rate); to_operator: the link
    a reading crosses to the teleop (backhoe_teleop.link: delay, jitter, loss, in order);
    pose_period: the teleop steps, and its force reaches the device, once per stylus
    pose; to_machine: the link a command crosses to the simulator; see_delay: the
    operator watching (the cycle in every mode) sees the machine this late (one reading
    in each state_period); outage: the links lose everything sent from and to then.
    A reading's time is the teleop node's (holds.reading_time): when it came, less its
    lateness up to prediction_horizon.
    """

    state_period: float = DT
    to_operator: LinkSettings = LinkSettings()
    pose_period: float = DT
    to_machine: LinkSettings = LinkSettings()
    see_delay: float = 0.0
    outage: tuple | None = None  # (from, to) s: the link down both ways

    @classmethod
    def through(cls, round_trip: float) -> 'Transport':
        """Lockstep rates through a link of that round trip (s; link.one_way each way)."""
        way = one_way(round_trip)
        return cls(to_operator=way, to_machine=way, see_delay=way.delay)


# The five-process demo's on a loaded 2-core machine (tools/demo.py: readings at 200 Hz,
# poses at 250 Hz).  The delays are estimates, not measured: there both cores are busy
# and the stylus' poses come at half their rate or less, so every message of the loop
# waits for its process; the kinematics node's bucket state, which the operator sees,
# takes one process more.
DEMO = Transport(state_period=0.005, to_operator=LinkSettings(delay=0.03), pose_period=0.004,
                 to_machine=LinkSettings(delay=0.02), see_delay=0.1)


PAD_PERIOD = 0.02  # s: a gamepad's Joys (joy_node's autorepeat at 50 Hz)
LEVER_PERIOD = 0.01  # s: the teleop steps the levers on its 100 Hz timer


class _LeverHands:
    """The lever operator as closed_loop steps an operator: no stylus, a pad's axes."""

    def __init__(self, operator: LeverOperator):
        self.operator, self.axes, self.seen = operator, [0.0] * N_AXES, None

    def see(self, seen) -> None:
        self.seen = seen  # (joints, lengths)

    def step(self, t, dt):
        if self.seen is not None and round(t / DT) % round(PAD_PERIOD / DT) == 0:
            self.axes = self.operator.step(t, *self.seen)
        return np.zeros(3), 0.0

    def receive(self, t, wrench):
        pass  # a pad feels no force (the teleop's soil force is its rumble)

    @property
    def phase(self):
        return float(self.operator.index)

    @phase.setter
    def phase(self, value):
        self.operator.restart()

    @property
    def done(self):
        return self.operator.done


@dataclasses.dataclass
class Run:
    t: np.ndarray  # s
    tip: np.ndarray  # (n, 3) m, the machine's bucket tip
    target: np.ndarray  # (n, 3) m, the teleop's target tip (NaN while holding)
    stylus: np.ndarray  # (n, 3) m
    force: np.ndarray  # (n, 3) N, the teleop's wrench
    soil: np.ndarray  # (n, 3) N, the soil's force on the bucket (the simulator's truth)
    rendered_soil: np.ndarray  # (n, 3) N, the soil's part of the wrench
    energy: np.ndarray  # (n,) J, the passivity observer
    damping: np.ndarray  # (n,) N s/m, the passivity controller's
    phase: np.ndarray  # (n,) s of the cycle's nominal time (levers: the waypoint's index)
    load: np.ndarray  # (n,) kg in the bucket
    dumped: np.ndarray  # (n,) m^3 poured out of the bucket so far
    hold: np.ndarray  # (n,) str: why the teleop held at that step ('' while driving)
    pump_power: np.ndarray  # (n,) W, the pump's (Simulator.pump_power)
    sim: object = None  # the simulator at the end


def closed_loop(duration=None, force_delay=0.0, stiffness=None, teleop=None, operator=None,
                intent=None, material='', cycles=1, until_done=False, mode='position',
                transport=Transport(), core=None, linger=0.0) -> Run:
    """
    Run the loop; intent(phase) -> (device position, pitch), default the report's cycle.

    material: a named soil (soils.yaml) instead of the machine file's; cycles: the
    operator starts the cycle again when done, this many times in all; until_done: stop
    linger s after the last cycle is done (duration is then the limit; LINGER is the span
    goal_figures judges).  Run.sim is the simulator at the end (its terrain).  mode
    'rate': the teleop in rate mode and the operator a RateIntent that sees the bucket
    every step, or as transport says; 'hybrid' a HybridIntent; 'position' with the cycle,
    an operator who watches the bucket too (BucketWatcher; an intent given is played as
    it is).  core: the Teleop to drive (its parameters replaced by the mode's), default a
    new one of teleop's.
    """
    geom = bk.load_geometry('jd47')
    tp = teleop or load_teleop_params('touch_jd47')
    op_params = operator or load_operator_params('operator_touch')
    op_params = dataclasses.replace(op_params, force_delay=force_delay,
                                    **({} if stiffness is None else {'stiffness': stiffness}))
    cycle = digging_cycle()
    sim = Simulator(geom, load_dynamics_params('jd47', material))
    watching = levers = None
    if mode != 'position':
        tp = dataclasses.replace(tp, mode=mode)
    if mode == 'levers':
        hand = levers = _LeverHands(LeverOperator(geom, tp, load_lever_pattern(tp.lever_pattern),
                                                  cycle))
    else:
        hand, watching = simulated_operator(op_params, tp, cycle, mode, intent)
    if core is None:
        core = Teleop(geom, tp)
    else:
        core.set_params(tp)
    n = int(round((duration or cycles * 1.5 * cycle.duration + 1.0) / DT))
    left = cycles
    stop_at = None
    rec = {k: [] for k in ('tip', 'target', 'stylus', 'force', 'soil', 'rendered_soil',
                           'energy', 'damping', 'phase', 'load', 'dumped', 'pump_power',
                           'hold')}
    every = {name: max(1, round(getattr(transport, name) / DT))
             for name in ('state_period', 'pose_period')}
    if levers is not None:
        every['pose_period'] = round(LEVER_PERIOD / DT)
    # In flight: (time sent, what).  The links' draws are seeded: a run repeats.
    readings = DelayLine(transport.to_operator, seed=1)
    commands = DelayLine(transport.to_machine, seed=2)
    seen = deque()
    reading = out = None
    for k in range(n):
        t = k * DT
        if transport.outage is not None:
            up = not transport.outage[0] <= t < transport.outage[1]
            for line in (readings, commands):
                if line.settings.connected != up:
                    line.settings = dataclasses.replace(line.settings, connected=up)
        y, yd, f, F_soil = sim.readout()
        if k % every['state_period'] == 0:
            readings.put(t, (t, (y.copy(), f.copy(), yd.copy())))
            if watching is not None:
                seen.append((t, core.measured_target(sim.theta)))
            elif levers is not None:
                seen.append((t, (sim.theta, y.copy())))
        arrived = readings.due(t + 1e-9)
        if arrived:
            sent, what = arrived[-1]
            reading = (reading_time(t, t - sent, tp.prediction_horizon), what, t - sent)
        while seen and seen[0][0] + transport.see_delay <= t + 1e-9:
            (watching or levers).see(seen.popleft()[1])
        pos, pitch = hand.step(t, DT)
        if k % every['pose_period'] == 0 and reading is not None:
            if levers is None:
                out = core.step(t, (pos, pitch), t, True, False, reading[1], reading[0],
                                reading[2])
            else:
                out = core.step_levers(t, hand.axes, t, True, False, reading[1], reading[0],
                                       reading[2])
            if out.length is not None:
                commands.put(t, Command(out.length, out.velocity))
            hand.receive(t, out.wrench)
        for command in commands.due(t + 1e-9):
            sim.set_command(command)
        sim.step(DT)
        if out is None:  # the teleop has heard no reading yet: nothing sent
            out = Output(None, np.zeros(5), np.zeros(3), None, 'no cylinder state')
        rec['tip'].append(bk.forward_kinematics(geom, sim.theta)[0])
        rec['target'].append(np.full(3, np.nan) if out.target is None
                             else target_to_pose(out.target)[0])
        rec['stylus'].append(pos)
        rec['force'].append(out.wrench)
        rec['soil'].append(np.asarray(F_soil, dtype=float))
        rec['rendered_soil'].append(np.zeros(3) if out.soil is None else out.soil)
        rec['energy'].append(out.energy)
        rec['damping'].append(out.damping)
        rec['phase'].append(hand.phase)
        rec['load'].append(sim.model.payload)
        rec['dumped'].append(sim.terrain.bucket_load().dumped)
        rec['pump_power'].append(sim.pump_power(yd))
        rec['hold'].append(out.hold or '')
        if hand.done and left > 0:
            left -= 1
            if left:
                hand.phase = 0.0  # again, from where the machine is: the cycle's start
            elif until_done:
                stop_at = t + linger
        if stop_at is not None and t >= stop_at:
            break
    return Run(np.arange(len(rec['tip'])) * DT, sim=sim,
               **{k: np.array(v) for k, v in rec.items()})


def hand_range() -> tuple:
    """Return the operator file's softest, usual and stiffest hand (N/m): the range tested."""
    op = load_operator_params('operator_touch')
    return (op.stiffness_range[0], op.stiffness, op.stiffness_range[1])


def step_response(stiffness: float, **delays) -> Run:
    """
    Run the loop 8.5 s on a step of the intent (hand.StepIntent), a hand of stiffness N/m.

    delays: closed_loop's force_delay or transport.
    """
    intent = StepIntent(load_teleop_params('touch_jd47'), digging_cycle())
    return closed_loop(duration=8.5, stiffness=stiffness, intent=intent, **delays)


def cycle_spans(run: Run) -> list:
    """
    Return (start, end) sample indices of each cycle of a run of several.

    A cycle ends when the operator's intent has run through it (its phase wraps).
    """
    ends = list(np.flatnonzero(np.diff(run.phase) < 0) + 1) + [len(run.t)]
    return list(zip([0] + ends[:-1], ends))


def goal_figures(run: Run, params) -> dict:
    """
    Return the session's figures (metrics.session_metrics, felt_figures) of a run of the cycle.

    With 'cycle_s', when the operator's intent reached the cycle's end (NaN if it did
    not), 'cycle_x', that over the cycle's nominal time, and 'waypoint_miss_max_m', the
    largest of the waypoints' misses: the figures LOOP_GOALS bounds.  Over the run up to
    LINGER s after the cycle's end, as in the demo (the still arm after it would
    dilute the RMS), or the whole run if the cycle did not end.
    """
    cycle = digging_cycle()
    done = run.phase >= cycle.duration
    cycle_s = float(run.t[np.argmax(done)]) if done.any() else float('nan')
    judged = ~(run.t > cycle_s + LINGER)  # all of it when cycle_s is NaN
    t = run.t[judged]
    driving = ~np.isnan(run.target[judged, 0])
    m = session_metrics((t, run.tip[judged]), (t[driving], run.target[judged][driving]),
                        (t, run.force[judged]), params.max_force,
                        in_soil=(t, soil_contact(run.soil[judged])),
                        waypoints=cycle.waypoint_tips())
    m.update(felt_figures(params, (t, run.force[judged]), (t, run.soil[judged]),
                          (t, run.tip[judged]), (t, run.rendered_soil[judged])))
    m['cycle_s'] = cycle_s
    m['cycle_x'] = m['cycle_s'] / cycle.duration
    m['waypoint_miss_max_m'] = max(m['waypoint_miss_m'].values())
    return m
