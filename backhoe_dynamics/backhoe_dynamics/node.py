"""
``ros2 run backhoe_dynamics dynamics_sim``: the simulated machine, a hardware stand-in.

Subscribes backhoe/cylinders/command (CylinderCommand).  Runs the Simulator at
``physics_rate`` (1 kHz), paced to wall time times ``time_scale`` (catching up, when the
machine is too slow for it, with steps twice as long); publishes what the
sensors would read, backhoe/cylinders/state (CylinderState) at ``publish_rate``, with
optional noise and quantisation, and the ground truth backhoe/sim/joint_states and
backhoe/sim/bucket/state; the soil: backhoe/sim/bucket_load (BucketLoad) at
``load_rate`` and the terrain, backhoe/sim/terrain (PointCloud2, a point per cell) at
``terrain_rate``; the service backhoe/sim/reset_terrain (std_srvs/Trigger) flattens the
terrain and empties the bucket.  At a ``time_scale`` other than 1 it publishes /clock and
stamps everything with the simulated time (from 0 at start), so that nodes started
with ``use_sim_time:=true`` follow it.  Without a command for ``command_timeout`` s the
valves close and the arm holds.  A command outside the strokes, NaN or of the wrong
size is refused with a diagnostic; the simulation never integrates a NaN.
"""
from __future__ import annotations

import math
import sys
import time

from backhoe_interfaces.msg import BucketLoad, BucketState, CylinderCommand, CylinderState
import backhoe_kinematics as bk
from backhoe_ros.diagnostics import diagnostic_array
from backhoe_ros.endpoints import polled, queued, quiet_publisher
from backhoe_ros.names import (BUCKET_LOAD, CLOCK, CYLINDER_COMMAND, CYLINDER_STATE, DIAGNOSTICS,
                               RESET_TERRAIN, SIM_BUCKET_STATE, SIM_JOINT_STATES, STATUS_SIM,
                               TERRAIN)
from backhoe_ros.parameters import NodeSchema, Param
from backhoe_ros.spin import spin_node
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_srvs.srv import Trigger

from .params import load_dynamics_params, soil_names
from .sim import Command, Simulator

MAX_CATCH_UP_S = 0.05  # wall time the physics may fall behind before it skips ahead
# More than LATE_S behind wall time, the physics takes steps of COARSE times its own to
# catch up: a machine too slow for physics_rate in real time (plain Python without
# numba, a loaded 2-core one) still keeps time instead of skipping it, which would
# slow the machine down.  RK4 at 2 ms is within 0.12 mm of 1 ms over a stroke into
# the soil (test_dynamics).
LATE_S = 0.01
COARSE = 2
COMMAND_DEPTH = 10  # commands kept between two ticks: the newest is the one that counts


SCHEMA = NodeSchema(
    'dynamics_sim', 'backhoe_dynamics dynamics_sim',
    'The machine stand-in: cylinder setpoints in, what the sensors would read out, from '
    'the Lagrangian model (Pinocchio) with the hydraulics, the soil and the terrain.',
    parameters=(
        Param('geometry', 'jd47', 'machine: a shipped geometry name or a .yaml path'),
        Param('dynamics', '', 'hydraulics and soil file; empty: the one named like the '
              'geometry'),
        Param('soil_material', '', f'the soil, one of {soil_names()}; empty: the dynamics '
              "file's"),
        Param('initial_joint_angles', [0.0], "initial joint angles; one value: the file's "
              'rest pose', 'rad'),
        Param('soil', True, 'soil under the bucket'),
        Param('physics_rate', 1000.0, 'physics steps a simulated second', 'Hz',
              10.0, 100000.0),
        Param('publish_rate', 500.0, 'sensor readings a wall second', 'Hz', 1.0, 10000.0),
        Param('time_scale', 1.0, 'simulated seconds per wall second', '', 0.01, 100.0),
        Param('command_timeout', 0.1, 'no command for this long (simulated): valves closed',
              's', 0.001, 10.0, live=True),
        *(Param(f'noise_{k}', 0.0, f"standard deviation of the {k} sensors' noise", unit,
                0.0, high, live=True)
          for k, unit, high in (('length', 'm', 0.1), ('velocity', 'm/s', 1.0),
                                ('force', 'N', 1e5))),
        Param('quantisation_length', 0.0, "the length sensors' resolution (0: none)", 'm',
              0.0, 0.1, live=True),
        Param('frame_id', 'backhoe_base', 'frame of the ground truth'),
        Param('load_rate', 10.0, "rate of the bucket's load", 'Hz', 0.1, 1000.0),
        Param('terrain_rate', 0.5, 'rate of the terrain cloud', 'Hz', 0.01, 10.0),
    ),
    publishes=(CYLINDER_STATE, SIM_JOINT_STATES, SIM_BUCKET_STATE, BUCKET_LOAD, TERRAIN,
               DIAGNOSTICS, (CLOCK, 'when time_scale is not 1')),
    subscribes=(CYLINDER_COMMAND,))


class DynamicsSim(Node):
    def __init__(self, **kwargs):
        super().__init__('dynamics_sim', **kwargs)
        declare = SCHEMA.declare  # read only unless the schema says live
        self.geom = bk.load_geometry(declare(self, 'geometry'))
        dynamics = declare(self, 'dynamics')
        material = declare(self, 'soil_material')
        self.params = load_dynamics_params(dynamics or self.geom.name, material)
        if self.params.geometry != self.geom.name:
            raise bk.ParameterError(self.params.source, f'is for {self.params.geometry}, not '
                                    f'{self.geom.name}', 'geometry')
        theta0 = list(declare(self, 'initial_joint_angles'))
        theta0 = None if len(theta0) == 1 else np.array(theta0, dtype=float)
        soil = declare(self, 'soil')
        self.sim = Simulator(self.geom, self.params, theta0, soil_enabled=bool(soil))
        self.dt = 1.0 / declare(self, 'physics_rate')
        publish_rate = declare(self, 'publish_rate')
        self.time_scale = declare(self, 'time_scale')
        self.timeout = declare(self, 'command_timeout')
        self.noise = tuple(declare(self, f'noise_{k}') for k in ('length', 'velocity', 'force'))
        self.quantum = declare(self, 'quantisation_length')
        self.frame_id = declare(self, 'frame_id')
        load_rate = declare(self, 'load_rate')
        terrain_rate = declare(self, 'terrain_rate')
        self.add_post_set_parameters_callback(self.on_parameters)
        self.rng = np.random.default_rng()
        self.sim_clock = self.time_scale != 1.0

        self.pub_state = quiet_publisher(self, CylinderState, CYLINDER_STATE.name, 100)
        self.pub_joints = quiet_publisher(self, JointState, SIM_JOINT_STATES.name, 100)
        self.pub_bucket = quiet_publisher(self, BucketState, SIM_BUCKET_STATE.name, 100)
        self.pub_diag = quiet_publisher(self, DiagnosticArray, DIAGNOSTICS.name, 10)
        self.pub_clock = quiet_publisher(self, Clock, CLOCK.name, 10) if self.sim_clock else None
        self.pub_load = quiet_publisher(self, BucketLoad, BUCKET_LOAD.name, 10)
        self.pub_terrain = quiet_publisher(self, PointCloud2, TERRAIN.name, 2)
        # Taken at each tick, not a wake-up each (endpoints.polled): the physics uses the
        # newest command at a tick either way.
        self.sub_command = self.create_subscription(
            CylinderCommand, CYLINDER_COMMAND.name, self.on_command, COMMAND_DEPTH,
            callback_group=polled())
        self.create_service(Trigger, RESET_TERRAIN, self.on_reset_terrain)

        self.sim_time = 0.0
        self.last_command_wall = None
        self.commands = 0
        self.refused = 0
        self.last_refusal = None
        self.skipped = 0.0
        self.coarse = 0  # physics steps taken at COARSE times dt, to catch up
        self.wall0 = time.monotonic()
        self.create_timer(1.0 / publish_rate, self.tick)
        self.create_timer(1.0, self.publish_diagnostics)
        self.create_timer(1.0 / load_rate, self.publish_load)
        self.create_timer(1.0 / terrain_rate, self.publish_terrain)
        self.get_logger().info(
            f'simulating {self.geom.name} ({self.params.source}) at {1 / self.dt:g} Hz, '
            f'time scale {self.time_scale:g}')

    def on_parameters(self, params) -> None:
        """Take the timeout and sensor models set at run time (ranges checked by rclpy)."""
        for p in params:
            if p.name == 'command_timeout':
                self.timeout = p.value
            elif p.name.startswith('noise_'):
                names = ('noise_length', 'noise_velocity', 'noise_force')
                self.noise = tuple(p.value if n == p.name else v
                                   for n, v in zip(names, self.noise))
            elif p.name == 'quantisation_length':
                self.quantum = p.value

    def now(self):
        """Return the stamp of what is published now: simulated time on /clock, else the node's."""
        if not self.sim_clock:
            return self.get_clock().now().to_msg()
        sec = math.floor(self.sim_time)
        return Time(sec=int(sec), nanosec=int(round((self.sim_time - sec) * 1e9)) % 1000000000)

    def on_command(self, msg: CylinderCommand) -> None:
        try:
            self.sim.set_command(Command(np.array(msg.length, dtype=float),
                                         np.array(msg.velocity, dtype=float)))
        except (ValueError, TypeError) as exc:
            self.refused += 1
            self.last_refusal = str(exc)
            self.get_logger().warning(f'refused a cylinder command: {exc}',
                                      throttle_duration_sec=1.0)
            self.publish_diagnostics()
            return
        self.commands += 1
        self.last_command_wall = time.monotonic()

    def tick(self) -> None:
        for msg in queued(self.sub_command, COMMAND_DEPTH):
            self.on_command(msg)
        target = (time.monotonic() - self.wall0) * self.time_scale
        if target - self.sim_time > MAX_CATCH_UP_S * self.time_scale:
            # Too far behind (the machine is too slow for this time scale): skip ahead
            # rather than run ever later, and say so in the diagnostics.
            self.skipped += target - self.sim_time - self.dt
            self.sim_time = target - self.dt
        # Command age in simulated seconds (wall time scaled: skipped time is not age).
        stale = (self.last_command_wall is None
                 or (time.monotonic() - self.last_command_wall) * self.time_scale > self.timeout)
        if stale and self.sim.command.active:
            self.sim.command = Command(self.sim.command.length, np.zeros(5), active=False)
        try:
            while self.sim_time + self.dt <= target + 1e-12:
                late = target - self.sim_time > LATE_S + COARSE * self.dt
                h = COARSE * self.dt if late else self.dt
                self.sim.step(h)
                self.sim_time += h
                self.coarse += late
        except FloatingPointError as exc:
            self.get_logger().error(f'{exc}; valves closed', throttle_duration_sec=1.0)
            self.sim.command = Command(self.sim.command.length, np.zeros(5), active=False)
            return
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=self.now()))
        self.publish()

    def publish(self) -> None:
        y, yd, f, F_soil = self.sim.readout()
        stamp = self.now()
        y_meas = y
        if any(self.noise):
            y_meas = y_meas + self.rng.normal(0.0, self.noise[0], 5)
            yd = yd + self.rng.normal(0.0, self.noise[1], 5)
            f = f + self.rng.normal(0.0, self.noise[2], 5)
        if self.quantum > 0:
            y_meas = np.round(y_meas / self.quantum) * self.quantum
        y_meas = np.clip(y_meas, *self.geom.cylinders.sensor_range)  # where the sensors saturate
        msg = CylinderState()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        msg.length, msg.velocity, msg.force = y_meas.tolist(), yd.tolist(), f.tolist()
        self.pub_state.publish(msg)

        theta, theta_dot = self.sim.theta, self.sim.theta_dot
        js = JointState()
        js.header = msg.header
        js.name = list(bk.JOINT_NAMES)
        js.position, js.velocity = theta.tolist(), theta_dot.tolist()
        js.effort = bk.cylinder_forces_to_joint_torques(self.geom, y, f, check=False).tolist()
        self.pub_joints.publish(js)

        tip, phi = bk.forward_kinematics(self.geom, theta)
        v = bk.jacobian(self.geom, theta)[:3] @ theta_dot
        bs = BucketState()
        bs.header = msg.header
        bs.tip_position.x, bs.tip_position.y, bs.tip_position.z = (float(x) for x in tip)
        bs.bucket_angle = float(phi)
        bs.tip_velocity.x, bs.tip_velocity.y, bs.tip_velocity.z = (float(x) for x in v)
        # Ground truth of what the bucket pushes on: minus the soil's force on it.
        bs.tip_force.x, bs.tip_force.y, bs.tip_force.z = (float(-x) for x in F_soil)
        self.pub_bucket.publish(bs)

    def on_reset_terrain(self, _request, response):
        self.sim.reset_terrain()
        response.success, response.message = True, 'terrain flattened, bucket emptied'
        self.get_logger().info(response.message)
        self.publish_terrain()
        return response

    def publish_load(self) -> None:
        load = self.sim.terrain.bucket_load()
        msg = BucketLoad()
        msg.header.stamp, msg.header.frame_id = self.now(), self.frame_id
        msg.volume, msg.surcharge = load.volume, load.surcharge
        msg.mass = float(self.sim.model.payload)
        msg.dumped, msg.dumps = load.dumped, load.dumps
        self.pub_load.publish(msg)

    def publish_terrain(self) -> None:
        """Publish the terrain: the cells' centres at their heights (float32 x, y, z)."""
        points = self.sim.terrain.points()
        msg = PointCloud2()
        msg.header.stamp, msg.header.frame_id = self.now(), self.frame_id
        msg.height, msg.width = 1, len(points)
        msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                      for i, n in enumerate('xyz')]
        msg.is_bigendian, msg.is_dense = sys.byteorder == 'big', True
        msg.point_step, msg.row_step = 12, 12 * len(points)
        msg.data = points.tobytes()
        self.pub_terrain.publish(msg)

    def publish_diagnostics(self) -> None:
        active = self.sim.command.active
        if self.last_refusal is not None and self.refused:
            level, message = DiagnosticStatus.ERROR, f'refused a command: {self.last_refusal}'
        elif self.last_command_wall is None:
            level, message = DiagnosticStatus.WARN, 'no command yet: valves closed, holding'
        elif not active:
            level, message = DiagnosticStatus.WARN, 'command timed out: valves closed, holding'
        else:
            level, message = DiagnosticStatus.OK, 'ok'
        values = {'sim_time': f'{self.sim_time:.3f}', 'commands': self.commands,
                  'refused': self.refused, 'valves': 'open' if active else 'closed',
                  'skipped_s': f'{self.skipped:.3f}', 'coarse_steps': self.coarse}
        self.pub_diag.publish(diagnostic_array(self.now(), level,
                                               STATUS_SIM, message,
                                               f'sim/{self.geom.name}', values))
        self.last_refusal = None


def main(args=None) -> int:
    return spin_node(DynamicsSim, 'dynamics_sim', args)


if __name__ == '__main__':
    sys.exit(main())
