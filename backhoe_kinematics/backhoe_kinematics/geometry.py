"""The machine's geometry: DH parameters, the linkage dimensions, cylinders, link masses.

One :class:`Geometry` is loaded once from a parameter file (YAML, SI units) and passed
to every function of the suite; nothing here is global.  The parameter files hold every
number in SI with its source; the inch and pound data of the report and of the public
machine data are converted there, once, never in code.

Conventions (the report's, Frankel "Backhoe Kinematics & Dynamics"):

* DH frames of Table 1: frame 0 at the swing pivot, z0 up; x1 horizontal along the arm,
  y1 = z0 (alpha_1 = 90 deg); z1 = z2 = z3 are the parallel boom, stick and bucket axes.
  Frame i sits at the distal joint O_i of link i, x_i along O_{i-1} -> O_i.
* Joint angles are the DH theta of Table 1 in the branch the report's equations give:
  theta_1 in (-pi/2, pi/2), theta_2 in (-pi, pi), theta_3 in (pi, 2 pi) (eq. 6, 24),
  theta_4 in (pi, 3 pi) (eq. 12, 25).
* An angle theta_xyz is the report's angle at point y between the rays y->x and y->z,
  with the sense the report's figures use: rotating the ray y->z by +theta_xyz about the
  DH joint axis gives the ray y->x.  The dimensions are the report's scalars r_xy and
  theta_xyz; the loader turns them into pin coordinates in the link frames.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

CYLINDER_NAMES = ("swing_1", "swing_2", "boom", "stick", "bucket")
LINK_NAMES = ("swing", "boom", "stick", "bucket")


class GeometryError(ValueError):
    """A parameter file that is missing, malformed, or describes an impossible linkage."""


@dataclass(frozen=True)
class DH:
    """Table 1: link lengths a (m), twists alpha (rad), offsets d (m), arrays of 4."""

    a: np.ndarray
    alpha: np.ndarray
    d: np.ndarray


@dataclass(frozen=True)
class Link:
    """Mass properties of link i in DH frame i: mass (kg), com (m, from frame i's origin),
    inertia (kg m^2, about the COM, frame-i axes)."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Cylinders:
    """The five cylinders in the message order (y_c(1..5)): lengths pin to pin (m),
    bore and rod diameters (m), relief pressure (Pa)."""

    names: tuple
    min_length: np.ndarray
    max_length: np.ndarray
    bore: np.ndarray
    rod: np.ndarray
    relief_pressure: float

    @cached_property
    def min_lengths(self) -> tuple:
        """min_length as plain floats (the one-sample fast path)."""
        return tuple(float(v) for v in self.min_length)

    @cached_property
    def max_lengths(self) -> tuple:
        return tuple(float(v) for v in self.max_length)

    @property
    def area_head(self) -> np.ndarray:
        """Piston (cap-end) area, m^2."""
        return math.pi / 4.0 * self.bore**2

    @property
    def area_rod(self) -> np.ndarray:
        """Annulus (rod-end) area, m^2."""
        return math.pi / 4.0 * (self.bore**2 - self.rod**2)


@dataclass(frozen=True)
class Linkage:
    """The report's constant dimensions (m, rad) and the pins they put in the link frames.

    Swing (Fig. 4, top view): base pins J = (-r_0M, -r_JM), J' = (-r_0M, +r_JM) in the
    base frame; swing-link pins K = r_QK x1 + p_1K_z z1 and K' = r_QK x1 - p_1K_z z1.
    Boom (Fig. 5): A on link 1, B on the boom. Stick (Fig. 6): C on the boom, D on the
    stick.  Bucket (Fig. 7): E and F on the stick, the links FH and GH meet the bucket
    cylinder at H, G on the bucket.  ``sense`` is +1 for the report's arrangement
    (eqs. 4, 6 as printed) and -1 for a mirrored cylinder (the Bobcat's boom).
    """

    r_0M: float
    r_JM: float
    r_QK: float
    p_1K_z: float
    r_1A: float
    theta_01A: float
    r_1B: float
    theta_B12: float
    sense_boom: int
    r_2C: float
    theta_12C: float
    r_2D: float
    theta_D23: float
    sense_stick: int
    r_3F: float
    theta_23F: float
    r_EF: float
    theta_DFE: float
    r_FH: float
    r_GH: float
    r_3G: float
    theta_G34: float

    # Derived (eq. 1-2, 26-27): swing triangle O0-J-K.
    @cached_property
    def r_0J(self) -> float:
        return math.hypot(self.r_0M, self.r_JM)

    @cached_property
    def r_0K(self) -> float:
        return math.hypot(self.r_QK, self.p_1K_z)

    @cached_property
    def theta_10K(self) -> float:
        return math.atan2(self.p_1K_z, self.r_QK)

    @cached_property
    def theta_MJ0(self) -> float:
        return math.atan2(self.r_0M, self.r_JM)

    @cached_property
    def theta_K0Q(self) -> float:
        return math.pi / 2.0 - self.theta_10K

    @cached_property
    def beta_swing(self) -> float:
        """theta_K0J at theta_1 = 0 (eqs. 26-27): atan(r_0M/r_JM) + pi/2 - theta_10K."""
        return self.theta_MJ0 + self.theta_K0Q

    # Pins in their link planes (2-D, x along the link, y = z_i x x_i), m.
    @cached_property
    def pin_A(self) -> tuple:
        """A in frame 1, from O1."""
        return _scaled(self.r_1A, math.pi - self.theta_01A)

    @cached_property
    def pin_B(self) -> tuple:
        """B from O1, in frame-2 axes."""
        return _scaled(self.r_1B, self.theta_B12)

    @cached_property
    def pin_C(self) -> tuple:
        """C in frame 2, from O2."""
        return _scaled(self.r_2C, math.pi - self.theta_12C)

    @cached_property
    def pin_D(self) -> tuple:
        """D from O2, in frame-3 axes."""
        return _scaled(self.r_2D, self.theta_D23)

    @cached_property
    def pin_F(self) -> tuple:
        """F in frame 3, from O3 (on the line O3-D in the report)."""
        return _scaled(self.r_3F, math.pi - self.theta_23F)

    @cached_property
    def pin_E(self) -> tuple:
        """E in frame 3, from O3: theta_DFE from the ray F->(away from O3)."""
        F, e = self.pin_F, _dir(math.pi - self.theta_23F - self.theta_DFE)
        return (F[0] + self.r_EF * e[0], F[1] + self.r_EF * e[1])

    @cached_property
    def pin_G(self) -> tuple:
        """G from O3, in frame-4 axes."""
        return _scaled(self.r_3G, self.theta_G34)


@dataclass(frozen=True)
class Geometry:
    """Everything the suite knows about one machine. Built by :func:`load_geometry`."""

    name: str
    source: str
    dh: DH
    linkage: Linkage
    cylinders: Cylinders
    links: tuple
    joint_limits_min: np.ndarray
    joint_limits_max: np.ndarray
    gravity: float
    bucket_mode: int  # sign of (G-F) x (H-F): the four-bar's assembly mode (eqs. 36-43)

    @cached_property
    def joint_range(self) -> tuple:
        """(min, max) joint angles the cylinder strokes allow, rad (report convention)."""
        from . import linkage

        return linkage.stroke_joint_range(self)


def _dir(angle: float) -> tuple:
    return (math.cos(angle), math.sin(angle))


def _scaled(length: float, angle: float) -> tuple:
    return (length * math.cos(angle), length * math.sin(angle))


# ---------------------------------------------------------------------------------------
# Loading


def available_geometries() -> list:
    """Names of the parameter files shipped with the package."""
    files = resources.files("backhoe_kinematics") / "params"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".yaml"))


def params_path(name: str, package: str = "backhoe_kinematics") -> Path:
    """Path of a parameter file shipped in ``<package>/params/`` by name (``jd47``)."""
    return Path(str(resources.files(package) / "params" / f"{name}.yaml"))


def read_parameter_file(name_or_path: str | Path, package: str, what: str) -> tuple:
    """(path, parsed YAML) of a parameter file: a ``.yaml`` path, or the name of one
    shipped in ``<package>/params/``.  GeometryError naming the file when it cannot be
    read or is not YAML.  Every package's parameter loader starts here."""
    import yaml

    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = params_path(str(name_or_path), package)
    try:
        return path, yaml.safe_load(path.read_text())
    except OSError as exc:
        raise GeometryError(f"{path}: cannot read {what}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise GeometryError(f"{path}: not valid YAML: {exc}") from exc


def load_geometry(name_or_path: str | Path = "jd47") -> Geometry:
    """Load a machine from a shipped name or a YAML path; raise GeometryError if bad."""
    if Path(name_or_path).suffix not in (".yaml", ".yml") and str(name_or_path) not in available_geometries():
        raise GeometryError(
            f"unknown geometry {name_or_path!r}: not a .yaml path and not one of "
            f"{available_geometries()}"
        )
    path, raw = read_parameter_file(name_or_path, "backhoe_kinematics", "parameter file")
    return geometry_from_dict(raw, source=str(path))


def geometry_from_dict(raw: dict, source: str = "<dict>", check_strokes: bool = True) -> Geometry:
    """Build and validate a Geometry from the parameter file's mapping.

    ``check_strokes=False`` skips only the dead-point check of the strokes (the fit
    script explores linkages that have them and penalises them itself).
    """
    r = ParameterReader(raw, source)
    dh = DH(
        a=r.vec("dh.a", 4, positive=True),
        alpha=r.vec("dh.alpha", 4),
        d=r.vec("dh.d", 4),
    )
    # Table 1's structure is what eqs. 13-25 are solved for: a swing joint with a 90 deg
    # twist, then three parallel axes with no offsets.  Another arm needs other equations.
    if not (np.allclose(dh.alpha, [math.pi / 2, 0, 0, 0], atol=1e-9) and
            np.allclose(dh.d[1:], 0.0, atol=1e-12)):
        raise GeometryError(
            f"{source}: dh.alpha must be [pi/2, 0, 0, 0] and dh.d[1:] zero (Table 1)")
    lk = {}
    for key in ("r_0M", "r_JM", "r_QK", "p_1K_z"):
        lk[key] = r.num(f"linkage.swing.{key}", positive=True)
    for key in ("r_1A", "r_1B"):
        lk[key] = r.num(f"linkage.boom.{key}", positive=True)
    for key in ("theta_01A", "theta_B12"):
        lk[key] = r.num(f"linkage.boom.{key}")
    lk["sense_boom"] = r.sense("linkage.boom.sense")
    for key in ("r_2C", "r_2D"):
        lk[key] = r.num(f"linkage.stick.{key}", positive=True)
    for key in ("theta_12C", "theta_D23"):
        lk[key] = r.num(f"linkage.stick.{key}")
    lk["sense_stick"] = r.sense("linkage.stick.sense")
    for key in ("r_3F", "r_EF", "r_FH", "r_GH", "r_3G"):
        lk[key] = r.num(f"linkage.bucket.{key}", positive=True)
    for key in ("theta_23F", "theta_DFE", "theta_G34"):
        lk[key] = r.num(f"linkage.bucket.{key}")
    linkage = Linkage(**lk)

    cyl = Cylinders(
        names=CYLINDER_NAMES,
        min_length=r.vec("cylinders.min_length", 5, positive=True),
        max_length=r.vec("cylinders.max_length", 5, positive=True),
        bore=r.vec("cylinders.bore", 5, positive=True),
        rod=r.vec("cylinders.rod", 5, positive=True),
        relief_pressure=r.num("cylinders.relief_pressure", positive=True),
    )
    for i, n in enumerate(CYLINDER_NAMES):
        if not cyl.min_length[i] < cyl.max_length[i]:
            raise GeometryError(f"{source}: cylinders.{n}: min_length >= max_length")
        if not cyl.rod[i] < cyl.bore[i]:
            raise GeometryError(f"{source}: cylinders.{n}: rod diameter >= bore")

    links = []
    raw_links = r.get("links")
    if not isinstance(raw_links, list) or len(raw_links) != 4:
        raise GeometryError(f"{source}: links: expected a list of 4 (swing, boom, stick, bucket)")
    for i, name in enumerate(LINK_NAMES):
        p = f"links[{i}]"
        mass = r.num(f"{p}.mass", positive=True)
        com = r.vec(f"{p}.com", 3)
        inertia = np.asarray(r.vec(f"{p}.inertia", 9)).reshape(3, 3)
        if not np.allclose(inertia, inertia.T, atol=1e-9):
            raise GeometryError(f"{source}: {p}.inertia is not symmetric")
        ev = np.linalg.eigvalsh(inertia)
        if ev.min() <= 0 or ev[0] + ev[1] < ev[2] * (1 - 1e-9):
            raise GeometryError(f"{source}: {p}.inertia is not a physical inertia tensor")
        links.append(Link(name=name, mass=mass, com=com, inertia=inertia))

    jmin = r.vec("joint_limits.min", 4)
    jmax = r.vec("joint_limits.max", 4)
    if np.any(jmin >= jmax):
        raise GeometryError(f"{source}: joint_limits: min >= max")
    geom = Geometry(
        name=str(r.get("name")),
        source=source,
        dh=dh,
        linkage=linkage,
        cylinders=cyl,
        links=tuple(links),
        joint_limits_min=jmin,
        joint_limits_max=jmax,
        gravity=r.num("gravity", positive=True),
        bucket_mode=1,
    )
    geom = _with_bucket_mode(geom)
    if check_strokes:
        _check_strokes(geom)
    return geom


class ParameterReader:
    """Typed access to a parameter file's nested mapping, with errors naming file and key
    (the geometry's and the dynamics' loaders)."""

    def __init__(self, raw, source):
        if not isinstance(raw, dict):
            raise GeometryError(f"{source}: top level must be a mapping")
        self.raw, self.source = raw, source

    def get(self, dotted):
        node = self.raw
        for part in dotted.replace("]", "").replace("[", ".").split("."):
            try:
                node = node[int(part)] if isinstance(node, list) else node[part]
            except (KeyError, IndexError, ValueError, TypeError):
                raise GeometryError(f"{self.source}: missing key {dotted}") from None
        return node

    def num(self, dotted, positive=False, nonnegative=False) -> float:
        val = self.get(dotted)
        if isinstance(val, dict) and "value" in val:
            val = val["value"]
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise GeometryError(f"{self.source}: {dotted} = {val!r} is not a number")
        val = float(val)
        if not math.isfinite(val) or (positive and val <= 0) or (nonnegative and val < 0):
            what = "positive" if positive else ">= 0" if nonnegative else "finite"
            raise GeometryError(f"{self.source}: {dotted} = {val!r} must be {what}")
        return val

    def vec(self, dotted, n, positive=False, nonnegative=False) -> np.ndarray:
        val = self.get(dotted)
        if not isinstance(val, list) or len(val) != n:
            raise GeometryError(f"{self.source}: {dotted} must be a list of {n} numbers")
        out = []
        for i, v in enumerate(val):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise GeometryError(f"{self.source}: {dotted}[{i}] = {v!r} is not a number")
            if (positive and v <= 0) or (nonnegative and v < 0):
                raise GeometryError(f"{self.source}: {dotted}[{i}] = {v!r} must be "
                                    f"{'positive' if positive else '>= 0'}")
            out.append(float(v))
        arr = np.array(out)
        arr.setflags(write=False)
        return arr

    def sense(self, dotted) -> int:
        val = self.get(dotted)
        if val not in (1, -1):
            raise GeometryError(f"{self.source}: {dotted} must be +1 or -1, got {val!r}")
        return int(val)


def _with_bucket_mode(geom: Geometry) -> Geometry:
    """Fix the four-bar's assembly mode at mid-stroke (used by the inverse, eqs. 36-43)."""
    from . import linkage as lkmod

    ymid = 0.5 * (geom.cylinders.min_length[4] + geom.cylinders.max_length[4])
    H, G, _ = lkmod.bucket_points(geom, ymid)
    F = geom.linkage.pin_F
    cross = (G[0] - F[0]) * (H[1] - F[1]) - (G[1] - F[1]) * (H[0] - F[0])
    return replace(geom, bucket_mode=1 if cross >= 0 else -1)


def _check_strokes(geom: Geometry, samples: int = 201) -> None:
    """Refuse a linkage whose strokes reach a dead point (a triangle that closes)."""
    from . import linkage as lkmod

    cyl = geom.cylinders
    for i in (2, 3, 4):
        ys = np.linspace(cyl.min_length[i], cyl.max_length[i], samples)
        margin = lkmod.linkage_margins(geom, i, ys)
        if np.any(~np.isfinite(margin)) or margin.min() < math.sin(math.radians(2.0)):
            raise GeometryError(
                f"{geom.source}: the {cyl.names[i]} cylinder's stroke "
                f"[{cyl.min_length[i]:.4f}, {cyl.max_length[i]:.4f}] m reaches a dead "
                f"point of its linkage (smallest transmission sine {np.nanmin(margin):.3f})"
            )
    lo, hi = geom.joint_range
    if not hi[0] > lo[0]:
        raise GeometryError(f"{geom.source}: swing strokes give no swing arc")
