"""
numba's ``njit`` (or a stand-in without numba), and the math a kernel hands as ``ops``.

Every kernel of the simulator is written once and runs either way, with the same
results: compiled, or as plain Python (about ten times slower).
"""
from __future__ import annotations

from collections import namedtuple
import math

try:
    from numba import njit
except ImportError:  # plain Python: the same arithmetic, slower
    def njit(*function, **_options):
        """Stand in for numba's decorator: a bare one and one with options leave f as it is."""
        if function and callable(function[0]):
            return function[0]
        return lambda f: f

# The backend argument (``ops``) of the kinematics' scalar functions, for a kernel: a
# namedtuple of compiled functions is a value numba can pass, where the kinematics' own
# MATH backend (a class) is not.
Ops = namedtuple('Ops', 'cos sin arctan2 where')
OPS = Ops(njit(lambda x: math.cos(x)), njit(lambda x: math.sin(x)),
          njit(lambda y, x: math.atan2(y, x)), njit(lambda cond, a, b: a if cond else b))
