"""The arm of Table 1 as a Pinocchio model (needs `pin`).

Used to check forward_kinematics against an independent implementation and to
benchmark against it, and, with the links' inertias, as backhoe_dynamics' Lagrangian
model.  Pinocchio is imported here only, so the rest of the package
runs without it.
"""
from __future__ import annotations

import math

import numpy as np


def dh_placement(pin, a: float, alpha: float, d: float):
    """Trans_z(d) Trans_x(a) Rot_x(alpha): DH frame i seen from the frame of joint i,
    which is DH frame i-1 turned by theta_i (eq. 13 = Rot_z(theta_i) times this)."""
    rx = np.array([[1.0, 0.0, 0.0],
                   [0.0, math.cos(alpha), -math.sin(alpha)],
                   [0.0, math.sin(alpha), math.cos(alpha)]])
    return pin.SE3(rx, np.array([a, 0.0, d]))


def pinocchio_model(geom, inertias: bool = False):
    """(model, tip frame id): four revolute-z joints, each placed at the previous DH
    link's dh_placement, the tip frame after link 4.  With ``inertias`` each joint carries
    its link's mass, COM and inertia (given in DH frame i, so placed by its
    dh_placement): the Lagrangian model's bodies."""
    import pinocchio as pin

    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, link in enumerate(geom.links):
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"{link.name}_joint")
        placement = dh_placement(pin, geom.dh.a[i], geom.dh.alpha[i], geom.dh.d[i])
        if inertias:
            body = pin.Inertia(link.mass, np.asarray(link.com, dtype=float),
                               np.asarray(link.inertia, dtype=float))
            model.appendBodyToJoint(parent, placement.act(body), pin.SE3.Identity())
    fid = model.addFrame(pin.Frame("bucket_tip", parent, 0, placement, pin.FrameType.OP_FRAME))
    return model, fid
