#!/usr/bin/env python3
"""make demo: the suite end to end, as far as it goes today.

Four processes, each started as `ros2 run` starts it: backhoe_dynamics dynamics_sim
(the simulated machine), backhoe_kinematics cylinder_to_joint, backhoe_bag record, and
this script as a scripted operator that drives the report's digging cycle through the
reverse kinematics into cylinder setpoints (until the teleop exists).  At the end it
stops them cleanly, prints the tracking error and how the kinematics node agreed with
the simulator's ground truth, and writes the plots next to the bag.
Everything on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from backhoe_interfaces.msg import BucketState, CylinderCommand  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

import backhoe_kinematics as bk  # noqa: E402
from backhoe_kinematics.trajectory import digging_cycle  # noqa: E402
from ros2run import ros2_run, stop  # noqa: E402


class Operator(Node):
    def __init__(self):
        super().__init__("demo_operator")
        self.pub = self.create_publisher(CylinderCommand, "/backhoe/cylinders/command", 10)
        self.truth, self.measured, self.sim_bucket = {}, {}, []
        key = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)  # noqa: E731
        self.create_subscription(JointState, "/backhoe/sim/joint_states",
                                 lambda m: self.truth.__setitem__(key(m), np.array(m.position)), 100)
        self.create_subscription(JointState, "/backhoe/joint_states",
                                 lambda m: self.measured.__setitem__(key(m), np.array(m.position)), 100)
        self.create_subscription(BucketState, "/backhoe/sim/bucket/state", self.sim_bucket.append, 100)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="bag directory (default build/demo/<time>)")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    ap.add_argument("--rate", type=float, default=50.0, help="setpoint rate, Hz")
    args = ap.parse_args()
    out = args.out or ROOT / "build" / "demo" / datetime.now().strftime("dig_%Y%m%d_%H%M%S")
    out.parent.mkdir(parents=True, exist_ok=True)
    geom = bk.load_geometry("jd47")
    cycle = digging_cycle()
    print(f"demo: digging cycle of {cycle.duration:.1f} s on the simulated JD 47, "
          f"bag {out}, ROS_DOMAIN_ID {args.domain}")

    quiet = dict(domain_id=args.domain, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = {
        "dynamics_sim": ros2_run("backhoe_dynamics", "dynamics_sim", **quiet),
        "cylinder_to_joint": ros2_run("backhoe_kinematics", "cylinder_to_joint", **quiet),
        "record": ros2_run("backhoe_bag", "record", "--ros-args", "-p", f"output:={out}",
                           "-p", "compression:=zstd", domain_id=args.domain,
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True),
    }
    rclpy.init(domain_id=args.domain)
    op = Operator()
    executor = SingleThreadedExecutor()
    executor.add_node(op)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    codes = {}
    try:
        end = time.monotonic() + 30
        while not (op.truth and op.measured and op.pub.get_subscription_count() >= 2):
            if time.monotonic() > end or any(p.poll() is not None for p in procs.values()):
                print("demo: the nodes did not come up", file=sys.stderr)
                return 1
            time.sleep(0.05)
        time.sleep(1.0)  # the recorder finds the topics every 0.5 s
        t = np.arange(0.0, cycle.duration + 1e-9, 1.0 / args.rate)
        p, phi, v = cycle.sample(t)
        theta = bk.reverse_kinematics(geom, p, phi)
        y = bk.joints_to_cylinders(geom, theta)
        yd = np.gradient(y, t, axis=0)
        start = time.perf_counter()
        t_wall0 = time.monotonic()
        phase = None
        for k in range(len(t)):
            ahead = start + t[k] - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
            msg = CylinderCommand()
            msg.length, msg.velocity = y[k].tolist(), yd[k].tolist()
            op.pub.publish(msg)
            if cycle.phase(t[k]) != phase:
                phase = cycle.phase(t[k])
                print(f"  t = {t[k]:5.2f} s  {phase}")
        time.sleep(1.0)
        t_wall1 = time.monotonic()
    finally:
        for name in ("record", "cylinder_to_joint", "dynamics_sim"):
            codes[name] = stop(procs[name])
        executor.shutdown()
        spinner.join(timeout=5)
        op.destroy_node()
        rclpy.try_shutdown()

    # Tracking: the simulator's true tip against the cycle, at the cycle's time.
    tip = np.array([[b.tip_position.x, b.tip_position.y, b.tip_position.z] for b in op.sim_bucket])
    stamps = np.array([b.header.stamp.sec + 1e-9 * b.header.stamp.nanosec for b in op.sim_bucket])
    wall0 = time.time() - (time.monotonic() - t_wall0)
    in_cycle = (stamps >= wall0) & (stamps <= wall0 + cycle.duration)
    target, _, _ = cycle.sample(stamps[in_cycle] - wall0)
    err = np.linalg.norm(tip[in_cycle] - target, axis=1)
    common = sorted(set(op.truth) & set(op.measured))
    agree = max(float(np.max(np.abs(op.truth[k] - op.measured[k]))) for k in common) if common else float("nan")
    force = np.array([np.linalg.norm([b.tip_force.x, b.tip_force.y, b.tip_force.z]) for b in op.sim_bucket])
    print(f"demo: tip tracking over the cycle: RMS {np.sqrt(np.mean(err**2)) * 1000:.1f} mm, "
          f"max {err.max() * 1000:.1f} mm ({in_cycle.sum()} samples)")
    print(f"demo: peak soil force on the bucket {force.max():.0f} N")
    print(f"demo: cylinder_to_joint vs simulator ground truth: max |dtheta| {agree:.2e} rad "
          f"over {len(common)} readings")
    rec_out = procs["record"].stdout.read() if procs["record"].stdout else ""
    print("demo: " + rec_out.strip().replace("\n", "\ndemo: "))
    print(f"demo: exit codes {codes}; session {t_wall1 - t_wall0:.1f} s")
    r = subprocess.run([sys.executable, "-m", "backhoe_bag.plot", str(out)], capture_output=True, text=True)
    print("demo: plots:", " ".join(Path(x).name for x in r.stdout.split()) or r.stderr.strip())
    ok = all(c == 0 for c in codes.values()) and agree < 1e-6 and r.returncode == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
