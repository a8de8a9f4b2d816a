#!/usr/bin/env python3
"""
make dig: the report's digging cycle, three times, in each named soil.

The closed loop of tools/lockstep.py (operator on a Touch, teleop core, simulator at 1 kHz,
no ROS; the machine's speed plays no part): per soil, the soil moved per cycle (what the
bucket poured out), each cycle's time, the peak soil force on the bucket, and a picture of
the terrain after the three cycles.  Figures to build/dig/dig.json, the pictures to
build/dig/terrain_<soil>.png (with a design grade in the cut's section: ``--grade HEIGHT
SLOPE``, m and rad, or ``make dig GRADE="HEIGHT SLOPE"``).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))  # lockstep

from backhoe_bag.plot import add_grade_argument, parsed_grade, plot_terrain  # noqa: E402
from backhoe_dynamics.params import soil_names  # noqa: E402
from backhoe_kinematics.trajectory import digging_cycle  # noqa: E402
from lockstep import closed_loop, cycle_spans  # noqa: E402
import numpy as np  # noqa: E402

CYCLES = 3


def dig(material: str) -> dict:
    nominal = digging_cycle().duration
    run = closed_loop(force_delay=0.002, material=material, cycles=CYCLES, until_done=True)
    cycles = []
    for a, b in cycle_spans(run):
        F = np.linalg.norm(run.soil[a:b], axis=1)
        cycles.append({'time_s': float(run.t[b - 1] - run.t[a]),
                       'moved_m3': float(run.dumped[b - 1] - (run.dumped[a - 1] if a else 0.0)),
                       'peak_soil_force_n': float(F.max())})
    return {'soil': material, 'nominal_cycle_s': nominal, 'cycles': cycles,
            'bucket_peak_kg': float(run.load.max()), 'sim': run.sim}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    add_grade_argument(ap)
    grade = parsed_grade(ap, ap.parse_args(argv))
    out = ROOT / 'build' / 'dig'
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for material in soil_names():
        r = dig(material)
        sim = r.pop('sim')
        flat = sim.terrain.points().astype(float)
        flat[:, 2] = sim.params.soil.ground_height
        plot_terrain([flat, sim.terrain.points().astype(float)],
                     out / f'terrain_{material}.png', grade)
        results.append(r)
        for k, c in enumerate(r['cycles'], 1):
            print(f"{material:10s} cycle {k}: {c['moved_m3'] * 1e3:5.1f} L moved in "
                  f"{c['time_s']:4.1f} s ({c['time_s'] / r['nominal_cycle_s']:.2f}x nominal), "
                  f"peak soil force {c['peak_soil_force_n'] / 1e3:4.1f} kN", flush=True)
    (out / 'dig.json').write_text(json.dumps(results, indent=1))
    print(f'dig: figures in {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
