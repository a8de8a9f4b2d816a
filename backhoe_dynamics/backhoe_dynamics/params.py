"""Hydraulic and soil parameters, loaded once from a YAML file (SI units, sources there)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from backhoe_kinematics.parameters import read_parameter_file
import numpy as np


@dataclass(frozen=True)
class Hydraulics:
    """Valve-controlled cylinders sharing one pump (index order of CylinderState)."""

    bulk_modulus: float  # Pa
    tank_pressure: float  # Pa
    pump_flow: float  # m^3/s, what the pump delivers at most
    valve_pressure_drop: float  # Pa across a fully open valve passing pump_flow
    position_gain: np.ndarray  # 1/m per cylinder: spool opening per metre of length error
    line_volume_head: np.ndarray  # m^3, oil between valve and piston at the closed end
    line_volume_rod: np.ndarray  # m^3, at the open end
    leakage: float  # m^3/(s Pa), across the piston
    coulomb_friction: np.ndarray  # N
    viscous_friction: np.ndarray  # N s/m
    relief_conductance: float  # m^3/(s Pa) past the relief (and make-up) valves
    end_stop_modulus: float  # Pa: the stop's stiffness is this x rod section / max length
    end_stop_damping: float  # N s/m
    friction_speed: float  # m/s over which Coulomb friction builds up (tanh)
    spool_time_constant: float  # s, first-order lag of the valve spool


@dataclass(frozen=True)
class Soil:
    ground_height: float  # m, z0 of the ground surface
    stiffness: float  # N/m, vertical penetration
    damping: float  # N s/m, vertical, only while pushing in
    cutting_coefficient: float  # N/m: horizontal resistance per metre of depth
    cutting_speed_ref: float  # m/s: resistance doubles at this speed along the ground
    speed_epsilon: float  # m/s: the resistance builds up over this speed (tanh)


@dataclass(frozen=True)
class DynamicsParams:
    geometry: str
    source: str
    hydraulics: Hydraulics
    soil: Soil
    rest_pose: np.ndarray  # rad, the default initial joint angles


def load_dynamics_params(name_or_path: str | Path = 'jd47') -> DynamicsParams:
    """Read the hydraulic and soil parameters of a machine; ParameterError if malformed."""
    r = read_parameter_file(name_or_path, 'backhoe_dynamics')
    h = lambda key, **kw: r.num(f'hydraulics.{key}', **kw)  # noqa: E731
    h5 = lambda key: r.vec(f'hydraulics.{key}', 5, nonnegative=True)  # noqa: E731
    hyd = Hydraulics(
        bulk_modulus=h('bulk_modulus', positive=True),
        tank_pressure=h('tank_pressure', nonnegative=True),
        pump_flow=h('pump_flow', positive=True),
        valve_pressure_drop=h('valve_pressure_drop', positive=True),
        position_gain=h5('position_gain'),
        line_volume_head=h5('line_volume_head'),
        line_volume_rod=h5('line_volume_rod'),
        leakage=h('leakage', nonnegative=True),
        coulomb_friction=h5('coulomb_friction'),
        viscous_friction=h5('viscous_friction'),
        relief_conductance=h('relief_conductance', positive=True),
        end_stop_modulus=h('end_stop_modulus', positive=True),
        end_stop_damping=h('end_stop_damping', nonnegative=True),
        friction_speed=h('friction_speed', positive=True),
        spool_time_constant=h('spool_time_constant', positive=True),
    )
    for key in ('line_volume_head', 'line_volume_rod'):
        if np.any(getattr(hyd, key) <= 0):
            raise r.error(f'hydraulics.{key}', 'line volumes must be positive')
    soil = Soil(
        ground_height=r.num('soil.ground_height'),
        stiffness=r.num('soil.stiffness', nonnegative=True),
        damping=r.num('soil.damping', nonnegative=True),
        cutting_coefficient=r.num('soil.cutting_coefficient', nonnegative=True),
        cutting_speed_ref=r.num('soil.cutting_speed_ref', positive=True),
        speed_epsilon=r.num('soil.speed_epsilon', positive=True),
    )
    return DynamicsParams(geometry=r.text('geometry'), source=r.source, hydraulics=hyd, soil=soil,
                          rest_pose=r.vec('rest_pose', 4))
