"""
numba's ``njit``, or without numba a stand-in that leaves functions as they are.

Every kernel of the simulator is written once and runs either way, with the same
results: compiled, or as plain Python (about ten times slower).
"""
from __future__ import annotations

try:
    from numba import njit
except ImportError:  # plain Python: the same arithmetic, slower
    def njit(*function, **_options):
        """Stand in for numba's decorator: a bare one and one with options leave f as it is."""
        if function and callable(function[0]):
            return function[0]
        return lambda f: f
