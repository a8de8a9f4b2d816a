#!/usr/bin/env python3
"""
make stability: a step of the intent at every hand and round trip, lockstep and across processes.

The operator file's softest, usual and stiffest hand, through a link of 0, 50, 100, 200
and 400 ms round trip (backhoe_teleop.link.one_way each way: half the round trip, its
jitter and loss; 0: no link).  Per cell, the stylus' wobble about its running mean
(backhoe_teleop.metrics.step_figures) 5 s after the step, against its goal
(lockstep.unsettled): once in lockstep (tools/lockstep.py, the machine's speed no part)
and once across processes (tools/settle.py: the nodes as ``ros2 run`` starts them, the
link node between them).  Figures to build/stability/stability.json.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import json
import os
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))  # lockstep, settle

from backhoe_teleop.metrics import step_figures  # noqa: E402
from lockstep import hand_range, step_response, Transport, unsettled  # noqa: E402
from settle import steps_across_processes  # noqa: E402

ROUND_TRIPS = (0.0, 0.05, 0.1, 0.2, 0.4)  # s


def _lockstep(stiffness: float, round_trip: float) -> dict:
    run = step_response(stiffness, transport=Transport.through(round_trip) if round_trip > 0
                        else Transport())
    return {**step_figures(run.t, run.stylus), 'stiffness': stiffness,
            'round_trip_s': round_trip}


def _table(title: str, results: list, hands) -> None:
    print(f'{title}: the stylus wobble 5 s after the step, mm RMS (goal < 0.5, not growing)')
    print('| hand \\ round trip | ' + ' | '.join(f'{r * 1e3:.0f} ms' for r in ROUND_TRIPS) + ' |')
    print('|---' * (len(ROUND_TRIPS) + 1) + '|')
    for k in hands:
        cells = []
        for r in ROUND_TRIPS:
            f = next(x for x in results if x['stiffness'] == k and x['round_trip_s'] == r)
            missed = ' NOT met' if unsettled(f) else ''
            cells.append(f"{f['wobble_late_m'] * 1e3:.3f}{missed}")
        print(f'| {k:.0f} N/m | ' + ' | '.join(cells) + ' |', flush=True)


def main() -> int:
    hands = hand_range()
    cells = [(k, r) for k in hands for r in ROUND_TRIPS]
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        lockstep = list(pool.map(_lockstep, *zip(*cells)))
    _table('lockstep', lockstep, hands)
    domain = int(os.environ.get('ROS_DOMAIN_ID', '79'))
    across = [f for r in ROUND_TRIPS for f in steps_across_processes(domain, r, hands)]
    _table('across processes', across, hands)
    out = ROOT / 'build' / 'stability'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'stability.json').write_text(
        json.dumps({'lockstep': lockstep, 'across_processes': across}, indent=2) + '\n')
    return 0 if not any(unsettled(f) for f in lockstep + across) else 1


if __name__ == '__main__':
    sys.exit(main())
