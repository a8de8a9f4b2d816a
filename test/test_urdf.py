"""The robot description: generated from the geometry, the same arm as the model."""
from __future__ import annotations

from pathlib import Path
import re

import backhoe_kinematics as bk
from backhoe_kinematics.rigid_body import BackhoeModel
from backhoe_kinematics.urdf import TIP_LINK, urdf_text
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _poses(geom, n=200, seed=3):
    lo, hi = geom.joint_range
    return np.random.default_rng(seed).uniform(lo, hi, (n, 4))


NUMBER = re.compile(r'-?\d+\.\d+(?:e[-+]?\d+)?')


def same_urdf(a: str, b: str) -> bool:
    """
    Return the same text.

    Numbers equal to 1e-12 relative (NumPy versions round the joint range's last digit
    differently).
    """
    if NUMBER.sub('#', a) != NUMBER.sub('#', b):
        return False
    x, y = (np.array([float(v) for v in NUMBER.findall(t)]) for t in (a, b))
    return x.shape == y.shape and np.allclose(x, y, rtol=1e-12, atol=1e-12)


def test_the_shipped_urdf_is_the_one_the_geometry_generates(geom):
    shipped = ROOT / 'backhoe_kinematics' / 'urdf' / f'{geom.name}.urdf'
    assert same_urdf(shipped.read_text(), urdf_text(geom)), \
        f'{shipped} is stale: python3 -m backhoe_kinematics.urdf backhoe_kinematics/urdf'


def test_the_urdf_is_installed_with_the_package(geom):
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('backhoe_kinematics'))
    assert same_urdf((share / 'urdf' / f'{geom.name}.urdf').read_text(), urdf_text(geom))


def test_pinocchio_of_the_urdf_is_the_arm_and_the_rigid_body(geom, tmp_path):
    import pinocchio as pin

    path = tmp_path / 'arm.urdf'
    path.write_text(urdf_text(geom))
    model = pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -geom.gravity]), np.zeros(3))
    data = model.createData()
    assert [model.names[i] for i in range(1, model.njoints)] == list(bk.JOINT_NAMES)
    tip = model.getFrameId(TIP_LINK)
    rigid = BackhoeModel(geom)
    worst_tip = worst_M = worst_G = 0.0
    for q in _poses(geom):
        pin.framesForwardKinematics(model, data, q)
        p, _ = bk.forward_kinematics(geom, q)
        worst_tip = max(worst_tip, np.max(np.abs(data.oMf[tip].translation - p)))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        M_ref = rigid.mass_matrix(q)
        worst_M = max(worst_M, np.max(np.abs(M - M_ref)) / np.max(np.abs(M_ref)))
        G = pin.computeGeneralizedGravity(model, data, q)
        G_ref = rigid.gravity(q)
        worst_G = max(worst_G, np.max(np.abs(G - G_ref)) / np.max(np.abs(G_ref)))
    assert worst_tip < 1e-9, worst_tip
    assert worst_M < 1e-9, worst_M
    assert worst_G < 1e-9, worst_G
