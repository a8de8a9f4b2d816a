#!/usr/bin/env python3
"""make demo: the suite end to end, as far as it goes today.

Starts `ros2 run backhoe_kinematics cylinder_to_joint` as its own process, plays the
report's digging cycle as cylinder-sensor readings (reverse kinematics -> cylinder
lengths, 500 Hz, paced to wall time) and checks what the node makes of them: messages
lost, tip-tracking error against the cycle, latency sensor -> bucket state, and the
node's diagnostics.  Everything on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from backhoe_interfaces.msg import BucketState, CylinderState  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402

import backhoe_kinematics as bk  # noqa: E402
from backhoe_kinematics.trajectory import digging_cycle  # noqa: E402
from ros2run import ros2_run, stop  # noqa: E402


class Player(Node):
    def __init__(self):
        super().__init__("demo_player")
        self.pub = self.create_publisher(CylinderState, "/backhoe/cylinders/state", 100)
        self.got = {}
        self.diag = None
        self.create_subscription(BucketState, "/backhoe/bucket/state", self.on_bucket, 100)
        self.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: setattr(self, "diag", m.status[0]), 10)

    def on_bucket(self, msg):
        k = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.got[k] = (time.perf_counter_ns(), msg)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--geometry", default="jd47")
    ap.add_argument("--rate", type=float, default=500.0, help="sensor rate, Hz")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    args = ap.parse_args()

    geom = bk.load_geometry(args.geometry)
    scale = 1.0 if args.geometry == "jd47" else float(geom.dh.a.sum() / bk.load_geometry("jd47").dh.a.sum())
    cycle = digging_cycle(scale)
    t = np.arange(0.0, cycle.duration, 1.0 / args.rate)
    p, phi, _ = cycle.sample(t)
    theta = bk.reverse_kinematics(geom, p, phi)
    y = bk.joints_to_cylinders(geom, theta)
    ydot = np.gradient(y, t, axis=0)
    print(f"demo: {args.geometry}, digging cycle {cycle.duration:.1f} s, {len(t)} readings at "
          f"{args.rate:g} Hz, ROS_DOMAIN_ID {args.domain}")

    node_proc = ros2_run("backhoe_kinematics", "cylinder_to_joint", "--ros-args", "-p",
                         f"geometry:={args.geometry}", domain_id=args.domain)
    rclpy.init(domain_id=args.domain)
    player = Player()
    try:
        end = time.monotonic() + 20.0
        while player.pub.get_subscription_count() == 0 or player.count_publishers("/backhoe/bucket/state") == 0:
            rclpy.spin_once(player, timeout_sec=0.05)
            if time.monotonic() > end or node_proc.poll() is not None:
                print("demo: cylinder_to_joint did not come up", file=sys.stderr)
                return 1
        time.sleep(0.3)  # let the node's publishers match our subscriptions too
        executor = SingleThreadedExecutor()
        executor.add_node(player)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        sent = {}
        period = 1.0 / args.rate
        start = time.perf_counter()
        phase = None
        for k in range(len(t)):
            ahead = start + k * period - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
            msg = CylinderState()
            stamp_ns = 1_000_000_000 + k  # a unique key per reading
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            msg.header.frame_id = "backhoe_base"
            msg.length, msg.velocity = y[k].tolist(), ydot[k].tolist()
            sent[stamp_ns] = (time.perf_counter_ns(), k)
            player.pub.publish(msg)
            if cycle.phase(t[k]) != phase:
                phase = cycle.phase(t[k])
                print(f"  t = {t[k]:5.2f} s  {phase}")
        end = time.monotonic() + 2.0
        while len(player.got) < len(sent) and time.monotonic() < end:
            time.sleep(0.01)
        executor.shutdown()
        spinner.join(timeout=5)
    finally:
        player.destroy_node()
        rclpy.try_shutdown()
        code = stop(node_proc)

    lat, err = [], []
    for key, (t_sent, k) in sent.items():
        if key in player.got:
            t_got, msg = player.got[key]
            lat.append((t_got - t_sent) * 1e-6)
            tip = np.array([msg.tip_position.x, msg.tip_position.y, msg.tip_position.z])
            err.append(np.linalg.norm(tip - p[k]))
    lost = len(sent) - len(lat)
    missing = sorted(sent[key][1] for key in sent if key not in player.got)
    if missing:
        print(f"demo: readings lost: {missing[:10]}{' ...' if len(missing) > 10 else ''}")
    lat = np.array(lat)
    print(f"demo: sent {len(sent)}, bucket states back {len(lat)}, lost {lost}")
    if len(lat):
        print(f"demo: tip vs the digging cycle: max error {max(err):.2e} m")
        print(f"demo: latency sensor -> bucket state across processes: p50 {np.percentile(lat, 50):.2f} ms, "
              f"p99 {np.percentile(lat, 99):.2f} ms")
    if player.diag is not None:
        vals = {kv.key: kv.value for kv in player.diag.values}
        print(f"demo: node diagnostics: level {player.diag.level[0] if isinstance(player.diag.level, bytes) else player.diag.level}"
              f" '{player.diag.message}', received {vals.get('received')}, published {vals.get('published')}")
    print(f"demo: cylinder_to_joint exited with {code}")
    return 0 if (len(lat) and lost == 0 and max(err) < 1e-9 and code == 0) else 1


if __name__ == "__main__":
    sys.exit(main())
