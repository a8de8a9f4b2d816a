"""The closed haptic loop in lockstep at 1 kHz, without ROS: operator -> teleop core ->
simulator -> teleop core -> operator, with a delay on the force path.  The machine's
speed plays no part, so tests can put numbers on tracking, rendering and stability."""
from __future__ import annotations

import dataclasses

import numpy as np

import backhoe_kinematics as bk
from backhoe_dynamics.params import load_dynamics_params
from backhoe_dynamics.sim import Command, Simulator
from backhoe_dynamics.terrain import L_DUMPED
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.core import target_to_pose
from backhoe_teleop.hand import load_operator_params, Operator, PositionIntent, RateIntent

DT = 1e-3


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
    phase: np.ndarray  # (n,) s of the cycle's nominal time
    load: np.ndarray  # (n,) kg in the bucket
    dumped: np.ndarray  # (n,) m^3 poured out of the bucket so far
    sim: object = None  # the simulator at the end


def closed_loop(duration=None, force_delay=0.0, stiffness=None, teleop=None, operator=None,
                intent=None, material='', cycles=1, until_done=False, mode='position') -> Run:
    """
    Run the loop; intent(phase) -> (device position, pitch), default the report's cycle.

    material: a named soil (soils.yaml) instead of the machine file's; cycles: the
    operator starts the cycle again when done, this many times in all; until_done: stop
    when the last cycle is done (duration is then the limit).  Run.sim is the simulator
    at the end (its terrain).  mode 'rate': the teleop in rate mode and the operator a
    RateIntent that sees the bucket every step.
    """
    geom = bk.load_geometry('jd47')
    tp = teleop or load_teleop_params('touch_jd47')
    op_params = operator or load_operator_params('operator_touch')
    op_params = dataclasses.replace(op_params, force_delay=force_delay,
                                    **({} if stiffness is None else {'stiffness': stiffness}))
    cycle = digging_cycle()
    sim = Simulator(geom, load_dynamics_params('jd47', material))
    watching = None
    if mode == 'rate':
        tp = dataclasses.replace(tp, mode='rate')
        watching = intent = RateIntent(tp, cycle, op_params)
    core = Teleop(geom, tp)
    hand = Operator(op_params, intent or PositionIntent(tp, cycle),
                    cycle.duration, None if watching is None else watching.pace)
    n = int(round((duration or cycles * 1.5 * cycle.duration + 1.0) / DT))
    left = cycles
    rec = {k: [] for k in ('tip', 'target', 'stylus', 'force', 'soil', 'rendered_soil',
                           'energy', 'damping', 'phase', 'load', 'dumped')}
    for k in range(n):
        t = k * DT
        y, yd, f, F_soil = sim.readout()
        if watching is not None:
            watching.see(core.measured_target(sim.theta))
        pos, pitch = hand.step(t, DT)
        out = core.step(t, (pos, pitch), t, True, False, (y, f, yd), t)
        if out.length is not None:
            sim.set_command(Command(out.length, out.velocity))
        hand.receive(t, out.wrench)
        sim.step(DT)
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
        rec['dumped'].append(sim.terrain.load[L_DUMPED])
        if hand.done and left > 0:
            left -= 1
            if left:
                hand.phase = 0.0  # again, from where the machine is: the cycle's start
            elif until_done:
                break
    return Run(np.arange(len(rec['tip'])) * DT, sim=sim,
               **{k: np.array(v) for k, v in rec.items()})
