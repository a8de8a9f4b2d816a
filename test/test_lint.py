"""ROS 2's linters over the packages, the tests, the bench and the tools (line length 99)."""
from __future__ import annotations

from pathlib import Path
import shutil
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('backhoe_ros', 'backhoe_kinematics', 'backhoe_dynamics', 'backhoe_teleop',
            'backhoe_bag')
# The code around them, under the same rules.
AROUND = ('test', 'bench', 'tools')


@pytest.mark.parametrize('tool', ['ament_flake8', 'ament_pep257'])
def test_the_packages_and_the_code_around_them_are_lint_clean(tool):
    exe = shutil.which(tool)
    assert exe, f'{tool} is not installed (tools/requirements-py.txt)'
    out = subprocess.run([exe, *(str(ROOT / p) for p in PACKAGES + AROUND)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
