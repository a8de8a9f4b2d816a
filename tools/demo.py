"""make demo: the suite end to end, as far as it goes today.

Five processes, each started as `ros2 run` starts it: backhoe_dynamics dynamics_sim
(the simulated machine), backhoe_kinematics cylinder_to_joint, backhoe_teleop teleop,
backhoe_bag record, and backhoe_teleop haptic_player, the operator stand-in that
digs the report's cycle through a simulated hand on the stylus (the loop closed: it
feels the force fed back).  At the end it stops them cleanly, prints the session's
figures from the bag (``backhoe_bag metrics``: tracking, cycle time, force, passivity)
and how the kinematics node agreed with the simulator's ground truth, and writes the
plots next to the bag.
Everything goes under demo_output/ (the bag in demo_output/bag/, the plots beside it),
replacing the last run's.  Ctrl-C at any moment stops every process cleanly; the bag
it leaves reads.  Everything on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from backhoe_interfaces.msg import BucketState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ros2run import ros2_run, stop  # noqa: E402


class Observer(Node):
    def __init__(self):
        super().__init__("demo_observer")
        self.truth, self.measured, self.sim_bucket = {}, {}, 0
        key = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)  # noqa: E731
        self.create_subscription(JointState, "/backhoe/sim/joint_states",
                                 lambda m: self.truth.__setitem__(key(m), np.array(m.position)), 100)
        self.create_subscription(JointState, "/backhoe/joint_states",
                                 lambda m: self.measured.__setitem__(key(m), np.array(m.position)), 100)
        self.create_subscription(BucketState, "/backhoe/sim/bucket/state", self.on_bucket, 100)

    def on_bucket(self, _msg) -> None:
        self.sim_bucket += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "demo_output",
                    help="output directory, replaced (default demo_output/)")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "77")))
    ap.add_argument("--stylus-rate", type=float, default=250.0,
                    help="haptic_player rate, Hz (the device's is 1 kHz; 250 leaves a 2-core "
                         "machine enough for the 1 kHz physics)")
    ap.add_argument("--sensor-rate", type=float, default=200.0,
                    help="dynamics_sim publish rate, Hz (its default is 500)")
    ap.add_argument("--force-delay", type=float,
                    default=float(os.environ.get("DELAY", "-1")),
                    help="s from the teleop's force to the simulated device's motor, added "
                         "to DDS's (env DELAY; default the operator file's)")
    ap.add_argument("--mode", choices=("position", "rate"),
                    default=os.environ.get("MODE", "position"),
                    help="the teleop's mapping mode, and the operator's (env MODE)")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    args.out.mkdir(parents=True)
    out = args.out / "bag"
    print(f"demo: one digging cycle on the simulated JD 47 through the haptic teleop "
          f"({args.mode} mode), bag {out}, ROS_DOMAIN_ID {args.domain}")
    quiet = dict(domain_id=args.domain, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = {
        "dynamics_sim": ros2_run("backhoe_dynamics", "dynamics_sim", "--ros-args", "-p",
                                 f"publish_rate:={args.sensor_rate}", **quiet),
        "cylinder_to_joint": ros2_run("backhoe_kinematics", "cylinder_to_joint", **quiet),
        "teleop": ros2_run("backhoe_teleop", "teleop", "--ros-args", "-p", f"mode:={args.mode}",
                           **quiet),
        "record": ros2_run("backhoe_bag", "record", "--ros-args", "-p", f"output:={out}",
                           "-p", "compression:=zstd", domain_id=args.domain,
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True),
    }
    rclpy.init(domain_id=args.domain)
    obs = Observer()
    executor = SingleThreadedExecutor()
    executor.add_node(obs)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    codes, interrupted = {}, False
    try:
        # Up when the machine's state and joints flow and the recorder subscribes them
        # (it looks for topics twice a second); generous limits, for a first start that
        # compiles the simulator's kernels on a busy machine.
        recorded = ("/backhoe/cylinders/state", "/backhoe/joint_states")
        if not _wait(lambda: obs.truth and obs.measured and all(
                any(i.node_name == "backhoe_record" for i in obs.get_subscriptions_info_by_topic(t))
                for t in recorded), procs, 120):
            print("demo: the nodes did not come up", file=sys.stderr)
            return 1
        procs["haptic_player"] = ros2_run("backhoe_teleop", "haptic_player", "--ros-args", "-p",
                                          f"rate:={args.stylus_rate}", "-p",
                                          f"mode:={args.mode}", "-p",
                                          f"force_delay:={args.force_delay}", **quiet)
        codes["haptic_player"] = procs["haptic_player"].wait(timeout=300)
        n = obs.sim_bucket  # the machine's last moves, then stop
        nodes = {k: v for k, v in procs.items() if k != "haptic_player"}
        _wait(lambda: obs.sim_bucket > n + 50, nodes, 30)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for name in ("haptic_player", "record", "teleop", "cylinder_to_joint", "dynamics_sim"):
            if name in procs:
                codes[name] = stop(procs[name])
        executor.shutdown()
        spinner.join(timeout=5)
        obs.destroy_node()
        rclpy.try_shutdown()

    common = sorted(set(obs.truth) & set(obs.measured))
    agree = max(float(np.max(np.abs(obs.truth[k] - obs.measured[k]))) for k in common) if common else float("nan")
    print(f"demo: cylinder_to_joint vs simulator ground truth: max |dtheta| {agree:.2e} rad "
          f"over {len(common)} readings")
    rec_out = procs["record"].stdout.read() if procs["record"].stdout else ""
    print("demo: " + rec_out.strip().replace("\n", "\ndemo: "))
    print(f"demo: exit codes {codes}")
    r = subprocess.run([sys.executable, "-m", "backhoe_bag.plot", str(out), "--out", str(args.out)],
                       capture_output=True, text=True)
    print("demo: plots:", " ".join(Path(x).name for x in r.stdout.split()) or r.stderr.strip())
    m = subprocess.run([sys.executable, "-m", "backhoe_bag.metrics", str(out), "--json",
                        str(args.out / "metrics.json")], capture_output=True, text=True)
    print("demo: " + (m.stdout.strip() or m.stderr.strip()).replace("\n", "\ndemo: "))
    if interrupted:
        print("demo: interrupted; every process stopped, the bag is closed")
        return 130
    ok = all(c == 0 for c in codes.values()) and agree < 1e-6 and r.returncode == 0 and m.returncode == 0
    return 0 if ok else 1


def _wait(condition, procs, timeout: float) -> bool:
    """Wait until condition() holds (True), a process ends or timeout s pass (False)."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end or any(p.poll() is not None for p in procs.values()):
            return False
        time.sleep(0.05)
    return True


if __name__ == "__main__":
    sys.exit(main())
