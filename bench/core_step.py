"""
The teleop core's step, per stylus pose, at the device's rates.

The lockstep loop (tools/lockstep.py) with the stylus at 1 kHz and the machine's readings
at 500 Hz, the simulator's default: the same poses and readings the node's core gets, no
ROS around it.  Each step is timed on its own; the figure is the median (the issue's goal
<= 50 us), with the 90th and 99th percentiles beside it.
"""
from __future__ import annotations

import time

import backhoe_kinematics as bk
from backhoe_teleop import load_teleop_params, Teleop
from lockstep import closed_loop, Transport
import numpy as np

RATES = Transport(state_period=0.002)  # readings at 500 Hz, poses at 1 kHz


class TimedTeleop(Teleop):
    """The teleop core, its step's time kept (s)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.times = []

    def step(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = super().step(*args, **kwargs)
        self.times.append(time.perf_counter() - t0)
        return out


def core_step_us(seconds: float = 12.0) -> dict:
    """Return the core's step time per pose (us: median, p90, p99) over the cycle's start."""
    core = TimedTeleop(bk.load_geometry('jd47'), load_teleop_params('touch_jd47'))
    closed_loop(duration=seconds, transport=RATES, core=core)
    us = np.array(core.times) * 1e6
    return {'poses': len(us), 'median_us': float(np.median(us)),
            'p90_us': float(np.percentile(us, 90)), 'p99_us': float(np.percentile(us, 99))}


if __name__ == '__main__':
    print(core_step_us())
