"""Hydraulic and soil parameters, loaded once from a YAML file (SI units, sources there)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from backhoe_kinematics.geometry import GeometryError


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
    end_stop_stiffness: float  # N/m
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


def load_dynamics_params(name_or_path: str | Path = "jd47") -> DynamicsParams:
    """The hydraulic and soil parameters of a machine; GeometryError if malformed."""
    import yaml

    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = Path(str(resources.files("backhoe_dynamics") / "params" / f"{name_or_path}.yaml"))
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise GeometryError(f"{path}: cannot read dynamics parameter file: {exc}") from exc
    except yaml.YAMLError as exc:
        raise GeometryError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise GeometryError(f"{path}: top level must be a mapping")

    def section(name):
        sec = raw.get(name)
        if not isinstance(sec, dict):
            raise GeometryError(f"{path}: missing section {name}")
        return sec

    def num(sec, secname, key, positive=True, allow_zero=False):
        v = sec.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise GeometryError(f"{path}: {secname}.{key} = {v!r} is not a number")
        if positive and (v < 0 or (v == 0 and not allow_zero)):
            raise GeometryError(f"{path}: {secname}.{key} = {v!r} must be positive")
        return float(v)

    def vec(sec, secname, key):
        v = sec.get(key)
        if not isinstance(v, list) or len(v) != 5:
            raise GeometryError(f"{path}: {secname}.{key} must be a list of 5 numbers")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0:
                raise GeometryError(f"{path}: {secname}.{key}[{i}] = {x!r} must be a number >= 0")
            out.append(float(x))
        return np.array(out)

    h, s = section("hydraulics"), section("soil")
    hyd = Hydraulics(
        bulk_modulus=num(h, "hydraulics", "bulk_modulus"),
        tank_pressure=num(h, "hydraulics", "tank_pressure", allow_zero=True),
        pump_flow=num(h, "hydraulics", "pump_flow"),
        valve_pressure_drop=num(h, "hydraulics", "valve_pressure_drop"),
        position_gain=vec(h, "hydraulics", "position_gain"),
        line_volume_head=vec(h, "hydraulics", "line_volume_head"),
        line_volume_rod=vec(h, "hydraulics", "line_volume_rod"),
        leakage=num(h, "hydraulics", "leakage", allow_zero=True),
        coulomb_friction=vec(h, "hydraulics", "coulomb_friction"),
        viscous_friction=vec(h, "hydraulics", "viscous_friction"),
        relief_conductance=num(h, "hydraulics", "relief_conductance"),
        end_stop_stiffness=num(h, "hydraulics", "end_stop_stiffness"),
        end_stop_damping=num(h, "hydraulics", "end_stop_damping", allow_zero=True),
        friction_speed=num(h, "hydraulics", "friction_speed"),
        spool_time_constant=num(h, "hydraulics", "spool_time_constant"),
    )
    if np.any(hyd.line_volume_head <= 0) or np.any(hyd.line_volume_rod <= 0):
        raise GeometryError(f"{path}: hydraulics line volumes must be positive")
    soil = Soil(
        ground_height=num(s, "soil", "ground_height", positive=False),
        stiffness=num(s, "soil", "stiffness", allow_zero=True),
        damping=num(s, "soil", "damping", allow_zero=True),
        cutting_coefficient=num(s, "soil", "cutting_coefficient", allow_zero=True),
        cutting_speed_ref=num(s, "soil", "cutting_speed_ref"),
        speed_epsilon=num(s, "soil", "speed_epsilon"),
    )
    geometry = raw.get("geometry")
    if not isinstance(geometry, str):
        raise GeometryError(f"{path}: geometry must name the machine these parameters are for")
    rest = raw.get("rest_pose")
    if (not isinstance(rest, list) or len(rest) != 4
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in rest)):
        raise GeometryError(f"{path}: rest_pose must be a list of 4 joint angles (rad)")
    return DynamicsParams(geometry=geometry, source=str(path), hydraulics=hyd, soil=soil,
                          rest_pose=np.array(rest, dtype=float))
