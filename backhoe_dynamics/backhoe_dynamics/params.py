"""Hydraulic and soil parameters, loaded once from a YAML file (SI units, sources there)."""
from __future__ import annotations

from dataclasses import dataclass
import math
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
    pressure_feedback_gain: np.ndarray  # 1/Pa per cylinder: spool per Pa of load-pressure swing
    pressure_feedback_time_constant: np.ndarray  # s per cylinder: of the load pressure's low-pass


@dataclass(frozen=True)
class SoilMaterial:
    """A named soil of soils.yaml: what the fundamental earthmoving equation needs."""

    name: str
    density: float  # kg/m^3, in place (also the bucket's load, loosened: an estimate)
    cohesion: float  # Pa
    friction_angle: float  # rad, internal (phi)
    tool_friction_angle: float  # rad, soil on steel (delta)
    adhesion: float  # Pa, soil on steel (c_a)
    repose_angle: float  # rad, the steepest slope the loosened soil stands at


@dataclass(frozen=True)
class Soil:
    """The ground under the machine: the material, the bearing and the terrain grid."""

    material: SoilMaterial
    ground_height: float  # m, z0 of the flat ground at the start
    stiffness: float  # N/m: bearing, vertical, per metre below the terrain
    damping: float  # N s/m: bearing, only while pushing in
    failure_travel: float  # m: the blade's travel over which the soil's resistance builds up
    release_time: float  # s: out of the soil, the soil's deflection relaxes over this
    rake_range: tuple  # (low, high) rad: the rake angles the wedge is taken over
    x_range: tuple  # (low, high) m, base frame: the terrain grid
    y_range: tuple  # (low, high) m
    resolution: float  # m: the grid's cell size


@dataclass(frozen=True)
class Bucket:
    """What the bucket carries (the terrain's side of it)."""

    width: float  # m, of the cutting edge
    capacity: float  # m^3, heaped
    load_com: np.ndarray  # m, DH frame 4: the load's centre of mass
    dump_angle: float  # rad: phi (eq. 16) past which the bucket, above the ground, pours
    dump_rate: float  # m^3/s it pours at


@dataclass(frozen=True)
class DynamicsParams:
    geometry: str
    source: str
    hydraulics: Hydraulics
    soil: Soil
    bucket: Bucket
    rest_pose: np.ndarray  # rad, the default initial joint angles


SOILS = 'soils'  # the file of named soils, shipped beside the machines' files


def soil_names() -> list:
    """Names of the soils in soils.yaml."""
    return sorted(read_parameter_file(SOILS, 'backhoe_dynamics').raw)


def load_soil_material(name: str) -> SoilMaterial:
    """Read one named soil of soils.yaml; ParameterError naming the file and key if bad."""
    r = read_parameter_file(SOILS, 'backhoe_dynamics')
    if name not in r.raw:
        raise r.error(name, f'unknown soil: one of {sorted(r.raw)}')
    m = SoilMaterial(
        name=name,
        density=r.num(f'{name}.density', positive=True),
        cohesion=r.num(f'{name}.cohesion', nonnegative=True),
        friction_angle=r.num(f'{name}.friction_angle', nonnegative=True),
        tool_friction_angle=r.num(f'{name}.tool_friction_angle', nonnegative=True),
        adhesion=r.num(f'{name}.adhesion', nonnegative=True),
        repose_angle=r.num(f'{name}.repose_angle', positive=True),
    )
    for key in ('friction_angle', 'tool_friction_angle', 'repose_angle'):
        if not getattr(m, key) < 0.5 * math.pi:
            raise r.error(f'{name}.{key}', 'must be below pi/2 rad')
    return m


def load_dynamics_params(name_or_path: str | Path = 'jd47', material: str = '') -> DynamicsParams:
    """
    Read the hydraulic and soil parameters of a machine; ParameterError if malformed.

    material: a named soil of soils.yaml instead of the file's soil.material.
    """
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
        pressure_feedback_gain=h5('pressure_feedback_gain'),
        pressure_feedback_time_constant=h5('pressure_feedback_time_constant'),
    )
    for key in ('line_volume_head', 'line_volume_rod', 'pressure_feedback_time_constant'):
        if np.any(getattr(hyd, key) <= 0):
            raise r.error(f'hydraulics.{key}', 'must be positive')
    lo_hi = lambda key: tuple(r.vec(key, 2).tolist())  # noqa: E731
    soil = Soil(
        material=load_soil_material(material or r.text('soil.material')),
        ground_height=r.num('soil.ground_height'),
        stiffness=r.num('soil.bearing_stiffness', nonnegative=True),
        damping=r.num('soil.bearing_damping', nonnegative=True),
        failure_travel=r.num('soil.failure_travel', positive=True),
        release_time=r.num('soil.release_time', positive=True),
        rake_range=lo_hi('soil.rake_range'),
        x_range=lo_hi('soil.terrain.x_range'),
        y_range=lo_hi('soil.terrain.y_range'),
        resolution=r.num('soil.terrain.resolution', positive=True),
    )
    for key in ('soil.rake_range', 'soil.terrain.x_range', 'soil.terrain.y_range'):
        lo, hi = lo_hi(key)
        if not lo < hi:
            raise r.error(key, f'{[lo, hi]} must be (low, high)')
    if not (0.0 < soil.rake_range[0] and soil.rake_range[1] < math.pi):
        raise r.error('soil.rake_range', 'must lie inside (0, pi)')
    bucket = Bucket(
        width=r.num('bucket.width', positive=True),
        capacity=r.num('bucket.capacity', positive=True),
        load_com=r.vec('bucket.load_com', 3),
        dump_angle=r.num('bucket.dump_angle'),
        dump_rate=r.num('bucket.dump_rate', positive=True),
    )
    return DynamicsParams(geometry=r.text('geometry'), source=r.source, hydraulics=hyd, soil=soil,
                          bucket=bucket, rest_pose=r.vec('rest_pose', 4))
