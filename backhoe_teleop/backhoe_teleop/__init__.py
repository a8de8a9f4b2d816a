"""
backhoe_teleop: haptic pose -> cylinder setpoints, and force feedback.

The ROS-free core is :class:`Teleop` (:mod:`.core`); the nodes are ``teleop``
(:mod:`.node`) and ``haptic_player`` (:mod:`.player`).
"""
from .core import Output, Teleop
from .mapping import device_to_machine, machine_to_device
from .params import load_teleop_params, TeleopParams

__all__ = ['Output', 'Teleop', 'TeleopParams', 'device_to_machine', 'load_teleop_params',
           'machine_to_device']
