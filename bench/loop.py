#!/usr/bin/env python3
"""
make loop: the closed loop's goals in lockstep, with and without the demo's timing.

The closed loop of tools/lockstep.py (operator on a Touch, teleop core, simulator at 1 kHz,
no ROS) on the report's cycle, 20 ms added on the force path, in position and in rate mode:
once in lockstep (what test_haptic_loop asserts), once with lockstep.DEMO's rates and delays
between the parts (the demo's readings and poses, estimates of its delays).  The machine's
speed plays no part, so a run says what the timing alone does to the loop.  Per run: tip vs
target RMS and max, the cycle's time against its nominal, every waypoint's miss, the share
of in-soil time at the device limit, each against its goal (lockstep.LOOP_GOALS).  Figures to
build/loop/loop.json.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import json
import math
import os
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))  # lockstep

from backhoe_teleop import load_teleop_params  # noqa: E402
from lockstep import closed_loop, DEMO, goal_figures, LOOP_GOALS, Transport  # noqa: E402

FORCE_DELAY = 0.02  # s added on the force path: the loop is to stay stable with it
RUNS = [(mode, name) for mode in ('position', 'rate') for name in ('lockstep', 'demo')]


def one(mode: str, timing: str) -> dict:
    transport = DEMO if timing == 'demo' else Transport()
    run = closed_loop(force_delay=FORCE_DELAY, mode=mode, transport=transport)
    m = goal_figures(run, load_teleop_params('touch_jd47'))
    return {'mode': mode, 'timing': timing, **{k: m[k] for k in (
        'tip_target_rms_m', 'tip_target_max_m', 'cycle_s', 'cycle_x', 'waypoint_miss_m',
        'waypoint_miss_max_m', 'force_at_limit_share_in_soil')}}


def main() -> int:
    with ProcessPoolExecutor(max_workers=min(len(RUNS), os.cpu_count() or 1)) as pool:
        results = list(pool.map(one, *zip(*RUNS)))
    print(f"the loop's goals in lockstep, {FORCE_DELAY * 1e3:.0f} ms on the force path; "
          f'"demo": {DEMO}')
    for r in results:
        x = r['cycle_x']  # NaN: the cycle did not end within 1.5x and a second
        met = all(r[k] <= limit for k, limit in LOOP_GOALS.items())
        worst = max(r['waypoint_miss_m'], key=r['waypoint_miss_m'].get)
        print(f"{r['mode']:8s} {r['timing']:8s}: tip vs target RMS "
              f"{r['tip_target_rms_m'] * 1e3:3.0f} mm (<= 50), max "
              f"{r['tip_target_max_m'] * 1e3:4.0f} mm (<= 150); cycle "
              f"{'not done' if math.isnan(x) else f'{x:.2f}x'} (<= 1.5x); "
              f"waypoints within {r['waypoint_miss_max_m'] * 1e3:4.0f} mm (<= 50; {worst}); "
              f"at the limit in the soil {r['force_at_limit_share_in_soil'] * 100:.1f} % "
              f"(<= 5): {'met' if met else 'NOT met'}", flush=True)
    out = ROOT / 'build' / 'loop'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'loop.json').write_text(json.dumps(results, indent=2) + '\n')
    print(f'loop: figures in {out / "loop.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
