"""backhoe_teleop: haptic pose -> cylinder setpoints, and force feedback (issue 4, in progress:
the ROS-free core only)."""
from .core import Output, Teleop, TeleopParams, device_to_machine, load_teleop_params, machine_to_device

__all__ = ["Output", "Teleop", "TeleopParams", "device_to_machine", "load_teleop_params",
           "machine_to_device"]
