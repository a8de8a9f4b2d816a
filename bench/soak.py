#!/usr/bin/env python3
"""
make soak: the closed loop for an hour, recorded, then the bag replayed and plotted.

dynamics_sim, cylinder_to_joint, teleop, record and haptic_player (the digging cycle on
repeat), each as `ros2 run` starts it, for --minutes of wall time (60), the stylus at
--stylus-rate and the readings at --sensor-rate (env STYLUS_RATE, SENSOR_RATE: the
device's are 1000 and 500 Hz; by default the demo's).  The loop runs in real time: the
teleop and the player keep the wall clock, so the simulator cannot run faster than they
do.  A monitor in this process checks every message -- no NaN, every setpoint inside the
strokes, no force above the device's -- and reports, for the first, middle and last
window of --window s, the latencies (cylinder state stamp -> joint state heard here;
stylus pose stamp -> command and -> force heard here, each stamped with the pose it
answers; p50 and p99), each process' resident memory and share of a core.  At the end:
the recorder's losses, then the hour's bag replayed (--replay-rate times real time) and
plotted, with the peak resident memory of each.  Figures to build/soak/soak.json; the bag
and plots in build/soak/.  Everything on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import threading
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tools'))

from backhoe_interfaces.msg import CylinderCommand, CylinderState  # noqa: E402
import backhoe_kinematics as bk  # noqa: E402
from backhoe_ros.names import (CYLINDER_COMMAND, CYLINDER_STATE, FORCE_FEEDBACK,  # noqa: E402
                               JOINT_STATES)
from backhoe_teleop import load_teleop_params  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from ros2run import add_rate_arguments, loop_nodes, processes_cpu_s, ros2_run, stop  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


def _stamp(m) -> float:
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


class Monitor(Node):
    """Checks every message; latencies kept per window."""

    def __init__(self, geom, max_force):
        super().__init__('soak_monitor')
        self.lo, self.hi = geom.cylinders.min_length, geom.cylinders.max_length
        self.max_force = max_force
        self.lock = threading.Lock()
        self.kin, self.tel, self.frc = [], [], []  # latencies of the window, s
        self.counts = {'commands': 0, 'states': 0, 'joint_states': 0, 'forces': 0}
        self.faults = {'nan': 0, 'setpoint_outside_strokes': 0, 'force_above_limit': 0}
        self.create_subscription(CylinderCommand, CYLINDER_COMMAND.root, self.on_cmd, 100)
        self.create_subscription(CylinderState, CYLINDER_STATE.root, self.on_state, 100)
        self.create_subscription(JointState, JOINT_STATES.root, self.on_joints, 100)
        self.create_subscription(WrenchStamped, FORCE_FEEDBACK.root, self.on_force, 100)

    def on_cmd(self, m):
        y = np.array(m.length)
        with self.lock:
            self.counts['commands'] += 1
            self.tel.append(time.time() - _stamp(m))
            if not np.all(np.isfinite(y)) or not np.all(np.isfinite(m.velocity)):
                self.faults['nan'] += 1
            elif np.any(y < self.lo) or np.any(y > self.hi):
                self.faults['setpoint_outside_strokes'] += 1

    def on_state(self, m):
        with self.lock:
            self.counts['states'] += 1
            if not all(map(math.isfinite, [*m.length, *m.velocity, *m.force])):
                self.faults['nan'] += 1

    def on_joints(self, m):
        with self.lock:
            self.counts['joint_states'] += 1
            self.kin.append(time.time() - _stamp(m))
            if not all(map(math.isfinite, [*m.position, *m.velocity, *m.effort])):
                self.faults['nan'] += 1

    def on_force(self, m):
        f = m.wrench.force
        with self.lock:
            self.counts['forces'] += 1
            self.frc.append(time.time() - _stamp(m))
            if not all(map(math.isfinite, (f.x, f.y, f.z))):
                self.faults['nan'] += 1
            elif math.sqrt(f.x**2 + f.y**2 + f.z**2) > self.max_force + 1e-9:
                self.faults['force_above_limit'] += 1

    def window(self) -> dict:
        """Return the window's latency figures (ms), and start a fresh window."""
        with self.lock:
            kin, tel, frc = self.kin, self.tel, self.frc
            self.kin, self.tel, self.frc = [], [], []

        def pct(x):
            return ({'p50': round(float(np.percentile(x, 50)) * 1e3, 2),
                     'p99': round(float(np.percentile(x, 99)) * 1e3, 2), 'n': len(x)}
                    if x else {'p50': None, 'p99': None, 'n': 0})
        return {'state_to_joints_ms': pct(kin), 'pose_to_command_ms': pct(tel),
                'pose_to_force_ms': pct(frc)}


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        return None
    return None


def run_measured(cmd: list, domain: int) -> tuple:
    """Run a command to its end: (exit status, peak resident memory MB, seconds)."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                                     ROS_DOMAIN_ID=str(domain)))
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, round(usage.ru_maxrss / 1024, 1), round(time.monotonic() - t0, 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, default=60.0)
    ap.add_argument('--window', type=float, default=60.0, help='s of each latency window')
    ap.add_argument('--replay-rate', type=float, default=20.0)
    ap.add_argument('--out', type=Path, default=ROOT / 'build' / 'soak')
    ap.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '78')))
    add_rate_arguments(ap)
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    bag = args.out / 'bag'
    geom = bk.load_geometry('jd47')
    quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    procs = loop_nodes(args.domain, args.sensor_rate, **quiet)
    procs['record'] = ros2_run('backhoe_bag', 'record', '--ros-args', '-p', f'output:={bag}',
                               '-p', 'compression:=zstd', domain_id=args.domain,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    procs['haptic_player'] = ros2_run('backhoe_teleop', 'haptic_player', '--ros-args', '-p',
                                      f'rate:={args.stylus_rate}', '-p', 'loop:=true',
                                      domain_id=args.domain, **quiet)
    rclpy.init(domain_id=args.domain)
    mon = Monitor(geom, load_teleop_params('touch_jd47').max_force)
    executor = SingleThreadedExecutor()
    executor.add_node(mon)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    windows, codes, died = [], {}, None
    try:
        end = time.monotonic() + 300
        while mon.counts['commands'] < 100:  # up: the loop is closed
            if time.monotonic() > end:
                print('soak: the loop did not close', file=sys.stderr)
                return 1
            time.sleep(0.1)
        mon.window()
        t_start = last_t = time.monotonic()
        last_cpu = processes_cpu_s(procs)
        t_end = t_start + args.minutes * 60
        next_window = t_start + args.window
        while time.monotonic() < t_end:
            time.sleep(min(1.0, max(0.0, next_window - time.monotonic())))
            died = next((n for n, p in procs.items() if p.poll() is not None), None)
            if died:
                print(f'soak: {died} exited with {procs[died].returncode}', file=sys.stderr)
                break
            if time.monotonic() >= next_window:
                w = mon.window()
                w['minute'] = round((time.monotonic() - t_start) / 60, 1)
                w['rss_mb'] = {n: rss_mb(p.pid) for n, p in procs.items()}
                now, cpu = time.monotonic(), processes_cpu_s(procs)
                w['cpu_share'] = {n: round((cpu[n] - last_cpu[n]) / (now - last_t), 3)
                                  for n in procs}
                last_t, last_cpu = now, cpu
                windows.append(w)
                next_window += args.window
                print(f"soak: {w['minute']:5.1f} min  "
                      f"kin p99 {w['state_to_joints_ms']['p99']} ms  "
                      f"teleop p99 {w['pose_to_command_ms']['p99']} ms  "
                      f"force p99 {w['pose_to_force_ms']['p99']} ms  rss {w['rss_mb']}  "
                      f"cpu {w['cpu_share']}",
                      flush=True)
    except KeyboardInterrupt:
        print('soak: interrupted', file=sys.stderr)
    finally:
        for name in ('haptic_player', 'record', 'teleop', 'cylinder_to_joint', 'dynamics_sim'):
            codes[name] = stop(procs[name])
        executor.shutdown()
        spinner.join(timeout=5)
        mon.destroy_node()
        rclpy.try_shutdown()
    rec_out = procs['record'].stdout.read() if procs['record'].stdout else ''
    lost = [int(x.split()[-1]) for x in rec_out.splitlines() if x.strip().startswith('lost')]
    replay = run_measured([sys.executable, '-m', 'backhoe_bag.replay', str(bag), '--rate',
                           str(args.replay_rate), '--wait', '0'], args.domain)
    plot = run_measured([sys.executable, '-m', 'backhoe_bag.plot', str(bag), '--out',
                         str(args.out / 'plots')], args.domain)
    bag_mb = round(sum(f.stat().st_size for f in bag.glob('*.mcap')) / 2**20, 1)
    ends = sorted({0, len(windows) // 2, len(windows) - 1}) if windows else []
    picked = [windows[i] for i in ends]
    report = {'minutes': args.minutes, 'stylus_rate_hz': args.stylus_rate,
              'sensor_rate_hz': args.sensor_rate, 'windows': windows, 'start_middle_end': picked,
              'counts': mon.counts, 'faults': mon.faults,
              'recorder_lost': lost[0] if lost else None,
              'exit_codes': codes, 'bag_mb': bag_mb,
              'replay': {'status': replay[0], 'peak_rss_mb': replay[1], 'seconds': replay[2]},
              'plot': {'status': plot[0], 'peak_rss_mb': plot[1], 'seconds': plot[2]}}
    (args.out / 'soak.json').write_text(json.dumps(report, indent=1))
    print(json.dumps({k: v for k, v in report.items() if k != 'windows'}, indent=1))
    ok = (died is None and not any(mon.faults.values()) and report['recorder_lost'] == 0
          and all(c == 0 for c in codes.values()) and replay[0] == 0 and plot[0] == 0)
    print(f"soak: {'passed' if ok else 'FAILED'}; figures in {args.out / 'soak.json'}")
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
