"""The Lagrangian model of the arm (eqs. 90-111), built with Pinocchio.

M(q) q_dd + V(q, q_d) + G(q) = tau   (eq. 109)

The bodies are the geometry's links: link i's mass, COM (DH frame i, from its origin)
and inertia about the COM (frame-i axes), attached to joint i, whose Pinocchio frame is
the DH frame i-1 turned by theta_i; DH frame i sits at Trans_z(d_i) Trans_x(a_i)
Rot_x(alpha_i) from it (eq. 13).  Gravity is geom.gravity along -z0 (eq. 92).
SI units: q rad, tau N m.
"""
from __future__ import annotations

import numpy as np

from backhoe_kinematics.pinocchio_arm import pinocchio_model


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

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of eq. 100, 4x4 kg m^2 (CRBA; Pinocchio fills the upper triangle)."""
        M = self.pin.crba(self.model, self.data, np.asarray(q, dtype=float))
        return np.triu(M) + np.triu(M, 1).T

    def velocity_terms(self, q, qd) -> np.ndarray:
        """V(q, q_d) of eq. 110: Coriolis and centripetal torques, N m."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        return self.pin.rnea(self.model, self.data, q, qd, np.zeros(4)) - self.gravity(q)

    def gravity(self, q) -> np.ndarray:
        """G(q) of eq. 111, N m."""
        return self.pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)).copy()

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q_dd of eq. 109 (articulated-body algorithm), rad/s^2."""
        return self.pin.aba(self.model, self.data, np.asarray(q, dtype=float),
                            np.asarray(qd, dtype=float), np.asarray(tau, dtype=float)).copy()

    def tip_and_jacobian(self, q) -> tuple:
        """The bucket tip's position (3, m, base frame) and its translational Jacobian
        J_v (3, 4, m/rad): Pinocchio's tip frame, the same point and J as the
        kinematics' forward_kinematics and jacobian (eqs. 13-25), five times cheaper."""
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
        """Kinetic plus potential energy (eqs. 101, 92), J; U = 0 at z0 = 0."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        kinetic = 0.5 * qd @ self.mass_matrix(q) @ qd
        self.pin.centerOfMass(self.model, self.data, q)
        mass = sum(l.mass for l in self.geom.links)
        return float(kinetic + mass * self.geom.gravity * self.data.com[0][2])
