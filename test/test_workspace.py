"""The workspace as its users meet it: what `ros2 run` resolves, and that it starts."""
from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import threading

from conftest import fresh_domain, wait_for
import pytest
from ros2run import executable, ros2_run, stop

ROOT = Path(__file__).resolve().parents[1]


# The README's tools, which finish by themselves; everything else is a node.
TOOLS = {'info', 'plot', 'reindex', 'metrics'}


def readme_commands():
    """
    Every `ros2 run PKG EXE ARGS...` line of the README and the guides in docs/, once.

    For this suite's packages, as written (the lab PC's robot_state_publisher is not on
    these machines).
    """
    found = []
    for page in (ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))):
        for line in page.read_text().splitlines():
            m = re.match(r'\s*ros2 run (backhoe_\w+) (\w+)(.*)$', line)
            if m:
                args = m.group(3).split('#')[0].replace('&', ' ').split()
                command = (m.group(1), m.group(2), tuple(args))
                if command not in found:
                    found.append(command)
    assert found, 'the README names no `ros2 run` executable'
    return found


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    """
    Return a folder where the README's relative paths work.

    bags/<session> of the repository, without writing into the repository (record's
    output).
    """
    d = tmp_path_factory.mktemp('readme')
    (d / 'bags').mkdir()
    for bag in (ROOT / 'bags').iterdir():
        if bag.is_dir():
            (d / 'bags' / bag.name).symlink_to(bag)
    return d


def _its_own(exe: str, line: str) -> bool:
    """Tell whether the program wrote line: an rclpy log line, or one starting with its name."""
    return bool(re.search(r'\[(INFO|WARN|ERROR)\] \[', line)) or line.startswith(f'{exe}:')


# One worker, in the pages' order: a later line may read what an earlier one wrote
# (reindex bags/my_session after record's output:=bags/my_session).
@pytest.mark.parametrize('pkg, exe, args', [
    pytest.param(p, e, a, id=f"{p}-{e}{'-' + '_'.join(a)[:20] if a else ''}",
                 marks=pytest.mark.xdist_group('readme'))
    for p, e, a in readme_commands()])
def test_readme_ros2_run_lines_resolve_and_work(pkg, exe, args, workdir):
    """
    What `ros2 run` resolves exists.

    A node runs (it logs that it is up) until SIGINT and then exits cleanly; a tool finishes
    by itself with status 0.  The lines run in the pages' order in one folder, as a user
    types them.
    """
    path = executable(pkg, exe)
    assert path.is_file() and os.access(path, os.X_OK), path
    proc = ros2_run(pkg, exe, *args, domain_id=fresh_domain(), stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT, text=True, cwd=workdir)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        if exe in TOOLS:
            code = proc.wait(timeout=300)
        else:
            # Up when it says so itself: a line of its log or its own, not the DDS
            # library's (Fast DDS reports a busy shared-memory port as an error line).
            assert wait_for(lambda: any(_its_own(exe, line) for line in lines)
                            or proc.poll() is not None, timeout=120), f'{exe}: silent'
            assert proc.poll() is None, f"{exe} {args} ended by itself:\n{''.join(lines)}"
    finally:
        code = stop(proc)
        reader.join(timeout=30)
    out = ''.join(lines)
    assert code in (0, -signal.SIGINT), f'{exe} {args} exited with {code}:\n{out}'
    assert 'Traceback' not in out, out


def test_environment_keeps_dds_on_loopback():
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
    env_sh = (ROOT / 'env.sh').read_text()
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in env_sh


def test_interfaces_are_generated_with_their_constants():
    from backhoe_interfaces.msg import BucketState, CylinderCommand, CylinderState

    assert (CylinderState.SWING_1, CylinderState.SWING_2, CylinderState.BOOM,
            CylinderState.STICK, CylinderState.BUCKET) == (0, 1, 2, 3, 4)
    m = CylinderState()
    assert len(m.length) == len(m.velocity) == len(m.force) == 5
    c = CylinderCommand()
    assert len(c.length) == len(c.velocity) == 5
    b = BucketState()
    assert hasattr(b, 'tip_force') and hasattr(b, 'bucket_angle')


def test_geometry_files_are_installed_as_share_data():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('backhoe_kinematics'))
    assert (share / 'params' / 'jd47.yaml').is_file()
    assert (share / 'params' / 'bobcat435.yaml').is_file()
    assert (share / 'package.xml').is_file()


def test_bad_geometry_parameter_stops_the_node_with_a_message():
    proc = ros2_run('backhoe_kinematics', 'cylinder_to_joint', '--ros-args', '-p',
                    'geometry:=/nonexistent/machine.yaml', domain_id=fresh_domain(),
                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=20)
    finally:
        stop(proc)
    assert proc.returncode == 2
    assert '/nonexistent/machine.yaml' in out and 'Traceback' not in out
