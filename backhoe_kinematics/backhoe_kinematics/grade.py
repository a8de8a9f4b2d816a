"""
A design grade: the plane a cut is to be dug to, in the base frame.

The surface is z = height + r tan(slope) at r, the horizontal distance from the swing
axis (the reach), the same at every swing angle: a plane that rises along the reach
(slope > 0) or falls (slope < 0), as a grade set from the machine is.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

MAX_SLOPE = math.radians(80.0)  # rad: a surface steeper than this is no grade


class DesignGrade(NamedTuple):
    """height (m): the surface's z at the swing axis; slope (rad): its rise along the reach."""

    height: float
    slope: float

    @classmethod
    def checked(cls, height: float, slope: float) -> 'DesignGrade':
        """
        Return the grade, or raise ValueError for a bad one.

        Refused: a height or slope that is not finite, a slope beyond +-80 deg (a surface
        that steep is no grade).
        """
        height, slope = float(height), float(slope)
        if not (math.isfinite(height) and math.isfinite(slope)):
            raise ValueError(f'a design grade needs a finite height and slope, not '
                             f'{height!r}, {slope!r}')
        if abs(slope) > MAX_SLOPE:
            raise ValueError(f'a design grade slope of {slope!r} rad is beyond +-80 deg')
        return cls(height, slope)

    def height_at(self, reach):
        """Return the surface's z (m) at reach (m from the swing axis; a float or an array)."""
        return self.height + np.asarray(reach, dtype=float) * math.tan(self.slope)
