"""
backhoe_dynamics: the simulated machine, the hardware stand-in.

* :mod:`.params`: the hydraulic and soil parameter files;
* :mod:`.sim`: the simulator (the rigid body of
  :mod:`backhoe_kinematics.rigid_body`, :mod:`.hydraulics`, :mod:`.soil`, RK4);
* :mod:`.node`: ``ros2 run backhoe_dynamics dynamics_sim``.

Nothing is imported here: the simulator and numba load only where a module asks for
them (the simulator node, and the tools that simulate).
"""
