"""backhoe_dynamics: the Lagrangian model (Pinocchio) and the simulated machine.

The ROS-free core (model, hydraulic cylinders, soil, simulator) and the node
`ros2 run backhoe_dynamics dynamics_sim` around it.
"""
from .model import BackhoeModel
from .params import DynamicsParams, load_dynamics_params
from .sim import Command, Simulator, integrate_free
from .soil import soil_force

__all__ = ["BackhoeModel", "Command", "DynamicsParams", "Simulator", "integrate_free",
           "load_dynamics_params", "soil_force"]
