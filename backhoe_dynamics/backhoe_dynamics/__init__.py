"""backhoe_dynamics: the Lagrangian model (Pinocchio) and the simulated machine.

Work in progress (issue 3): the model, the hydraulic cylinders and the soil are here;
the ROS node `dynamics_sim` is not written yet.
"""
from .model import BackhoeModel
from .params import DynamicsParams, load_dynamics_params
from .sim import Command, Simulator, integrate_free, soil_force

__all__ = ["BackhoeModel", "Command", "DynamicsParams", "Simulator", "integrate_free",
           "load_dynamics_params", "soil_force"]
