"""
The terrain the bucket digs, and the soil the bucket carries.

A height field over the reachable area (cells of ``resolution`` m, heights in m, base
frame).  The bucket's cutting edge is a segment of the bucket's width across the arm's
plane at the tip.  A cell under the edge, with the edge below its surface, is cut down to
the lowest the edge went in it once the edge has left it (so the depth of cut at the tip
is the uncut soil's, and a bucket pushed straight down meets the soil it pushes into).
What is cut goes into the bucket up to its heaped capacity, the rest is pushed ahead as a
surcharge (a heap against the blade that loads the cutting wedge, :mod:`.soil`).  The
bucket holds it while its teeth are in their cut and lets it go once it is lifted clear of
the ground (as for pouring): it runs back into the cut (:func:`_fill_cut`, nearest the
edge first, up to the ground), and what the cut cannot take is left in front of the edge,
as high as the wedge took it and falling away at the angle of repose; front is the way the
heap was pushed (from where it began to gather to where it last grew).  Let go only once
clear, it lands under a bucket already above it: the teeth do not meet it again on the
way out.
With phi (eq. 16) past the dump angle and the tip above the ground (the terrain under it
and the flat ground, so not in its own trench) the bucket pours its load at the dump rate
onto the cell under the tip.

Loose soil settles to its angle of repose (:func:`_relax`): wherever two neighbouring
cells (the 8 around a cell, diagonals sqrt(2) cells apart) differ in height by more than
tan(repose) times their distance plus ``REPOSE_TOLERANCE``, half the excess moves from
the higher to the lower, in ``SWEEPS`` passes a physics millisecond over the cells that
moved last (a box around them, empty once the terrain is at rest).  Each cell keeps the
thickness of loose soil on it (what was spilled, poured or slumped onto it): only that
moves, unless the intact soil below it stands higher above the neighbour than its
critical height (:func:`.soil.critical_height`, 4 c / gamma tan(45 deg + phi / 2); 0
for a soil without cohesion), when the wall fails and slumps too.  So a pour forms a
cone at the angle of repose, the spill's edge slumps into the open cut, a cut in sand
slumps to the angle of repose as it is cut, and one in loam or clay stands as cut (2.3
and 4.4 m critical heights, deeper than the arm digs); a wall that stands for a while and
then fails is not modelled.  A cell with an open cut (the teeth in it) takes no part in the
settling until it is cut, so the teeth meet the soil as it stood.

Nothing is lost: the terrain's volume plus the bucket's plus the surcharge's is
constant (a cell outside the grid is the flat ground, never cut; soil settles between
cells of the grid only).

Only the cells around the edge and those still settling are touched in a step
(:func:`terrain_step`, compiled).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .compiled import njit
from .soil import critical_height

# Entries of the grid's constants (see Terrain.grid).
(G_X0, G_Y0, G_RES, G_NX, G_NY, G_GROUND, G_WIDTH, G_CAPACITY, G_DUMP_ANGLE, G_DUMP_RATE,
 G_REPOSE, G_STAND) = range(12)
# Entries of the bucket's state (Terrain.load): what it holds and has poured, and where
# the tip was when the surcharge began to gather and when it last grew (x, y, m): the
# heap is pushed from the one toward the other.
(L_VOLUME, L_SURCHARGE, L_DUMPED, L_DUMPS, L_POURING, L_FROM_X, L_FROM_Y, L_TO_X, L_TO_Y,
 L_SIZE) = range(10)
PENDING = 512  # cells the edge can have open at once (a 0.4 m edge spans about 10)
CLEARANCE = 0.05  # m: the tip this far above the surface is out of the soil, for pouring
REPOSE_TOLERANCE = 1e-4  # m: the height two neighbours may differ by beyond the repose
SWEEPS = 2  # settling passes a physics millisecond: loose soil runs down at up to 100 m/s
# The neighbours a cell settles with, each pair once: (di, dj) and their distance in cells.
_NEIGHBOURS = ((1, 0, 1.0), (0, 1, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
# The box of cells to settle (Terrain.active): i0, i1, j0, j1, empty when i0 > i1.
A_I0, A_I1, A_J0, A_J1 = range(4)


@njit(cache=True)
def _cell(g, x, y):
    """Return the (i, j) of the cell holding (x, y), or (-1, -1) outside the grid."""
    i = int(math.floor((x - g[G_X0]) / g[G_RES]))
    j = int(math.floor((y - g[G_Y0]) / g[G_RES]))
    if i < 0 or j < 0 or i >= int(g[G_NX]) or j >= int(g[G_NY]):
        return -1, -1
    return i, j


@njit(cache=True)
def _height(h, g, i, j):
    """Height of cell (i, j); the flat ground outside the grid."""
    if i < 0 or j < 0 or i >= h.shape[0] or j >= h.shape[1]:
        return g[G_GROUND]
    return h[i, j]


@njit(cache=True)
def surface_at(h, g, x, y):
    """
    Terrain height (m) at (x, y): its cell's, the flat ground outside the grid.

    The teeth's own cell is not cut while they are in it, so under them this is the
    uncut soil's surface: the depth of cut.
    """
    i, j = _cell(g, x, y)
    return _height(h, g, i, j)


@njit(cache=True)
def _under_edge(g, i, j, tip, cs, ss, half_width, half_length):
    """Whether cell (i, j)'s centre is on the edge's strip: its width, half_length each way."""
    cx = g[G_X0] + (i + 0.5) * g[G_RES] - tip[0]
    cy = g[G_Y0] + (j + 0.5) * g[G_RES] - tip[1]
    across = -ss * cx + cs * cy
    along = cs * cx + ss * cy
    return abs(across) <= half_width and abs(along) <= half_length


@njit(cache=True)
def heap_length(slope, width, volume):
    """
    Length (m) ahead of a blade of width (m) of a heap of volume (m^3) pushed ahead of it.

    The heap is as wide as the blade and falls away from it at slope (tan of the angle of
    repose): a prism of triangular section, volume = w h_s^2 / (2 slope), its height at
    the blade h_s = slope times the length.  What the wedge carries (:mod:`.soil`) and what
    is left when the bucket comes out.
    """
    if not volume > 0.0:
        return 0.0
    return math.sqrt(2.0 * volume / (width * slope))


@njit(cache=True)
def _heap_height(g, load):
    """Height (m) at the blade of the surcharge in load (:func:`heap_length`)."""
    slope = g[G_REPOSE]
    return slope * heap_length(slope, g[G_WIDTH], load[L_SURCHARGE])


@njit(cache=True)
def _touch(active, i, j):
    """Put cell (i, j) in the box of cells to settle."""
    if active[A_I0] > active[A_I1]:
        active[A_I0], active[A_I1], active[A_J0], active[A_J1] = i, i, j, j
        return
    active[A_I0], active[A_I1] = min(active[A_I0], i), max(active[A_I1], i)
    active[A_J0], active[A_J1] = min(active[A_J0], j), max(active[A_J1], j)


@njit(cache=True)
def _relax(h, loose, g, frozen, active, sweeps):
    """
    Settle the cells in the box active toward the angle of repose, in sweeps passes.

    Each pass takes every pair of neighbours with a cell in the box (grown by one) once:
    past tan(repose) x their distance by more than REPOSE_TOLERANCE, half the excess
    moves down (equal cells: heights move as volumes), as far as the higher cell has loose
    soil, all of it where its intact soil stands more than the critical height above the
    lower cell; what moves is loose where it lands.  The box becomes the cells that moved,
    so a terrain at rest costs nothing.  Cells with an open cut (frozen) stay.
    """
    nx, ny = h.shape
    slope_res, stand = g[G_REPOSE] * g[G_RES], g[G_STAND]
    for _ in range(sweeps):
        if active[A_I0] > active[A_I1]:
            return
        i0, i1 = max(active[A_I0] - 1, 0), min(active[A_I1] + 1, nx - 1)
        j0, j1 = max(active[A_J0] - 1, 0), min(active[A_J1] + 1, ny - 1)
        active[A_I0], active[A_I1] = nx, -1  # empty, for the cells that move now
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                if frozen[i, j]:
                    continue
                for di, dj, dist in _NEIGHBOURS:
                    a, b = i + di, j + dj
                    if a >= nx or b < 0 or b >= ny or frozen[a, b]:
                        continue
                    if h[i, j] >= h[a, b]:
                        hi_i, hi_j, lo_i, lo_j = i, j, a, b
                    else:
                        hi_i, hi_j, lo_i, lo_j = a, b, i, j
                    excess = h[hi_i, hi_j] - h[lo_i, lo_j] - slope_res * dist
                    if not excess > REPOSE_TOLERANCE:
                        continue
                    m = 0.5 * excess
                    if h[hi_i, hi_j] - loose[hi_i, hi_j] - h[lo_i, lo_j] <= stand:
                        m = min(m, loose[hi_i, hi_j])  # the intact soil stands
                        if not m > 0.0:
                            continue
                    h[hi_i, hi_j] -= m
                    h[lo_i, lo_j] += m
                    loose[hi_i, hi_j] = max(loose[hi_i, hi_j] - m, 0.0)
                    loose[lo_i, lo_j] += m
                    _touch(active, i, j)
                    _touch(active, a, b)


@njit(cache=True)
def _deposit(h, loose, g, active, tip, cs, ss, ahead_x, ahead_y, volume):
    """
    Leave the heap pushed ahead of the edge where it stood: volume (m^3), loose.

    Ahead: the unit vector (ahead_x, ahead_y).  The heap as the wedge sees it
    (:func:`heap_length`): the edge's width across, highest at the edge and falling
    at the angle of repose to nothing a heap's length ahead; each cell of it raised in
    proportion to the heap's height over its centre, together by volume.  Where it covers
    no cell's centre, the tip's own cell takes it all.  False if the tip is off the grid
    (nothing is left).
    """
    res, half = g[G_RES], 0.5 * g[G_WIDTH]
    length = max(heap_length(g[G_REPOSE], g[G_WIDTH], volume), res)
    reach = half + length
    i0, j0 = _cell(g, tip[0] - reach, tip[1] - reach)
    i1, j1 = _cell(g, tip[0] + reach, tip[1] + reach)
    total = 0.0
    if i0 >= 0 and i1 >= 0:
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                total += _heap_share(g, i, j, tip, cs, ss, ahead_x, ahead_y, half, length)
    if not total > 0.0:
        i, j = _cell(g, tip[0], tip[1])
        if i < 0:
            return False
        h[i, j] += volume / (res * res)
        loose[i, j] += volume / (res * res)
        _touch(active, i, j)
        return True
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            share = _heap_share(g, i, j, tip, cs, ss, ahead_x, ahead_y, half, length)
            if share > 0.0:
                dh = volume * share / (total * res * res)
                h[i, j] += dh
                loose[i, j] += dh
                _touch(active, i, j)
    return True


@njit(cache=True)
def _fill_cut(h, loose, g, active, tip, cs, ss, volume):
    """
    Run volume (m^3) of the heap back into the cut the edge leaves; return what is left.

    The cut: the cells on the edge's strip (its width across, the arm's plane along)
    below the flat ground.  Nearest the tip along the plane first, each is filled with
    loose soil up to the ground, until the volume is used; what the cut cannot take is
    left (for :func:`_deposit`).
    """
    nx, ny = h.shape
    res, half, ground = g[G_RES], 0.5 * g[G_WIDTH], g[G_GROUND]
    along = np.empty(nx * ny)
    where = np.empty(nx * ny, dtype=np.int64)
    n = 0
    for i in range(nx):
        cx = g[G_X0] + (i + 0.5) * res - tip[0]
        for j in range(ny):
            if not h[i, j] < ground:
                continue
            cy = g[G_Y0] + (j + 0.5) * res - tip[1]
            if abs(-ss * cx + cs * cy) <= half:
                along[n] = abs(cs * cx + ss * cy)
                where[n] = i * ny + j
                n += 1
    for k in np.argsort(along[:n]):
        if not volume > 0.0:
            break
        i, j = where[k] // ny, where[k] % ny
        dh = min(ground - h[i, j], volume / (res * res))
        h[i, j] += dh
        loose[i, j] += dh
        volume -= dh * res * res
        _touch(active, i, j)
    return max(volume, 0.0)


@njit(cache=True)
def _heap_share(g, i, j, tip, cs, ss, ahead_x, ahead_y, half, length):
    """Return the heap's height over cell (i, j)'s centre per its height at the edge (0 off it)."""
    cx = g[G_X0] + (i + 0.5) * g[G_RES] - tip[0]
    cy = g[G_Y0] + (j + 0.5) * g[G_RES] - tip[1]
    across = -ss * cx + cs * cy
    ahead = ahead_x * cx + ahead_y * cy
    if abs(across) > half or ahead < 0.0 or ahead > length:
        return 0.0
    return 1.0 - ahead / length


@njit(cache=True)
def terrain_step(h, loose, g, pend, npend, frozen, active, load, tip, phi, swing, dt):
    """
    Advance the terrain and the bucket's load by a step of dt (s).

    h (nx, ny) heights, loose (nx, ny) the loose soil's thickness on them, g the grid's
    constants, pend (PENDING, 3) the open cuts (i, j, lowest edge height), npend (1,)
    their count, frozen (nx, ny) 1 where a cut is open, active (4,) the box still
    settling, load the bucket's state; tip (3, m) of the teeth, phi of eq. 16, swing
    theta_1 (rad).  Returns the surface's height at the tip and the heap's at the blade
    (m, :meth:`Terrain.heap_height`).
    """
    cs, ss = math.cos(swing), math.sin(swing)
    gathered = load[L_SURCHARGE]
    _make_cuts(h, loose, g, pend, npend, frozen, active, load, tip, cs, ss)
    _open_cuts(h, g, pend, npend, frozen, tip, cs, ss)
    if load[L_SURCHARGE] > gathered:  # the heap grew: where it is pushed
        if gathered == 0.0:
            load[L_FROM_X], load[L_FROM_Y] = tip[0], tip[1]
        load[L_TO_X], load[L_TO_Y] = tip[0], tip[1]
    surface = surface_at(h, g, tip[0], tip[1])
    out_of_soil = tip[2] >= surface
    above = tip[2] > max(surface, g[G_GROUND]) + CLEARANCE  # not in a trench of its own
    if above and load[L_SURCHARGE] > 0.0:
        _let_heap_go(h, loose, g, active, load, tip, cs, ss)
    # Opened above the ground, the bucket pours onto the cell under the tip.
    if phi >= g[G_DUMP_ANGLE] and above and load[L_VOLUME] > 0.0:
        _pour(h, loose, g, active, load, tip, dt)
    if not out_of_soil:
        load[L_POURING] = 0.0
    _relax(h, loose, g, frozen, active, max(1, int(round(SWEEPS * dt / 1e-3))))
    return surface, _heap_height(g, load)


@njit(cache=True)
def _make_cuts(h, loose, g, pend, npend, frozen, active, load, tip, cs, ss):
    """
    Make the open cuts the edge has left (or risen out of): into the bucket, the rest ahead.

    Left by a cell's length: a cut is opened on the cell the edge is in, and made once
    the edge is half a cell past it, so that teeth jittering across a cell's border do
    not cut away the soil ahead of them.
    """
    res, half = g[G_RES], 0.5 * g[G_WIDTH]
    k = 0
    while k < npend[0]:
        i, j, z = int(pend[k, 0]), int(pend[k, 1]), pend[k, 2]
        if _under_edge(g, i, j, tip, cs, ss, half, res) and tip[2] < h[i, j]:
            k += 1
            continue
        cut = (h[i, j] - z) * res * res
        if cut > 0.0:
            loose[i, j] = max(loose[i, j] - (h[i, j] - z), 0.0)
            h[i, j] = z
            room = max(g[G_CAPACITY] - load[L_VOLUME], 0.0)
            into = min(cut, room)
            load[L_VOLUME] += into
            load[L_SURCHARGE] += cut - into
        frozen[i, j] = 0
        _touch(active, i, j)
        npend[0] -= 1
        last = npend[0]
        pend[k, 0], pend[k, 1], pend[k, 2] = pend[last, 0], pend[last, 1], pend[last, 2]


@njit(cache=True)
def _open_cuts(h, g, pend, npend, frozen, tip, cs, ss):
    """Open a cut on each cell the edge is in now below its surface, or deepen it."""
    res, half = g[G_RES], 0.5 * g[G_WIDTH]
    # The box around the edge's strip (its width across, half a cell along): every cell
    # whose centre is on the strip has its centre in the box.
    reach_x = abs(ss) * half + abs(cs) * 0.5 * res
    reach_y = abs(cs) * half + abs(ss) * 0.5 * res
    i0, j0 = _cell(g, tip[0] - reach_x, tip[1] - reach_y)
    i1, j1 = _cell(g, tip[0] + reach_x, tip[1] + reach_y)
    if i0 < 0 or i1 < 0:
        return
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if not (_under_edge(g, i, j, tip, cs, ss, half, 0.5 * res) and tip[2] < h[i, j]):
                continue
            found = False
            for m in range(npend[0]):
                if int(pend[m, 0]) == i and int(pend[m, 1]) == j:
                    pend[m, 2] = min(pend[m, 2], tip[2])
                    found = True
                    break
            if not found and npend[0] < pend.shape[0]:
                pend[npend[0], 0], pend[npend[0], 1], pend[npend[0], 2] = i, j, tip[2]
                npend[0] += 1
                frozen[i, j] = 1


@njit(cache=True)
def _let_heap_go(h, loose, g, active, load, tip, cs, ss):
    """
    Let the heap go, the bucket lifted clear of the ground: it runs back into the cut.

    What the cut cannot take is left in front of the edge, the way the heap was pushed
    (toward the machine if it was gathered in one place, as a backhoe digs).
    """
    left = _fill_cut(h, loose, g, active, tip, cs, ss, load[L_SURCHARGE])
    ax, ay = load[L_TO_X] - load[L_FROM_X], load[L_TO_Y] - load[L_FROM_Y]
    n = math.hypot(ax, ay)
    if n > 0.0:
        ax, ay = ax / n, ay / n
    else:
        ax, ay = -cs, -ss
    if left > 0.0 and not _deposit(h, loose, g, active, tip, cs, ss, ax, ay, left):
        load[L_SURCHARGE] = left
    else:
        load[L_SURCHARGE] = 0.0


@njit(cache=True)
def _pour(h, loose, g, active, load, tip, dt):
    """
    Pour dt (s) of the bucket's load onto the cell under the tip.

    A dump is counted once, from its first pour to the next time the bucket is in the soil.
    """
    res = g[G_RES]
    i, j = _cell(g, tip[0], tip[1])
    if i < 0:
        return
    dv = min(load[L_VOLUME], g[G_DUMP_RATE] * dt)
    h[i, j] += dv / (res * res)
    loose[i, j] += dv / (res * res)
    _touch(active, i, j)
    load[L_VOLUME] -= dv
    load[L_DUMPED] += dv
    if load[L_POURING] == 0.0:
        load[L_DUMPS] += 1.0
        load[L_POURING] = 1.0


def neighbour_pairs(x):
    """
    Yield (x at a cell, x at its neighbour, their distance in cells) for each neighbour.

    The pairs :func:`_relax` settles (_NEIGHBOURS), each once: views of x (nx, ny).
    """
    nx, ny = x.shape
    for di, dj, dist in _NEIGHBOURS:
        lo, hi = max(0, -dj), ny - max(0, dj)
        yield x[:nx - di, lo:hi], x[di:, lo + dj:hi + dj], dist


def neighbour_slopes(heights, resolution: float) -> np.ndarray:
    """Return |rise| / run (m/m) of every pair of neighbours, flat; heights (nx, ny) m."""
    h = np.asarray(heights, dtype=float)
    return np.concatenate([(np.abs(a - b) / (dist * resolution)).ravel()
                           for a, b, dist in neighbour_pairs(h)])


class Load(NamedTuple):
    """The bucket's load: held and pushed ahead (m^3), poured so far (m^3), and pours."""

    volume: float
    surcharge: float
    dumped: float
    dumps: int


class Terrain:
    """The height field and the bucket's load, as numpy arrays the compiled step shares."""

    def __init__(self, soil, bucket):
        self.soil, self.bucket = soil, bucket
        res = soil.resolution
        nx = int(round((soil.x_range[1] - soil.x_range[0]) / res))
        ny = int(round((soil.y_range[1] - soil.y_range[0]) / res))
        self.grid = np.array([soil.x_range[0], soil.y_range[0], res, nx, ny,
                              soil.ground_height, bucket.width, bucket.capacity,
                              bucket.dump_angle, bucket.dump_rate,
                              math.tan(soil.material.repose_angle),
                              critical_height(soil.material)], dtype=float)
        self.heights = np.empty((nx, ny))
        self.loose = np.zeros((nx, ny))
        self.pending = np.zeros((PENDING, 3))
        self.npending = np.zeros(1, dtype=np.int64)
        self.frozen = np.zeros((nx, ny), dtype=np.uint8)
        self.active = np.zeros(4, dtype=np.int64)
        self.load = np.zeros(L_SIZE)
        self.reset()

    def reset(self) -> None:
        """Flatten the terrain to the ground height and empty the bucket."""
        self.heights[:] = self.soil.ground_height
        self.loose[:] = 0.0
        self.npending[0] = 0
        self.frozen[:] = 0
        self.active[:] = (0, -1, 0, -1)  # nothing to settle
        self.load[:] = 0.0

    @property
    def arrays(self) -> tuple:
        """terrain_step's first arguments, in its order (it changes them in place)."""
        return (self.heights, self.loose, self.grid, self.pending, self.npending,
                self.frozen, self.active, self.load)

    def step(self, tip, phi: float, swing: float, dt: float) -> tuple:
        """Advance by dt (s) with the teeth at tip (3, m); (surface, heap): terrain_step's."""
        return terrain_step(*self.arrays, tip, phi, swing, dt)

    @property
    def cell_area(self) -> float:
        return self.grid[G_RES] ** 2

    def volume(self) -> float:
        """Soil above the grid's floor z = ground - 10 m, in the cells (m^3): for balances."""
        return float(np.sum(self.heights - (self.soil.ground_height - 10.0)) * self.cell_area)

    def cell_centres(self) -> tuple:
        """(x (nx,), y (ny,)) of the cells' centres, m."""
        g = self.grid
        return (g[G_X0] + (np.arange(int(g[G_NX])) + 0.5) * g[G_RES],
                g[G_Y0] + (np.arange(int(g[G_NY])) + 0.5) * g[G_RES])

    def heap_height(self) -> float:
        """Height (m) at the blade of the surcharge pushed ahead now (:func:`heap_length`)."""
        return _heap_height(self.grid, self.load)

    def bucket_load(self) -> Load:
        """Return the bucket's load now."""
        ld = self.load
        return Load(float(ld[L_VOLUME]), float(ld[L_SURCHARGE]), float(ld[L_DUMPED]),
                    int(ld[L_DUMPS]))

    def slopes(self) -> np.ndarray:
        """Return the slope (m/m) between every two neighbours (:func:`neighbour_slopes`)."""
        return neighbour_slopes(self.heights, self.grid[G_RES])

    def points(self) -> np.ndarray:
        """Return the cells' centres at their heights, (nx ny, 3) float32 m: its cloud."""
        x, y = self.cell_centres()
        X, Y = np.meshgrid(x, y, indexing='ij')
        return np.column_stack([X.ravel(), Y.ravel(), self.heights.ravel()]).astype(np.float32)
