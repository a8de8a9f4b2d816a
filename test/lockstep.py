"""The closed haptic loop in lockstep at 1 kHz, without ROS: operator -> teleop core ->
simulator -> teleop core -> operator, with a delay on the force path.  The machine's
speed plays no part, so tests can put numbers on tracking, rendering and stability."""
from __future__ import annotations

import dataclasses

import numpy as np

import backhoe_kinematics as bk
from backhoe_dynamics.params import load_dynamics_params
from backhoe_dynamics.sim import Command, Simulator
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.core import cycle_in_device_space
from backhoe_teleop.hand import load_operator_params, Operator

DT = 1e-3


@dataclasses.dataclass
class Run:
    t: np.ndarray  # s
    tip: np.ndarray  # (n, 3) m, the machine's bucket tip
    target: np.ndarray  # (n, 3) m, the teleop's target tip (NaN while holding)
    intent_tip: np.ndarray  # (n, 3) m, the operator's intended tip
    stylus: np.ndarray  # (n, 3) m
    force: np.ndarray  # (n, 3) N, the teleop's wrench
    soil: np.ndarray  # (n, 3) N, the soil's force on the bucket (the simulator's truth)
    depth: np.ndarray  # (n,) m below the ground
    energy: np.ndarray  # (n,) J, the passivity observer
    damping: np.ndarray  # (n,) N s/m, the passivity controller's
    lengths: np.ndarray  # (n, 5) m
    phase: np.ndarray  # (n,) s of the cycle's nominal time
    rendered_soil: np.ndarray  # (n, 3) N, the soil's part of the wrench
    geom: object
    teleop: object


def closed_loop(duration=None, force_delay=0.0, stiffness=None, teleop=None, operator=None,
                soil=None, intent=None, theta0=None, mode=None, open_loop=False):
    """
    Run the loop; intent(phase) -> (device position, pitch), default the report's cycle.

    open_loop: the stylus is the intent at the nominal pace, whatever the force (the
    player with ``operator:=''``).
    """
    geom = bk.load_geometry('jd47')
    dyn = load_dynamics_params('jd47')
    if soil is not None:
        dyn = dataclasses.replace(dyn, soil=soil)
    tp = teleop or load_teleop_params('touch_jd47')
    if mode is not None:
        tp = dataclasses.replace(tp, mode=mode)
    op_params = operator or load_operator_params('operator_touch')
    op_params = dataclasses.replace(op_params, force_delay=force_delay,
                                    **({} if stiffness is None else {'stiffness': stiffness}))
    cycle = digging_cycle()
    if intent is None:
        def intent(phase):
            pos, pitch = cycle_in_device_space(tp, cycle, phase)
            return pos, float(pitch)
    sim = Simulator(geom, dyn, theta0=theta0)
    core = Teleop(geom, tp)
    hand = Operator(op_params, intent, cycle.duration)
    n = int(round((duration or 1.5 * cycle.duration + 1.0) / DT))
    rec = {k: [] for k in ('tip', 'target', 'intent_tip', 'stylus', 'force', 'soil', 'depth',
                           'energy', 'damping', 'lengths', 'phase', 'rendered_soil')}
    ground = dyn.soil.ground_height
    for k in range(n):
        t = k * DT
        y, _, f, F_soil = sim.readout()
        if open_loop:
            hand.phase = min(t, cycle.duration)
            pos, pitch = intent(hand.phase)
        else:
            pos, pitch = hand.step(t, DT)
        out = core.step(t, (pos, pitch), t, True, False, (y, f), t)
        if out.length is not None:
            sim.set_command(Command(out.length, out.velocity))
        hand.receive(t, out.wrench)
        sim.step(DT)
        tip = bk.forward_kinematics(geom, sim.theta)[0]
        rec['tip'].append(tip)
        rec['target'].append(np.full(3, np.nan) if out.target is None
                             else _target_tip(out.target))
        rec['intent_tip'].append(_intent_tip(core, intent(hand.phase)))
        rec['stylus'].append(pos)
        rec['force'].append(out.wrench)
        rec['soil'].append(np.asarray(F_soil, dtype=float))
        rec['depth'].append(ground - tip[2])
        rec['energy'].append(out.energy)
        rec['damping'].append(out.damping)
        rec['lengths'].append(y)
        rec['phase'].append(hand.phase)
        rec['rendered_soil'].append(np.zeros(3) if out.soil is None else out.soil)
    return Run(np.arange(n) * DT, **{k: np.array(v) for k, v in rec.items()}, geom=geom,
               teleop=core)


def _target_tip(target):
    from backhoe_teleop.core import target_to_pose

    return target_to_pose(target)[0]


def _intent_tip(core, intent):
    """The machine tip the operator means: the intent through the teleop's mapping."""
    a_dev, a_machine = core.anchor if core.anchor is not None else (None, None)
    if a_dev is None or core.p.mode != 'position':
        return np.full(3, np.nan)
    from backhoe_teleop.core import AXIS_SIGN

    pos, pitch = intent
    d = [s * (x - x0) for s, x, x0 in zip(AXIS_SIGN, (*pos, pitch), a_dev)]
    return _target_tip(a_machine + core.p.scale * np.array(d))
