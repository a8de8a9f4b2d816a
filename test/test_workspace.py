"""The workspace as its users meet it: what `ros2 run` resolves, and that it starts."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from ros2run import executable, ros2_run, stop  # noqa: E402


def readme_executables():
    text = (ROOT / "README.md").read_text()
    found = sorted(set(re.findall(r"ros2 run (\w+) (\w+)", text)))
    assert found, "the README names no `ros2 run` executable"
    return found


@pytest.mark.parametrize("pkg, exe", readme_executables())
def test_ros2_run_resolves_and_starts(pkg, exe):
    path = executable(pkg, exe)
    assert path.is_file() and os.access(path, os.X_OK), path
    proc = ros2_run(pkg, exe, domain_id=200 + os.getpid() % 20, stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(3.0)
        assert proc.poll() is None, f"{exe} exited early:\n{proc.stdout.read()}"
    finally:
        code = stop(proc)
        out = proc.stdout.read()
    assert code in (0, -signal.SIGINT), f"{exe} exited with {code}:\n{out}"
    assert "Traceback" not in out, out


def test_environment_keeps_dds_on_loopback():
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    env_sh = (ROOT / "env.sh").read_text()
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in env_sh


def test_interfaces_are_generated_with_their_constants():
    from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState

    assert (CylinderState.SWING_1, CylinderState.SWING_2, CylinderState.BOOM,
            CylinderState.STICK, CylinderState.BUCKET) == (0, 1, 2, 3, 4)
    m = CylinderState()
    assert len(m.length) == len(m.velocity) == len(m.force) == 5
    c = CylinderCommand()
    assert len(c.length) == len(c.velocity) == 5
    b = BucketState()
    assert hasattr(b, "tip_force") and hasattr(b, "bucket_angle")


def test_geometry_files_are_installed_as_share_data():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("backhoe_kinematics"))
    assert (share / "params" / "jd47.yaml").is_file()
    assert (share / "params" / "bobcat435.yaml").is_file()
    assert (share / "package.xml").is_file()


def test_bad_geometry_parameter_stops_the_node_with_a_message():
    proc = ros2_run("backhoe_kinematics", "cylinder_to_joint", "--ros-args", "-p",
                    "geometry:=/nonexistent/machine.yaml", domain_id=220,
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=20)
    finally:
        stop(proc)
    assert proc.returncode == 2
    assert "/nonexistent/machine.yaml" in out and "Traceback" not in out
