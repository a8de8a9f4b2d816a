"""
The machine's geometry: DH parameters, the linkage dimensions, cylinders, link masses.

One :class:`Geometry` is loaded once from a parameter file (YAML, SI units) and passed
to every function of the suite; nothing here is global.  The parameter files hold every
number in SI with its source; the inch and pound data of the report and of the public
machine data are converted there, once, never in code.

Conventions (the report's, Frankel "Backhoe Kinematics & Dynamics"):

* DH frames of Table 1: frame 0 at the swing pivot, z0 up; x1 horizontal along the arm,
  y1 = z0 (alpha_1 = 90 deg); z1 = z2 = z3 are the parallel boom, stick and bucket axes.
  Frame i sits at the distal joint O_i of link i, x_i along O_{i-1} -> O_i.
* Joint angles are the DH theta of Table 1 in the branch the report's equations give:
  theta_1 in (-pi/2, pi/2), theta_2 in (-pi, pi), theta_3 in (pi, 2 pi) (eq. 6, 24),
  theta_4 in (pi, 3 pi) (eq. 12, 25).
* An angle theta_xyz is the report's angle at point y between the rays y->x and y->z,
  with the sense the report's figures use: rotating the ray y->z by +theta_xyz about the
  DH joint axis gives the ray y->x.  The dimensions are the report's scalars r_xy and
  theta_xyz; the loader turns them into pin coordinates in the link frames.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
import math

import numpy as np

CYLINDER_NAMES = ('swing_1', 'swing_2', 'boom', 'stick', 'bucket')
LINK_NAMES = ('swing', 'boom', 'stick', 'bucket')
# The joints' names: JointState, the URDF and the Pinocchio models use these.
JOINT_NAMES = tuple(f'{n}_joint' for n in LINK_NAMES)


@dataclass(frozen=True)
class DH:
    """Table 1: link lengths a (m), twists alpha (rad), offsets d (m), arrays of 4."""

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray


@dataclass(frozen=True)
class Link:
    """
    Mass properties of link i in DH frame i.

    mass (kg), com (m, from frame i's origin), inertia (kg m^2, about the COM, frame-i
    axes).
    """

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Cylinders:
    """
    Five cylinders in the message order (y_c(1..5)).

    Lengths pin to pin (m), bore and rod diameters (m), relief pressure (Pa), and how far
    past each stroke end (m) the length sensors read (a rod pressed into its end stop).
    """

    names: tuple
    min_length: np.ndarray
    max_length: np.ndarray
    bore: np.ndarray
    rod: np.ndarray
    relief_pressure: float
    sensor_overrange: float

    @cached_property
    def min_lengths(self) -> tuple:
        """min_length as plain floats (the one-sample fast path)."""
        return tuple(float(v) for v in self.min_length)

    @cached_property
    def max_lengths(self) -> tuple:
        return tuple(float(v) for v in self.max_length)

    @property
    def sensor_range(self) -> tuple:
        """(lowest, highest) length the sensors read (5, m): the strokes and the overrange."""
        return self.min_length - self.sensor_overrange, self.max_length + self.sensor_overrange

    @property
    def area_head(self) -> np.ndarray:
        """Piston (cap-end) area, m^2."""
        return math.pi / 4.0 * self.bore**2

    @property
    def area_rod(self) -> np.ndarray:
        """Annulus (rod-end) area, m^2."""
        return math.pi / 4.0 * (self.bore**2 - self.rod**2)


@dataclass(frozen=True)
class Linkage:
    """
    The report's constant dimensions (m, rad) and the pins they put in the link frames.

    Swing (Fig. 4, top view): base pins J = (-r_0M, -r_JM), J' = (-r_0M, +r_JM) in the
    base frame; swing-link pins K = r_QK x1 + p_1K_z z1 and K' = r_QK x1 - p_1K_z z1.
    Boom (Fig. 5): A on link 1, B on the boom. Stick (Fig. 6): C on the boom, D on the
    stick.  Bucket (Fig. 7): E and F on the stick, the links FH and GH meet the bucket
    cylinder at H, G on the bucket.  ``sense`` is +1 for the report's arrangement
    (eqs. 4, 6 as printed) and -1 for a mirrored cylinder (the Bobcat's boom).
    """

    r_0M: float
    r_JM: float
    r_QK: float
    p_1K_z: float
    r_1A: float
    theta_01A: float
    r_1B: float
    theta_B12: float
    sense_boom: int
    r_2C: float
    theta_12C: float
    r_2D: float
    theta_D23: float
    sense_stick: int
    r_3F: float
    theta_23F: float
    r_EF: float
    theta_DFE: float
    r_FH: float
    r_GH: float
    r_3G: float
    theta_G34: float

    # Derived (eq. 1-2, 26-27): swing triangle O0-J-K.
    @cached_property
    def r_0J(self) -> float:
        return math.hypot(self.r_0M, self.r_JM)

    @cached_property
    def r_0K(self) -> float:
        return math.hypot(self.r_QK, self.p_1K_z)

    @cached_property
    def theta_10K(self) -> float:
        return math.atan2(self.p_1K_z, self.r_QK)

    @cached_property
    def theta_MJ0(self) -> float:
        return math.atan2(self.r_0M, self.r_JM)

    @cached_property
    def theta_K0Q(self) -> float:
        return math.pi / 2.0 - self.theta_10K

    @cached_property
    def beta_swing(self) -> float:
        """theta_K0J at theta_1 = 0 (eqs. 26-27): atan(r_0M/r_JM) + pi/2 - theta_10K."""
        return self.theta_MJ0 + self.theta_K0Q

    # Pins in their link planes (2-D, x along the link, y = z_i x x_i), m.
    @cached_property
    def pin_A(self) -> tuple:
        """Pin A in frame 1, from O1."""
        return _scaled(self.r_1A, math.pi - self.theta_01A)

    @cached_property
    def pin_B(self) -> tuple:
        """B from O1, in frame-2 axes."""
        return _scaled(self.r_1B, self.theta_B12)

    @cached_property
    def pin_C(self) -> tuple:
        """C in frame 2, from O2."""
        return _scaled(self.r_2C, math.pi - self.theta_12C)

    @cached_property
    def pin_D(self) -> tuple:
        """D from O2, in frame-3 axes."""
        return _scaled(self.r_2D, self.theta_D23)

    @cached_property
    def pin_F(self) -> tuple:
        """F in frame 3, from O3 (on the line O3-D in the report)."""
        return _scaled(self.r_3F, math.pi - self.theta_23F)

    @cached_property
    def pin_E(self) -> tuple:
        """E in frame 3, from O3: theta_DFE from the ray F->(away from O3)."""
        F, e = self.pin_F, _dir(math.pi - self.theta_23F - self.theta_DFE)
        return (F[0] + self.r_EF * e[0], F[1] + self.r_EF * e[1])

    @cached_property
    def pin_G(self) -> tuple:
        """G from O3, in frame-4 axes."""
        return _scaled(self.r_3G, self.theta_G34)


@dataclass(frozen=True)
class Geometry:
    """Everything the suite knows about one machine. Built by :func:`load_geometry`."""

    name: str
    source: str
    dh: DH
    linkage: Linkage
    cylinders: Cylinders
    links: tuple
    joint_limits_min: np.ndarray
    joint_limits_max: np.ndarray
    gravity: float
    bucket_mode: int  # sign of (G-F) x (H-F): the four-bar's assembly mode (eqs. 36-43)
    # (min, max) joint angles the cylinder strokes allow, rad (report convention): set
    # by the loader from the linkage (linkage.stroke_joint_range).
    joint_range: tuple = None


def _dir(angle: float) -> tuple:
    return (math.cos(angle), math.sin(angle))


def _scaled(length: float, angle: float) -> tuple:
    return (length * math.cos(angle), length * math.sin(angle))
