"""
backhoe_kinematics: the machine model of the John Deere 47 backhoe (Frankel's report).

ROS-free: importing it loads no rclpy.  Load a machine once with :func:`load_geometry`
and pass it to the functions.  SI units (m, rad, N, N m); equation numbers are the
report's.  The modules:

* :mod:`.parameters`: the one parameter-file reader and its error, ParameterError;
* :mod:`.geometry` and :mod:`.loader`: a machine's geometry file -> Geometry;
* :mod:`.linkage`: cylinder space <-> joint space and the cylinder statics (eqs. 1-12,
  26-89); :mod:`.arm`: the serial arm (eqs. 13-25); :mod:`.sensing`: one sensor
  reading -> the arm's state;
* :mod:`.rigid_body`: M, V, G of eqs. 90-111 (Pinocchio); :mod:`.urdf`: the robot
  description;
* :mod:`.trajectory`: the report's digging cycle; :mod:`.figure`: the stick figure.

The node ``cylinder_to_joint`` (:mod:`.node`) is the only module that uses ROS.
"""
from .arm import forward_kinematics, frames, jacobian, reverse_kinematics, UnreachableError
from .geometry import CYLINDER_NAMES, Geometry, JOINT_NAMES, LINK_NAMES
from .linkage import (check_lengths, clamp_lengths, cylinder_forces_to_joint_torques,
                      cylinder_moment_arms, cylinder_rates_to_joint_rates, cylinders_to_joints,
                      joint_torques, joints_to_cylinders, random_cylinder_lengths, StrokeError,
                      swing_disagreement)
from .loader import available_geometries, load_geometry
from .parameters import ParameterError

__all__ = [
    'CYLINDER_NAMES', 'Geometry', 'JOINT_NAMES', 'LINK_NAMES', 'ParameterError', 'StrokeError',
    'UnreachableError', 'available_geometries', 'check_lengths', 'clamp_lengths',
    'cylinder_forces_to_joint_torques', 'cylinder_moment_arms', 'cylinder_rates_to_joint_rates',
    'cylinders_to_joints', 'forward_kinematics', 'frames', 'jacobian', 'joint_torques',
    'joints_to_cylinders', 'load_geometry', 'random_cylinder_lengths', 'reverse_kinematics',
    'swing_disagreement',
]
