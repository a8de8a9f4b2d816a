"""backhoe_teleop: haptic pose -> cylinder setpoints, and force feedback.  The ROS-free
core is :class:`Teleop`; the nodes are `teleop` and `haptic_player`."""
from .core import Output, Teleop, TeleopParams, device_to_machine, load_teleop_params, machine_to_device

__all__ = ["Output", "Teleop", "TeleopParams", "device_to_machine", "load_teleop_params",
           "machine_to_device"]
