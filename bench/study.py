#!/usr/bin/env python3
"""
make study: the simulated operators dig the report's cycle in every mode, compared.

The closed loop of tools/lockstep.py (no ROS; the machine's speed plays no part): the hand on
a Touch (backhoe_teleop.hand) in position, rate and hybrid mode, and the rule-based lever
operator (backhoe_teleop.lever_operator) on a gamepad in the ISO and SAE patterns, each
through ``--cycles`` cycles (``make study CYCLES=N``), with a design grade if one is given
(``--grade HEIGHT SLOPE``, ``make study GRADE="H S"``), and at each link delay of
``--links`` (s of round trip, default 0 and 0.1), through the link's delay line
(backhoe_teleop.link.one_way each way: half the round trip, with a jitter and a loss): the
machine's readings to the operator's side, where the teleop and the operator are, and its
commands back; the operator sees the bucket as late as the readings, without the jitter).
Written to study_output/ (replacing the last): study.json and study.md (a row per mode and
delay), cycle_and_soil.png (cycle time and soil per hour) and tip_paths.png (each mode's tip
in the arm's plane against the cycle's path, without a link).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import shutil
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))  # lockstep

from backhoe_bag.plot import add_grade_argument, parsed_grade  # noqa: E402
from backhoe_kinematics.trajectory import digging_cycle  # noqa: E402
from backhoe_teleop import load_teleop_params  # noqa: E402
from backhoe_teleop.metrics import grade_figures  # noqa: E402
from lockstep import closed_loop, cycle_spans, DT, Transport  # noqa: E402
import numpy as np  # noqa: E402

# name -> (the teleop's mode, its lever pattern)
MODES = {'levers iso': ('levers', 'iso'), 'levers sae': ('levers', 'sae'),
         'position': ('position', None), 'rate': ('rate', None), 'hybrid': ('hybrid', None)}
FORCE_DELAY = 0.002  # s, the teleop's force to the device's motor
EVERY = 10  # samples: the figures over the tip path every 10 ms


def path_distance(tips, path) -> np.ndarray:
    """Return each tip's distance (m) to the nearest point of the path (both (n, 3))."""
    out = np.empty(len(tips))
    for a in range(0, len(tips), 500):
        d = np.linalg.norm(tips[a:a + 500, None, :] - path[None, :, :], axis=2)
        out[a:a + 500] = d.min(axis=1)
    return out


def figures(run, cycle, grade) -> dict:
    """Return the mode's figures from one run of N cycles."""
    times = [float(run.t[b - 1] - run.t[a]) for a, b in cycle_spans(run)]
    moved = float(run.dumped[-1])
    duration = float(run.t[-1])
    path = cycle.sample(np.arange(0.0, cycle.duration, EVERY * DT))[0]
    off = path_distance(run.tip[::EVERY], path)
    felt = np.linalg.norm(run.force, axis=1)
    energy = float(np.sum(run.pump_power) * DT)
    out = {'cycles': len(times), 'cycle_time_s': times,
           'cycle_time_mean_s': float(np.mean(times)),
           'soil_moved_l': moved * 1e3, 'soil_per_hour_m3': moved / duration * 3600.0,
           'tip_path_rms_mm': float(np.sqrt(np.mean(off ** 2)) * 1e3),
           'tip_path_max_mm': float(off.max() * 1e3),
           'felt_force_peak_n': float(felt.max()), 'felt_force_mean_n': float(felt.mean()),
           'pump_energy_kj': energy * 1e-3,
           'pump_energy_mj_per_m3': energy / moved * 1e-6 if moved > 0 else None,
           'over_dig_mm': None, 'under_dig_mm': None, 'cut_length_m': None}
    if grade is not None:
        g = grade_figures(run.tip, grade)
        out['over_dig_mm'] = g['over_dig_m'] * 1e3
        out['under_dig_mm'] = None if g['under_dig_m'] is None else g['under_dig_m'] * 1e3
        out['cut_length_m'] = g['cut_length_m']
    return out


def table(results: dict) -> str:
    """Return the Markdown table, a row per mode."""
    rows = ['| mode | link ms | cycle s | soil m^3/h | tip vs path RMS / max mm '
            '| felt force peak / mean N | pump MJ/m^3 | over / under-dig mm (cut m) |',
            '|---|---|---|---|---|---|---|---|']
    for (name, link), f in results.items():
        felt = ('rumble only' if name.startswith('levers')
                else f"{f['felt_force_peak_n']:.2f} / {f['felt_force_mean_n']:.2f}")
        energy, over, under = f['pump_energy_mj_per_m3'], f['over_dig_mm'], f['under_dig_mm']
        energy = '-' if energy is None else f'{energy:.2f}'
        under = '-' if under is None else f"{under:.0f} ({f['cut_length_m']:.2f})"
        over = '-' if over is None else f'{over:.1f} / {under}'
        rows.append(f"| {name} | {link * 1e3:.0f} | {f['cycle_time_mean_s']:.1f} | "
                    f"{f['soil_per_hour_m3']:.2f} | "
                    f"{f['tip_path_rms_mm']:.0f} / {f['tip_path_max_mm']:.0f} | {felt} | "
                    f'{energy} | {over} |')
    return '\n'.join(rows) + '\n'


def plots(results: dict, tips: dict, cycle, out: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = list(MODES)
    links = sorted({link for _, link in results})
    x = np.arange(len(names))
    width = 0.8 / len(links)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for k, link in enumerate(links):
        at = x + (k - (len(links) - 1) / 2) * width
        label = f'link {link * 1e3:.0f} ms'
        a.bar(at, [results[n, link]['cycle_time_mean_s'] for n in names], width, label=label)
        b.bar(at, [results[n, link]['soil_per_hour_m3'] for n in names], width, label=label)
    a.axhline(cycle.duration, color='k', lw=0.8, ls='--', label='nominal')
    a.set_ylabel('cycle time (s)')
    b.set_ylabel('soil moved (m$^3$/h)')
    for ax in (a, b):
        ax.set_xticks(x, names, rotation=30)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'cycle_and_soil.png', dpi=110)
    plt.close(fig)
    path = cycle.sample(np.arange(0.0, cycle.duration, EVERY * DT))[0]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(np.hypot(path[:, 0], path[:, 1]), path[:, 2], 'k--', lw=1.5, label="the cycle's path")
    for name in names:
        tip = tips[name]  # at the shortest link
        ax.plot(np.hypot(tip[:, 0], tip[:, 1]), tip[:, 2], lw=0.9, label=name)
    ax.set_xlabel('reach from the swing axis (m)')
    ax.set_ylabel('tip height (m)')
    ax.set_aspect('equal')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'tip_paths.png', dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--cycles', type=int, default=2, help='cycles per mode (default 2)')
    ap.add_argument('--links', type=float, nargs='+', default=[0.0, 0.1], metavar='S',
                    help="the link's round-trip delays to run at (s; default 0 0.1)")
    add_grade_argument(ap)
    args = ap.parse_args(argv)
    grade = parsed_grade(ap, args)
    if args.cycles < 1:
        ap.error('--cycles must be at least 1')
    if not all(0.0 <= d <= 1.0 for d in args.links):
        ap.error('--links: each round trip within 0 to 1 s')
    base = load_teleop_params('touch_jd47')
    if grade is not None:
        base = dataclasses.replace(base, grade_enabled=True, grade_height=grade.height,
                                   grade_slope=grade.slope)
    cycle = digging_cycle()
    results, tips = {}, {}
    for link in args.links:
        way = Transport.through(link)
        for name, (mode, pattern) in MODES.items():
            tp = base if pattern is None else dataclasses.replace(base, lever_pattern=pattern)
            run = closed_loop(force_delay=FORCE_DELAY, teleop=tp, mode=mode,
                              cycles=args.cycles, until_done=True, transport=way,
                              duration=3.0 * args.cycles * cycle.duration)
            f = results[name, link] = figures(run, cycle, grade)
            if link == min(args.links):
                tips[name] = run.tip[::EVERY]
            print(f"{name:10s}, link {link * 1e3:3.0f} ms: {f['cycles']} cycles of "
                  f"{f['cycle_time_mean_s']:.1f} s, {f['soil_moved_l']:.0f} L "
                  f"({f['soil_per_hour_m3']:.2f} m^3/h), tip vs path RMS "
                  f"{f['tip_path_rms_mm']:.0f} mm", flush=True)
    out = ROOT / 'study_output'
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    meta = {'cycles': args.cycles, 'force_delay_s': FORCE_DELAY, 'links_s': args.links,
            'grade': None if grade is None else grade._asdict(),
            'nominal_cycle_s': cycle.duration}
    rows = [{'mode': name, 'link_s': link, **f} for (name, link), f in results.items()]
    (out / 'study.json').write_text(json.dumps({'study': meta, 'runs': rows}, indent=1))
    (out / 'study.md').write_text(table(results))
    plots(results, tips, cycle, out)
    print(table(results), end='')
    print(f'study: written to {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
