"""
Parameter files: one reader and one error type for every file of the suite.

Geometry, hydraulics and soil, and teleop files alike are YAML mappings in SI units,
each number with its source beside it.  A file is named by a shipped name (``jd47``,
looked up in ``<package>/params/``) or by a ``.yaml`` path.
"""
from __future__ import annotations

from importlib import resources
import math
from pathlib import Path

import numpy as np


class ParameterError(ValueError):
    """
    A parameter file that is missing, malformed or impossible.

    ``path`` is the file and ``key`` the dotted key at fault (None when the whole file
    is); the message names both.
    """

    def __init__(self, path, message: str, key: str | None = None):
        self.path, self.key = str(path), key
        super().__init__(f'{path}: {key}: {message}' if key else f'{path}: {message}')


def params_path(name: str, package: str = 'backhoe_kinematics') -> Path:
    """Path of a parameter file shipped in ``<package>/params/`` by name (``jd47``)."""
    return Path(str(resources.files(package) / 'params' / f'{name}.yaml'))


def shipped_names(package: str) -> list:
    """Names of the parameter files shipped in ``<package>/params/``."""
    files = resources.files(package) / 'params'
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith('.yaml'))


def read_parameter_file(name_or_path: str | Path, package: str) -> ParameterReader:
    """
    Return a reader over a parameter file.

    The file is a ``.yaml`` path, or the name of one shipped in ``<package>/params/``.
    ParameterError naming the file when it is unknown, cannot be read or is not a YAML
    mapping.
    """
    import yaml

    path = Path(name_or_path)
    if path.suffix not in ('.yaml', '.yml'):
        if str(name_or_path) not in shipped_names(package):
            raise ParameterError(
                name_or_path, f'unknown parameter file: not a .yaml path and not one of '
                f'{shipped_names(package)}')
        path = params_path(str(name_or_path), package)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParameterError(path, f'cannot read: {exc}') from exc
    except yaml.YAMLError as exc:
        raise ParameterError(path, f'not valid YAML: {exc}') from exc
    return ParameterReader(raw, str(path))


class ParameterReader:
    """
    Typed access to a parameter file's nested mapping by dotted keys (``a.b[2].c``).

    Its errors name the file and the key.
    """

    def __init__(self, raw, source: str):
        if not isinstance(raw, dict):
            raise ParameterError(source, 'top level must be a mapping')
        self.raw, self.source = raw, source

    def error(self, key: str, message: str) -> ParameterError:
        """Return the error for ``key`` of this file."""
        return ParameterError(self.source, message, key)

    def get(self, dotted: str):
        """Return the value at a dotted key; ParameterError if it is missing."""
        node = self.raw
        for part in dotted.replace(']', '').replace('[', '.').split('.'):
            try:
                node = node[int(part)] if isinstance(node, list) else node[part]
            except (KeyError, IndexError, ValueError, TypeError):
                raise self.error(dotted, 'missing') from None
        return node

    def text(self, dotted: str, choices=None) -> str:
        """Return a string, one of ``choices`` if given."""
        val = self.get(dotted)
        if not isinstance(val, str) or (choices is not None and val not in choices):
            want = f'one of {list(choices)}' if choices is not None else 'a string'
            raise self.error(dotted, f'{val!r} must be {want}')
        return val

    def flag(self, dotted: str) -> bool:
        """Return a true or false."""
        val = self.get(dotted)
        if not isinstance(val, bool):
            raise self.error(dotted, f'{val!r} must be true or false')
        return val

    def num(self, dotted: str, positive=False, nonnegative=False) -> float:
        """Return a finite number (int or float, not bool), optionally > 0 or >= 0."""
        val = self.get(dotted)
        if isinstance(val, dict) and 'value' in val:
            val = val['value']
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise self.error(dotted, f'{val!r} is not a number')
        val = float(val)
        if not math.isfinite(val) or (positive and val <= 0) or (nonnegative and val < 0):
            what = 'positive' if positive else '>= 0' if nonnegative else 'finite'
            raise self.error(dotted, f'{val!r} must be {what}')
        return val

    def index(self, dotted: str) -> int:
        """Return a non-negative integer (an index, not bool)."""
        val = self.get(dotted)
        if isinstance(val, bool) or not isinstance(val, int) or val < 0:
            raise self.error(dotted, f'{val!r} must be an integer >= 0')
        return val

    def vec(self, dotted: str, n: int, positive=False, nonnegative=False) -> np.ndarray:
        """Return a read-only array of n finite numbers, optionally each > 0 or >= 0."""
        val = self.get(dotted)
        if not isinstance(val, list) or len(val) != n:
            raise self.error(dotted, f'must be a list of {n} numbers, got {val!r}')
        out = []
        for i, v in enumerate(val):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self.error(f'{dotted}[{i}]', f'{v!r} is not a number')
            if (positive and v <= 0) or (nonnegative and v < 0):
                raise self.error(f'{dotted}[{i}]',
                                 f"{v!r} must be {'positive' if positive else '>= 0'}")
            out.append(float(v))
        arr = np.array(out)
        arr.setflags(write=False)
        return arr

    def sense(self, dotted: str) -> int:
        """+1 or -1."""
        val = self.get(dotted)
        if isinstance(val, bool) or val not in (1, -1):
            raise self.error(dotted, f'must be +1 or -1, got {val!r}')
        return int(val)
