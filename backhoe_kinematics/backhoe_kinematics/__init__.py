"""backhoe_kinematics: the John Deere 47 backhoe's linkage and arm (Frankel's report).

The ROS-free core: load a machine once with :func:`load_geometry`, pass it to the
functions.  SI units (m, rad, N, N m); equation numbers are the report's.
"""
from .arm import (UnreachableError, forward_kinematics, frames, jacobian,
                  reverse_kinematics)
from .geometry import (CYLINDER_NAMES, LINK_NAMES, Geometry, GeometryError,
                       available_geometries, load_geometry)
from .linkage import (StrokeError, check_lengths, clamp_lengths, cylinder_forces_to_joint_torques,
                      cylinder_moment_arms, cylinder_rates_to_joint_rates, cylinders_to_joints,
                      joint_torques, joints_to_cylinders, random_cylinder_lengths,
                      swing_disagreement)

__all__ = [
    "CYLINDER_NAMES", "LINK_NAMES", "Geometry", "GeometryError", "StrokeError",
    "UnreachableError", "available_geometries", "check_lengths", "clamp_lengths",
    "cylinder_forces_to_joint_torques", "cylinder_moment_arms", "cylinder_rates_to_joint_rates",
    "cylinders_to_joints", "forward_kinematics", "frames", "jacobian", "joint_torques",
    "joints_to_cylinders",
    "load_geometry", "random_cylinder_lengths", "reverse_kinematics", "swing_disagreement",
]
