"""
The arm as a rigid body: the Lagrangian model of eqs. 90-111, built with Pinocchio.

M(q) q_dd + V(q, q_d) + G(q) = tau   (eq. 109)

Four revolute-z joints named :data:`~.geometry.JOINT_NAMES`; joint i's frame is the DH
frame i-1 turned by theta_i, and DH frame i sits at Trans_z(d_i) Trans_x(a_i)
Rot_x(alpha_i) from it (eq. 13).  The bodies are the geometry's links: link i's mass,
COM (DH frame i, from its origin) and inertia about the COM (frame-i axes).  Gravity is
geom.gravity along -z0 (eq. 92).  SI units: q rad, tau N m.

Pinocchio is imported when a model is built, so the rest of the machine model runs
without it.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import JOINT_NAMES

_LOWER = np.tril_indices(4, -1)  # M's lower triangle, below the diagonal


def dh_placement(pin, a: float, alpha: float, d: float):
    """
    Return Trans_z(d) Trans_x(a) Rot_x(alpha): DH frame i seen from joint i's frame.

    Joint i's frame is DH frame i-1 turned by theta_i (eq. 13 = Rot_z(theta_i) times
    this).
    """
    rx = np.array([[1.0, 0.0, 0.0],
                   [0.0, math.cos(alpha), -math.sin(alpha)],
                   [0.0, math.sin(alpha), math.cos(alpha)]])
    return pin.SE3(rx, np.array([a, 0.0, d]))


def pinocchio_model(geom, inertias: bool = False):
    """
    Build (model, tip frame id): four revolute-z joints and the tip frame after link 4.

    Each joint is placed at the previous DH link's dh_placement.  With ``inertias`` each
    joint carries its link's mass, COM and inertia (given in DH frame i, so placed by
    its dh_placement): the Lagrangian model's bodies.
    """
    import pinocchio as pin

    model = pin.Model()
    parent, placement = 0, pin.SE3.Identity()
    for i, link in enumerate(geom.links):
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, JOINT_NAMES[i])
        placement = dh_placement(pin, geom.dh.a[i], geom.dh.alpha[i], geom.dh.d[i])
        if inertias:
            body = pin.Inertia(link.mass, np.asarray(link.com, dtype=float),
                               np.asarray(link.inertia, dtype=float))
            model.appendBodyToJoint(parent, placement.act(body), pin.SE3.Identity())
    fid = model.addFrame(pin.Frame('bucket_tip', parent, 0, placement, pin.FrameType.OP_FRAME))
    return model, fid


class BackhoeModel:
    """Pinocchio model of the four links, with the report's M, V, G and forward dynamics."""

    def __init__(self, geom):
        import pinocchio as pin

        self.pin = pin
        self.geom = geom
        model, self.tip_frame = pinocchio_model(geom, inertias=True)
        model.gravity = pin.Motion(np.array([0.0, 0.0, -geom.gravity]), np.zeros(3))
        self.model = model
        self.data = model.createData()
        self._bucket = model.inertias[4].copy()  # the bucket link's own, without a payload
        self._bucket_placement = dh_placement(pin, geom.dh.a[3], geom.dh.alpha[3], geom.dh.d[3])
        self.payload = 0.0  # kg

    def set_payload(self, mass: float, com) -> None:
        """
        Carry a point mass (kg) at com (m, DH frame 4) on the bucket link, or none (0).

        What the bucket holds: M, V, G and the forward dynamics all feel it.
        """
        load = self.pin.Inertia(float(mass), np.asarray(com, dtype=float), np.zeros((3, 3)))
        self.model.inertias[4] = self._bucket + self._bucket_placement.act(load)
        self.payload = float(mass)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of eq. 100, 4x4 kg m^2 (CRBA; Pinocchio fills the upper triangle)."""
        M = self.pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()
        M[_LOWER] = M.T[_LOWER]  # np.triu would cost 4x the CRBA
        return M

    def velocity_terms(self, q, qd) -> np.ndarray:
        """V(q, q_d) of eq. 110: Coriolis and centripetal torques, N m."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        return self.pin.rnea(self.model, self.data, q, qd, np.zeros(4)) - self.gravity(q)

    def gravity(self, q) -> np.ndarray:
        """G(q) of eq. 111, N m."""
        q = np.asarray(q, dtype=float)
        return self.pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q_dd of eq. 109 (articulated-body algorithm), rad/s^2."""
        return self.pin.aba(self.model, self.data, np.asarray(q, dtype=float),
                            np.asarray(qd, dtype=float), np.asarray(tau, dtype=float)).copy()

    def tip_and_jacobian(self, q) -> tuple:
        """
        Return the bucket tip (3, m, base frame) and its translational Jacobian J_v (3, 4).

        Pinocchio's tip frame: the same point and J (m/rad) as the kinematics'
        forward_kinematics and jacobian (eqs. 13-25), and cheaper.
        """
        pin, model, data = self.pin, self.model, self.data
        J = pin.computeFrameJacobian(model, data, np.asarray(q, dtype=float), self.tip_frame,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(model, data, self.tip_frame)
        return data.oMf[self.tip_frame].translation.copy(), J[:3].copy()

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q_d) with V = C q_d and M_dot - 2 C skew-symmetric."""
        return self.pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, dtype=float),
                                              np.asarray(qd, dtype=float)).copy()

    def energy(self, q, qd) -> float:
        """Return the kinetic plus potential energy, J, of eqs. 101 and 92; U = 0 at z0 = 0."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        kinetic = 0.5 * qd @ self.mass_matrix(q) @ qd
        self.pin.centerOfMass(self.model, self.data, q)
        mass = sum(link.mass for link in self.geom.links)
        return float(kinetic + mass * self.geom.gravity * self.data.com[0][2])
