"""
The teleop keeps the rods off their end stops while digging.

In lockstep with the simulator (1 kHz, the machine's speed plays no part): the report's
cycle dug in the strongest of the named soils, with and without commands that stall.
"""
from __future__ import annotations

import math

from backhoe_dynamics.params import load_dynamics_params, load_soil_material, soil_names
from backhoe_dynamics.sim import Command, Simulator
from backhoe_dynamics.soil import cutting_force, soil_constants
import backhoe_kinematics as bk
from backhoe_kinematics.trajectory import digging_cycle
from backhoe_teleop import load_teleop_params, Teleop
from backhoe_teleop.hand import cycle_in_device_space
import numpy as np
import pytest

DT = 1e-3
COMMAND_TIMEOUT = 0.1  # s, dynamics_sim's default: then its valves close


def strongest_soil() -> str:
    """Return the named soil (soils.yaml) that resists a 0.4 m cut at 60 deg of rake the most."""
    p = load_dynamics_params('jd47')

    def force(name):
        c = soil_constants(load_soil_material(name), p.bucket.width, p.soil)
        return cutting_force(c, math.radians(60.0), 0.4)[0]
    return max(soil_names(), key=force)


def dig(stall_every=None):
    """
    Play the cycle through the teleop core onto the simulator; return the measured lengths.

    stall_every: every so many s, no command reaches the machine for 0.11 s (past the
    command timeout: the valves close), as when the teleop's process is starved.
    """
    geom = bk.load_geometry('jd47')
    params = load_dynamics_params('jd47', strongest_soil())
    sim, cycle = Simulator(geom, params), digging_cycle()
    tp = load_teleop_params('touch_jd47')
    teleop = Teleop(geom, tp)
    lengths, last_cmd, depth = [], 0.0, 0.0
    for k in range(int((cycle.duration + 1.0) / DT)):
        t = k * DT
        y, _, f, _ = sim.readout()
        lengths.append(y)
        depth = max(depth,
                    params.soil.ground_height - bk.forward_kinematics(geom, sim.theta)[0][2])
        pos, pitch = cycle_in_device_space(tp, cycle, min(t, cycle.duration))
        out = teleop.step(t, (pos, float(pitch)), t, True, False, (y, f), t)
        stalled = stall_every is not None and t % stall_every > stall_every - 0.11
        if out.length is not None and not stalled:
            sim.set_command(Command(out.length, out.velocity))
            last_cmd = t
        elif t - last_cmd > COMMAND_TIMEOUT:
            sim.command = Command(sim.command.length, np.zeros(5), active=False)
        sim.step(DT)
    return geom, tp, np.array(lengths), depth


@pytest.mark.parametrize('stall_every', [None, 0.37], ids=['steady', 'stalling'])
def test_digging_keeps_every_rod_inside_its_margins(stall_every):
    geom, tp, y, depth = dig(stall_every)
    assert depth > 0.1, 'the bucket never dug'
    c = geom.cylinders
    lo, hi = c.min_length + tp.stroke_margin, c.max_length - tp.stroke_margin
    # The setpoints stay inside the margins; the rods may pass a setpoint under load,
    # but by less than a third of the margin, far from the end stop.
    slack = tp.stroke_margin / 3
    over = np.max(np.maximum(y - hi, lo - y), axis=0)
    print('deepest into the margins (mm):', np.round(over * 1e3, 2))
    assert np.all(over < slack), f'into the margin (mm): {np.round(over * 1e3, 2)}'
    # The bucket cylinder did work at its stroke end (the cycle's curl asks for more).
    assert np.max(y[:, 4]) > hi[4] - 0.005
