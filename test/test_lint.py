"""ROS 2's linters over the packages, with ROS 2's own configuration (line length 99)."""
from __future__ import annotations

from pathlib import Path
import shutil
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('backhoe_ros', 'backhoe_kinematics', 'backhoe_dynamics', 'backhoe_teleop',
            'backhoe_bag')


@pytest.mark.parametrize('tool', ['ament_flake8', 'ament_pep257'])
def test_the_packages_are_lint_clean(tool):
    exe = shutil.which(tool)
    assert exe, f'{tool} is not installed (tools/requirements-py.txt)'
    out = subprocess.run([exe, *(str(ROOT / p) for p in PACKAGES)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
