"""Loading a machine: a geometry file -> a checked :class:`~.geometry.Geometry`."""
from __future__ import annotations

from dataclasses import replace
import math
from pathlib import Path

import numpy as np

from . import linkage as lkmod
from .backend import cross
from .geometry import CYLINDER_NAMES, Cylinders, DH, Geometry, Link, LINK_NAMES, Linkage
from .parameters import ParameterReader, read_parameter_file, shipped_names

# Plausible sizes, m (and Pa), to catch a file in the wrong units: the report's data are
# inches and pounds, and an unconverted number is 39x too big (inches for metres).
LARGEST = {'dh': 10.0, 'linkage': 5.0, 'cylinders': 5.0, 'bore': 0.5, 'sensor_overrange': 0.05}
RELIEF_RANGE = (1e6, 1e8)  # Pa: 10 to 1000 bar (a number in psi or bar is far below)


def available_geometries() -> list:
    """Names of the geometry files shipped with the package."""
    return shipped_names('backhoe_kinematics')


def load_geometry(name_or_path: str | Path = 'jd47') -> Geometry:
    """Load a machine from a shipped name or a YAML path; ParameterError if bad."""
    reader = read_parameter_file(name_or_path, 'backhoe_kinematics')
    return geometry_from_reader(reader)


def geometry_from_dict(raw: dict, source: str = '<dict>', check_strokes: bool = True) -> Geometry:
    """
    Build and validate a Geometry from a geometry file's mapping.

    ``check_strokes=False`` skips only the dead-point check of the strokes (the fit
    script explores linkages that have them and penalises them itself).
    """
    return geometry_from_reader(ParameterReader(raw, source), check_strokes)


def geometry_from_reader(r: ParameterReader, check_strokes: bool = True) -> Geometry:
    """Build and validate a Geometry; ParameterError naming the file and key if bad."""
    dh = _read_dh(r)
    lk = _read_linkage(r)
    cyl = _read_cylinders(r)
    _check_units(r, dh, lk, cyl)
    jmin = r.vec('joint_limits.min', 4)
    jmax = r.vec('joint_limits.max', 4)
    if np.any(jmin >= jmax):
        raise r.error('joint_limits', 'min >= max')
    geom = Geometry(
        name=str(r.get('name')),
        source=r.source,
        dh=dh,
        linkage=Linkage(**lk),
        cylinders=cyl,
        links=_read_links(r),
        joint_limits_min=jmin,
        joint_limits_max=jmax,
        gravity=r.num('gravity', positive=True),
        bucket_mode=1,
    )
    geom = _with_bucket_mode(geom)
    geom = replace(geom, joint_range=lkmod.stroke_joint_range(geom))
    if check_strokes:
        _check_strokes(r, geom)
    return geom


def _read_dh(r: ParameterReader) -> DH:
    """Return Table 1's DH parameters, of the structure eqs. 13-25 are solved for."""
    dh = DH(a=r.vec('dh.a', 4, positive=True), alpha=r.vec('dh.alpha', 4), d=r.vec('dh.d', 4))
    # Table 1's structure is what eqs. 13-25 are solved for: a swing joint with a 90 deg
    # twist, then three parallel axes with no offsets.  Another arm needs other equations.
    if not np.allclose(dh.alpha, [math.pi / 2, 0, 0, 0], atol=1e-9):
        raise r.error('dh.alpha', 'must be [pi/2, 0, 0, 0] (Table 1)')
    if not np.allclose(dh.d[1:], 0.0, atol=1e-12):
        raise r.error('dh.d', 'd[1:] must be zero (Table 1)')
    return dh


def _read_linkage(r: ParameterReader) -> dict:
    """Return the linkage's lengths (m), angles (rad) and senses, by the report's names."""
    lk = {}
    for key in ('r_0M', 'r_JM', 'r_QK', 'p_1K_z'):
        lk[key] = r.num(f'linkage.swing.{key}', positive=True)
    for key in ('r_1A', 'r_1B'):
        lk[key] = r.num(f'linkage.boom.{key}', positive=True)
    for key in ('theta_01A', 'theta_B12'):
        lk[key] = r.num(f'linkage.boom.{key}')
    lk['sense_boom'] = r.sense('linkage.boom.sense')
    for key in ('r_2C', 'r_2D'):
        lk[key] = r.num(f'linkage.stick.{key}', positive=True)
    for key in ('theta_12C', 'theta_D23'):
        lk[key] = r.num(f'linkage.stick.{key}')
    lk['sense_stick'] = r.sense('linkage.stick.sense')
    for key in ('r_3F', 'r_EF', 'r_FH', 'r_GH', 'r_3G'):
        lk[key] = r.num(f'linkage.bucket.{key}', positive=True)
    for key in ('theta_23F', 'theta_DFE', 'theta_G34'):
        lk[key] = r.num(f'linkage.bucket.{key}')
    return lk


def _read_cylinders(r: ParameterReader) -> Cylinders:
    """Return the five cylinders: strokes, bores and rods (m), relief (Pa), the sensors'."""
    cyl = Cylinders(
        names=CYLINDER_NAMES,
        min_length=r.vec('cylinders.min_length', 5, positive=True),
        max_length=r.vec('cylinders.max_length', 5, positive=True),
        bore=r.vec('cylinders.bore', 5, positive=True),
        rod=r.vec('cylinders.rod', 5, positive=True),
        relief_pressure=r.num('cylinders.relief_pressure', positive=True),
        sensor_overrange=r.num('cylinders.sensor_overrange', nonnegative=True),
    )
    for i, n in enumerate(CYLINDER_NAMES):
        if not cyl.min_length[i] < cyl.max_length[i]:
            raise r.error(f'cylinders.max_length[{i}]', f'{n}: min_length >= max_length')
        if not cyl.rod[i] < cyl.bore[i]:
            raise r.error(f'cylinders.rod[{i}]', f'{n}: rod diameter >= bore')
    return cyl


def _read_links(r: ParameterReader) -> tuple:
    """Return the four links' masses (kg), centres of mass (m) and inertias (kg m^2)."""
    raw_links = r.get('links')
    if not isinstance(raw_links, list) or len(raw_links) != 4:
        raise r.error('links', 'expected a list of 4 (swing, boom, stick, bucket)')
    links = []
    for i, name in enumerate(LINK_NAMES):
        p = f'links[{i}]'
        mass = r.num(f'{p}.mass', positive=True)
        com = r.vec(f'{p}.com', 3)
        inertia = np.asarray(r.vec(f'{p}.inertia', 9)).reshape(3, 3)
        if not np.allclose(inertia, inertia.T, atol=1e-9):
            raise r.error(f'{p}.inertia', 'is not symmetric')
        ev = np.linalg.eigvalsh(inertia)
        if ev.min() <= 0 or ev[0] + ev[1] < ev[2] * (1 - 1e-9):
            raise r.error(f'{p}.inertia', 'is not a physical inertia tensor')
        links.append(Link(name=name, mass=mass, com=com, inertia=inertia))
    return tuple(links)


def _check_units(r: ParameterReader, dh: DH, lk: dict, cyl: Cylinders) -> None:
    """Refuse numbers too big for metres (or too small for pascals): wrong units."""
    sizes = [('dh.a', dh.a, LARGEST['dh']), ('dh.d', np.abs(dh.d), LARGEST['dh'])]
    sizes += [(f'linkage.{k}', [v], LARGEST['linkage']) for k, v in lk.items()
              if k.startswith(('r_', 'p_'))]
    sizes += [(f'cylinders.{k}', getattr(cyl, k), LARGEST['cylinders'])
              for k in ('min_length', 'max_length')]
    sizes += [(f'cylinders.{k}', getattr(cyl, k), LARGEST['bore']) for k in ('bore', 'rod')]
    sizes += [('cylinders.sensor_overrange', [cyl.sensor_overrange], LARGEST['sensor_overrange'])]
    for key, values, largest in sizes:
        if np.max(values) > largest:
            raise r.error(key, f'{np.max(values):g} m is more than {largest:g} m: the file must '
                          'be in metres (inches or millimetres?)')
    lo, hi = RELIEF_RANGE
    if not lo <= cyl.relief_pressure <= hi:
        raise r.error('cylinders.relief_pressure', f'{cyl.relief_pressure:g} Pa is outside '
                      f'[{lo:g}, {hi:g}] Pa: the file must be in pascals (psi or bar?)')


def _with_bucket_mode(geom: Geometry) -> Geometry:
    """Fix the four-bar's assembly mode at mid-stroke (used by the inverse, eqs. 36-43)."""
    ymid = 0.5 * (geom.cylinders.min_length[4] + geom.cylinders.max_length[4])
    H, G, _ = lkmod.bucket_points(geom, ymid)
    F = geom.linkage.pin_F
    mode = cross((G[0] - F[0], G[1] - F[1]), (H[0] - F[0], H[1] - F[1]))
    return replace(geom, bucket_mode=1 if mode >= 0 else -1)


def _check_strokes(r: ParameterReader, geom: Geometry, samples: int = 201) -> None:
    """Refuse a linkage whose strokes reach a dead point (a triangle that closes)."""
    cyl = geom.cylinders
    for i in (2, 3, 4):
        ys = np.linspace(cyl.min_length[i], cyl.max_length[i], samples)
        margin = lkmod.linkage_margins(geom, i, ys)
        if np.any(~np.isfinite(margin)) or margin.min() < math.sin(math.radians(2.0)):
            raise r.error(
                f'cylinders.max_length[{i}]',
                f"the {cyl.names[i]} cylinder's stroke [{cyl.min_length[i]:.4f}, "
                f'{cyl.max_length[i]:.4f}] m reaches a dead point of its linkage (smallest '
                f'transmission sine {np.nanmin(margin):.3f}): its triangles cannot close')
    lo, hi = geom.joint_range
    if not hi[0] > lo[0]:
        raise r.error('cylinders.min_length', 'swing strokes give no swing arc')
