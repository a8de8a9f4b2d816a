"""
The soil.

The fundamental earthmoving equation against the textbook passive wedges, the named soils,
and a terrain that the bucket cuts, fills from and dumps on, with nothing lost.
"""
from __future__ import annotations

import math
import os

from backhoe_dynamics.params import load_dynamics_params, load_soil_material, soil_names
from backhoe_dynamics.sim import Command, Simulator
from backhoe_dynamics.soil import (cutting_force, S_COHESION, S_DELTA, S_GAMMA, S_PHI, S_SIZE,
                                   S_WIDTH, soil_constants)
from backhoe_dynamics.terrain import L_DUMPED, L_DUMPS, L_SURCHARGE, L_VOLUME
import backhoe_kinematics as bk
from backhoe_kinematics.grade import DesignGrade
from conftest import machine_share
import numpy as np
import pytest


def _blade(gamma, phi_deg, delta_deg=0.0, cohesion=0.0, width=1.0):
    c = np.zeros(S_SIZE)
    c[S_GAMMA], c[S_PHI], c[S_DELTA] = gamma, math.radians(phi_deg), math.radians(delta_deg)
    c[S_COHESION], c[S_WIDTH] = cohesion, width
    return c


def test_a_smooth_vertical_blade_meets_rankines_passive_pressure():
    """
    Rankine's passive earth pressure on a smooth vertical wall.

    Any soil-mechanics text, e.g. Craig's Soil Mechanics, ch. 11: K_p = tan^2(45 + phi/2)
    = 3 for phi = 30 deg, so 1/2 gamma d^2 K_p = 2430 N per metre for gamma = 18 kN/m^3 and
    d = 0.3 m, on a failure plane at 45 - phi/2 = 30 deg; a cohesion c adds 2 c d sqrt(K_p)
    (10.392 kN for 10 kPa).
    """
    H, V, beta = cutting_force(_blade(18e3, 30.0), math.pi / 2, 0.3)
    assert H == pytest.approx(2430.0, abs=1e-6)
    assert V == pytest.approx(0.0, abs=1e-6)
    assert math.degrees(beta) == pytest.approx(30.0, abs=1e-4)
    H, _, _ = cutting_force(_blade(18e3, 30.0, cohesion=10e3), math.pi / 2, 0.3)
    assert H == pytest.approx(2430.0 + 2 * 10e3 * 0.3 * math.sqrt(3.0), abs=1e-6)


def test_a_rough_vertical_blade_meets_coulombs_passive_wedge():
    """
    Coulomb's passive wedge with wall friction delta.

    Das, Principles of Geotechnical Engineering, the table of Coulomb's K_p for a
    vertical wall and a level backfill: phi = 30 deg, delta = 20 deg: K_p = 6.105; the
    resultant 1/2 gamma d^2 K_p at delta to the wall's normal, its horizontal part
    cos(delta) of it.
    """
    gamma, d = 18e3, 0.3
    H, V, _ = cutting_force(_blade(gamma, 30.0, 20.0), math.pi / 2, d)
    P = math.hypot(H, V)
    assert P / (0.5 * gamma * d * d) == pytest.approx(6.105, abs=5e-4)
    assert math.degrees(math.atan2(-V, H)) == pytest.approx(20.0, abs=1e-6)


def test_the_named_soils_resist_in_order_and_more_with_depth():
    bucket = load_dynamics_params('jd47')
    forces = {}
    for name in soil_names():
        c = soil_constants(load_soil_material(name), bucket.bucket.width, bucket.soil)
        H = [cutting_force(c, math.radians(60), d)[0] for d in (0.1, 0.2, 0.4)]
        assert H[0] < H[1] < H[2]
        forces[name] = H[2]
    print({k: f'{v / 1e3:.1f} kN' for k, v in forces.items()}, 'at 0.4 m, rake 60 deg')
    assert set(forces) == {'loose_sand', 'loam', 'clay'}
    assert forces['loose_sand'] < forces['loam'] < forces['clay']


def _dig_and_dump(geom, params, seconds=None):
    """
    Run the report's digging cycle as setpoints (reverse kinematics, no teleop).

    Reach out, plunge, drag, curl, lift, swing, dump (phi 100 deg above the ground), return.
    """
    from backhoe_kinematics.trajectory import digging_cycle

    cycle = digging_cycle()
    sim = Simulator(geom, params)
    v0 = sim.terrain.volume()
    rec = []
    for k in range(int(round((seconds or cycle.duration + 2.0) / 1e-3))):
        if k % 10 == 0:
            p, phi, _ = cycle.sample(k * 1e-3)
            theta = bk.reverse_kinematics(geom, p, phi)
            sim.set_command(Command(bk.joints_to_cylinders(geom, theta), np.zeros(5)))
        sim.step(1e-3)
        if k % 20 == 0:
            load = sim.terrain.load
            rec.append((sim.terrain.volume() + load[L_VOLUME] + load[L_SURCHARGE] - v0,
                        load[L_VOLUME], load[L_DUMPED], sim.model.payload))
    return sim, np.array(rec)


@pytest.fixture(scope='module')
def dig():
    geom = bk.load_geometry('jd47')
    params = load_dynamics_params('jd47')
    with machine_share():  # seconds of simulation: not beside a realtime test
        return geom, params, *_dig_and_dump(geom, params)


def test_what_leaves_the_terrain_is_in_the_bucket_or_back_on_the_terrain(dig):
    geom, params, sim, rec = dig
    balance, volume, dumped, payload = rec.T
    moved = max(volume.max(), dumped.max())
    print(f'bucket held up to {volume.max() * 1e3:.1f} L, dumped {dumped.max() * 1e3:.1f} L, '
          f'{sim.terrain.load[L_DUMPS]:.0f} dump(s); balance off by at most '
          f'{np.abs(balance).max():.2e} m^3')
    assert volume.max() > 0.5 * params.bucket.capacity  # it dug
    assert volume.max() <= params.bucket.capacity + 1e-12
    assert dumped[-1] > 0.5 * volume.max() and sim.terrain.load[L_DUMPS] == 1  # and dumped
    assert np.abs(balance).max() <= 1e-6 * moved
    # The load rode on the bucket link: the rigid body carried its mass.
    held = volume > 0.5 * params.bucket.capacity
    np.testing.assert_allclose(payload[held], volume[held] * params.soil.material.density,
                               atol=0.5)


def test_the_terrain_picture_shows_the_cut_and_its_section(dig, tmp_path):
    """
    backhoe_bag's terrain picture of the dig.

    The section runs from the swing axis through the deepest cell, flat before and as deep
    as the cut after; the PNG is drawn.
    """
    from backhoe_bag.plot import cut_section, plot_terrain

    geom, params, sim, _ = dig
    after = sim.terrain.points().astype(float)
    before = after.copy()
    before[:, 2] = params.soil.ground_height
    x, y = sim.terrain.cell_centres()
    ground = np.full_like(sim.terrain.heights, params.soil.ground_height)
    r, angle, h0, h1 = cut_section(x, y, ground, sim.terrain.heights)
    assert abs(angle) < 0.1  # the arm dug at swing 0
    assert np.all(h0 == params.soil.ground_height)
    assert h1.min() == sim.terrain.heights.min()  # through the deepest cell
    assert r.max() > 3.0 and np.all(np.diff(r) > 0)  # from the axis out to the grid's edge
    path = plot_terrain([before, after], tmp_path / 'terrain.png')
    assert path.stat().st_size > 40000  # the relief drawn (an empty canvas: 15 kB)
    grade = DesignGrade(params.soil.ground_height - 0.3, math.radians(-2.0))
    path = plot_terrain([before, after], tmp_path / 'graded.png', grade)
    assert path.stat().st_size > 40000


def test_a_design_grade_is_a_plane_along_the_reach_and_a_bad_one_is_refused(capsys):
    from backhoe_bag.plot import main

    grade = DesignGrade.checked(-0.6, math.atan(0.02))
    np.testing.assert_allclose(grade.height_at([0.0, 1.0, 2.5]), [-0.6, -0.58, -0.55])
    for bad in ((math.nan, 0.0), (-0.6, math.inf), (-0.6, math.radians(81.0))):
        with pytest.raises(ValueError, match='design grade'):
            DesignGrade.checked(*bad)
    with pytest.raises(SystemExit) as exc:
        main(['no_such_bag', '--grade', 'nan', '0'])
    assert exc.value.code == 2 and 'design grade' in capsys.readouterr().err


def _cone_radius(volume, repose):
    """Radius (m) of a cone of volume (m^3) at the angle of repose (rad)."""
    return (3.0 * volume / (math.pi * math.tan(repose))) ** (1.0 / 3.0)


def test_the_terrain_changes_only_under_the_bucket(dig):
    geom, params, sim, _ = dig
    h = sim.terrain.heights
    changed = np.argwhere(np.abs(h - params.soil.ground_height) > 1e-12)
    assert len(changed) > 10
    x, y = sim.terrain.cell_centres()
    # The arm dug at swing 0 and dumped at 60 deg, 2.2 m out: every changed cell is near
    # the arm's plane in the one (the edge's half width, and the spill left and settled:
    # no farther than a cone of all that was cut would reach) or under the pour at the
    # other (a cone of the bucket's load, where the pour lands: within 0.2 m of there).
    repose, res = params.soil.material.repose_angle, params.soil.resolution
    cut = float(np.sum(np.clip(params.soil.ground_height - h, 0.0, None)) * res * res)
    reach = 0.5 * params.bucket.width + _cone_radius(cut + params.bucket.capacity, repose)
    xc, yc = x[changed[:, 0]], y[changed[:, 1]]
    dug = np.abs(yc) <= reach + res
    pour = 2.2 * np.array([math.cos(math.radians(60)), math.sin(math.radians(60))])
    cone = _cone_radius(params.bucket.capacity, repose)
    pile = np.hypot(xc - pour[0], yc - pour[1]) <= cone + 0.2
    assert np.all(dug | pile)
    assert h.min() < params.soil.ground_height - 0.1  # a trench
    assert h.max() > params.soil.ground_height + 0.01  # a spoil pile


def _steeper_than_repose(t, tolerance):
    """
    Return the pairs of neighbouring cells steeper than the angle of repose.

    Steeper by more than tolerance (m of height): for each, the higher cell's loose soil
    (m) and its intact soil's height above the lower cell (m).
    """
    from backhoe_dynamics.terrain import G_REPOSE, G_RES, neighbour_pairs

    res, slope = t.grid[G_RES], t.grid[G_REPOSE]
    out = []
    for (a, b, dist), (la, lb, _) in zip(neighbour_pairs(t.heights), neighbour_pairs(t.loose)):
        steep = np.abs(a - b) - slope * res * dist > tolerance
        high_loose = np.where(a >= b, la, lb)[steep]
        out.extend(zip(high_loose, np.abs(a - b)[steep] - high_loose))
    return np.array(out).reshape(-1, 2)


def test_the_terrain_settles_to_the_angle_of_repose(dig):
    """
    After the cycle in loam (the walls cut, the spill left, the load poured).

    Nothing loose stands steeper than the angle of repose (within the stated tolerance):
    only the intact walls of the cut do, lower than the loam's critical height.
    """
    from backhoe_dynamics.soil import critical_height
    from backhoe_dynamics.terrain import REPOSE_TOLERANCE

    geom, params, sim, _ = dig
    t = sim.terrain
    assert t.active[0] > t.active[1]  # at rest: nothing left to settle
    steep = _steeper_than_repose(t, REPOSE_TOLERANCE)
    slopes = t.slopes()
    print(f'steepest {math.degrees(math.atan(slopes.max())):.1f} deg (repose '
          f'{math.degrees(params.soil.material.repose_angle):.1f}); {len(steep)} pairs steeper, '
          f'intact walls of at most {steep[:, 1].max() if len(steep) else 0:.2f} m')
    assert len(steep) > 0  # the cut's walls stand
    assert np.all(steep[:, 0] == 0.0)  # nothing loose on a too steep slope
    assert np.all(steep[:, 1] <= critical_height(params.soil.material))
    assert t.loose.max() > 0.1  # the spill and the pour are loose, and settled


def test_a_cut_in_sand_slumps_to_the_angle_of_repose():
    """
    The same cycle in dry sand, which has no cohesion (critical height 0).

    The cut's walls slump as they are cut, and after the cycle no two neighbouring cells are
    steeper than the angle of repose, within the stated tolerance; nothing is lost.
    """
    from backhoe_dynamics.terrain import REPOSE_TOLERANCE

    geom = bk.load_geometry('jd47')
    params = load_dynamics_params('jd47', material='loose_sand')
    sim, rec = _dig_and_dump(geom, params)
    t, res = sim.terrain, params.soil.resolution
    slopes = t.slopes()
    limit = math.tan(params.soil.material.repose_angle)
    moved = max(rec[:, 1].max(), rec[:, 2].max())
    print(f'sand: steepest {math.degrees(math.atan(slopes.max())):.2f} deg (repose '
          f'{math.degrees(params.soil.material.repose_angle):.1f}), trench '
          f'{params.soil.ground_height - t.heights.min():.2f} m deep')
    assert t.active[0] > t.active[1]
    assert len(_steeper_than_repose(t, REPOSE_TOLERANCE)) == 0
    assert slopes.max() <= limit + REPOSE_TOLERANCE / res
    assert slopes.max() > 0.9 * limit  # the walls and the piles stand at it
    assert t.heights.min() < params.soil.ground_height - 0.1  # it dug
    assert np.abs(rec[:, 0]).max() <= 1e-6 * moved


def _pour(material, volume=0.06, x=2.0, seconds=3.0, dt=1e-3):
    """Pour volume (m^3) from a bucket held 0.5 m above flat ground at (x, 0)."""
    from backhoe_dynamics.terrain import Terrain

    params = load_dynamics_params('jd47', material=material)
    t = Terrain(params.soil, params.bucket)
    t.load[L_VOLUME] = volume
    tip = np.array([x, 0.0, params.soil.ground_height + 0.5])
    v0 = t.volume()
    for _ in range(int(round(seconds / dt))):
        t.step(tip, params.bucket.dump_angle + 0.1, 0.0, dt)
    return params, t, v0


@pytest.mark.parametrize('material', ['loose_sand', 'loam', 'clay'])
def test_a_pour_forms_a_cone_at_the_angle_of_repose(material):
    """
    60 L poured from one point come to rest as a cone at the soil's angle of repose.

    The height of a cone of that volume, (3 V tan^2 repose / pi)^(1/3), to a cell's
    worth; round, under the tip; the volume is conserved.
    """
    from backhoe_dynamics.terrain import REPOSE_TOLERANCE

    params, t, v0 = _pour(material)
    repose, res = params.soil.material.repose_angle, params.soil.resolution
    pile = t.heights - params.soil.ground_height
    assert t.load[L_VOLUME] == 0 and t.load[L_DUMPED] == pytest.approx(0.06, abs=1e-15)
    assert abs(t.volume() - v0 - 0.06) <= 1e-6 * 0.06
    assert t.active[0] > t.active[1]  # settled
    cone = (3 * 0.06 * math.tan(repose) ** 2 / math.pi) ** (1 / 3)
    x, y = t.cell_centres()
    i, j = np.unravel_index(np.argmax(pile), pile.shape)
    print(f'{material}: peak {pile.max():.3f} m (cone {cone:.3f} m) at '
          f'({x[i]:.3f}, {y[j]:.3f}); {np.sum(pile > 1e-3)} cells')
    assert abs(pile.max() - cone) <= res * math.tan(repose)
    assert abs(x[i] - 2.0) <= res and abs(y[j]) <= res
    # Round: as far across as along, and every raised cell within a cone's radius (and a
    # cell) of the tip.
    raised = np.argwhere(pile > 1e-3)
    dx, dy = x[raised[:, 0]] - 2.0, y[raised[:, 1]]
    assert abs(np.ptp(dx) - np.ptp(dy)) <= 2 * res
    assert np.hypot(dx, dy).max() <= _cone_radius(0.06, repose) + 2 * res
    assert t.slopes().max() <= math.tan(repose) + REPOSE_TOLERANCE / res


def _drag_and_lift(params, room=0.0, extra=0.0, settle=3000):
    """
    Drag a bucket with room m^3 left toward the machine, then lift it.

    What it cuts beyond is pushed ahead.  At 0.25 m from x 2.6 to 1.8 m, held while the
    trench's walls settle, raised out of its cut, given extra m^3 of surcharge, then
    lifted clear of the ground and left settle steps.  Return the terrain, the edge's x,
    the surcharge let go, the heights before the lift and the terrain's volume at the
    start.
    """
    from backhoe_dynamics.terrain import Terrain

    t = Terrain(params.soil, params.bucket)
    t.load[L_VOLUME] = params.bucket.capacity - room
    g0 = params.soil.ground_height
    v0 = t.volume()
    x = 2.6
    while x > 1.8:  # the drag, 1 mm a step
        t.step(np.array([x, 0.0, g0 - 0.25]), 0.5, 0.0, 1e-3)
        x -= 1e-3
    for _ in range(2000):
        t.step(np.array([x, 0.0, g0 - 0.25]), 0.5, 0.0, 1e-3)
    t.step(np.array([x, 0.0, g0 + 0.02]), 0.5, 0.0, 1e-3)  # out of its cut, not clear
    t.load[L_SURCHARGE] += extra
    v0 += extra  # the terrain ends with it
    gathered, before = t.load[L_SURCHARGE], t.heights.copy()
    for _ in range(1 + settle):  # clear of the ground
        t.step(np.array([x, 0.0, g0 + 0.5]), 0.5, 0.0, 1e-3)
    return t, x, gathered, before, v0


def test_the_spill_runs_back_into_the_cut_and_the_rest_stays_in_front(dig):
    """
    A bucket nearly full dragged toward the machine pushes a heap ahead.

    It holds it while its teeth are in their cut, and lifted clear of the ground lets it go:
    the heap runs back into the cut, nearest the edge first, up to the ground, and what the
    cut cannot take stays in front of the edge (toward the machine); then it settles,
    nothing lost.
    """
    params = dig[1]
    res, g0 = params.soil.resolution, params.soil.ground_height
    t, x, gathered, before, v0 = _drag_and_lift(params, room=0.04, settle=0)
    xs, ys = t.cell_centres()
    cut = before < g0 - 1e-3
    hole = np.sum(g0 - before[cut]) * res * res
    left = t.heights - before
    in_cut = left[cut].sum() * res * res
    print(f'{gathered * 1e3:.0f} L let go into a cut of {hole * 1e3:.0f} L: '
          f'{in_cut / gathered:.0%} in the cut')
    assert gathered > 0.05 and t.load[L_SURCHARGE] == 0
    assert hole > gathered and in_cut == pytest.approx(gathered, rel=1e-9)  # all of it
    assert t.heights.max() <= g0 + 1e-12  # up to the ground, none above it
    # Nearest first: every cell it filled to the ground is nearer the edge than any it did
    # not reach.
    X = np.meshgrid(xs, ys, indexing='ij')[0]
    full = cut & (t.heights >= g0 - 1e-12)
    open_ = cut & (left == 0.0)
    assert full.any() and open_.any()
    assert np.abs(X[full] - x).max() <= np.abs(X[open_] - x).min()
    # More than the cut can take: the cut filled, the rest in front of the edge.
    t, x, gathered, before, v0 = _drag_and_lift(params, extra=0.1, settle=0)
    left = t.heights - before
    cut = before < g0 - 1e-3
    ahead = (X < x) & ~cut
    print(f'{gathered * 1e3:.0f} L let go: {left[cut].sum() * res * res * 1e3:.0f} L in the '
          f'cut, {left[ahead].sum() * res * res * 1e3:.0f} L in front of it')
    assert np.all(t.heights[cut] >= g0 - 1e-3)
    assert left[ahead].sum() > 0.99 * (gathered - np.sum(g0 - before[cut])) / (res * res)
    # Settled, nothing lost.
    t, x, gathered, _, v0 = _drag_and_lift(params, extra=0.1)
    assert t.active[0] > t.active[1]  # at rest
    assert abs(t.volume() - v0) <= 1e-6 * gathered
    assert t.load[L_SURCHARGE] == 0


def _mckyes_horizontal(beta, rho, phi, delta, gamma, width, d, load):
    """
    Return McKyes' blade force for a cohesionless soil, its horizontal part (N).

    The wedge's weight W and a surcharge Q(beta) (N) on its top, P = (W + Q) / (cos(rho +
    delta) + sin(rho + delta) cot(beta + phi)), H = P sin(rho + delta) (McKyes 1985, ch.
    4).
    """
    top = d * (1 / np.tan(rho) + 1 / np.tan(beta))
    W = 0.5 * gamma * width * d * top
    den = np.cos(rho + delta) + np.sin(rho + delta) / np.tan(beta + phi)
    P = (W + load(top)) / den
    return np.where(den > 0, P * np.sin(rho + delta), np.inf)  # no wedge where den <= 0


def _least(f, n=2001, rounds=4):
    """
    Return the beta (rad) of 1e-3 .. pi/2 - 1e-3 where f is least, and f there.

    A scan of n angles, then again between the best one's neighbours, rounds times (to 1e-11
    rad).
    """
    lo, hi = 1e-3, 0.5 * math.pi - 1e-3
    for _ in range(rounds):
        beta = np.linspace(lo, hi, n)
        k = int(np.argmin(f(beta)))
        lo, hi = beta[max(k - 1, 0)], beta[min(k + 1, n - 1)]
    return beta[k], float(f(np.array([beta[k]]))[0])


def test_a_uniform_surcharge_is_mckyes_q_term():
    """
    With a uniform pressure q on its top the wedge gives McKyes' closed form.

    q as a heap of repose 0, h_s = q / gamma: q d N_q w beside gamma d^2 N_gamma w, and in
    a cohesionless soil the failure plane of no surcharge (both terms share beta).
    """
    gamma, rho, d, width, h_s = 14.7e3, math.radians(70.0), 0.1, 0.4, 0.2
    c = _blade(gamma, 30.0, 20.0, width=width)
    phi, delta = c[S_PHI], c[S_DELTA]
    H, _, beta = cutting_force(c, rho, d, heap=h_s)
    ref_beta, ref_H = _least(lambda b: _mckyes_horizontal(
        b, rho, phi, delta, gamma, width, d, lambda top: gamma * h_s * width * top))
    print(f'H {H:.2f} N (McKyes {ref_H:.2f} N), beta {math.degrees(beta):.3f} deg '
          f'({math.degrees(ref_beta):.3f})')
    assert H == pytest.approx(ref_H, rel=1e-9)
    assert beta == pytest.approx(ref_beta, abs=1e-5)
    assert beta == pytest.approx(cutting_force(c, rho, d)[2], abs=1e-6)


def test_a_heap_loads_the_part_of_the_wedge_it_covers():
    """
    Loose sand, a 0.1 m^3 heap pushed ahead of a 0.4 m blade at rake 70 deg, 0.1 m deep.

    The heap stands at the angle of repose against the blade, so a longer wedge carries more
    of it, up to all of it; the least-force wedge is then near McKyes' 26 deg, where a fixed
    load (the heap's whole weight on any wedge) would pick a long, shallow one.
    """
    from backhoe_dynamics.soil import S_REPOSE, surcharge_load
    from backhoe_dynamics.terrain import heap_length

    params = load_dynamics_params('jd47')
    c = soil_constants(load_soil_material('loose_sand'), params.bucket.width, params.soil)
    gamma, width, slope = c[S_GAMMA], c[S_WIDTH], c[S_REPOSE]
    rho, d, volume = math.radians(70.0), 0.1, 0.1
    h_s = slope * heap_length(slope, width, volume)
    assert width * h_s * h_s / (2 * slope) == pytest.approx(volume, rel=1e-12)
    # The load on the wedge's top, integrated here from the heap's pressure profile.

    def load(top):
        x = np.linspace(0.0, 1.0, 2001)[:, None] * np.atleast_1d(top)[None, :]
        q = gamma * np.clip(h_s - slope * x, 0.0, None)
        return width * np.sum(0.5 * (q[1:] + q[:-1]) * np.diff(x, axis=0), axis=0)  # trapezoids

    betas = np.radians([60.0, 30.0, 15.0, 5.0, 3.0])
    tops = d * (1 / np.tan(rho) + 1 / np.tan(betas))  # the wedge's top, m
    Q = [surcharge_load(c, top, h_s) for top in tops]
    np.testing.assert_allclose(Q, load(tops), rtol=1e-6)
    assert Q[0] < Q[1] < Q[2] < Q[3] and Q[3] == pytest.approx(Q[4], rel=1e-12)
    assert Q[4] == pytest.approx(gamma * volume, rel=1e-12)  # all of the heap
    H, _, beta = cutting_force(c, rho, d, heap=h_s)
    phi, delta = c[S_PHI], c[S_DELTA]
    ref_beta, ref_H = _least(lambda b: _mckyes_horizontal(b, rho, phi, delta, gamma, width, d,
                                                          lambda top: load(top)))
    fixed_beta, fixed_H = _least(lambda b: _mckyes_horizontal(
        b, rho, phi, delta, gamma, width, d, lambda top: gamma * volume))
    bare_beta = cutting_force(c, rho, d)[2]
    print(f'heap {h_s:.3f} m high: beta {math.degrees(beta):.2f} deg '
          f'(here {math.degrees(ref_beta):.2f}; '
          f'no heap {math.degrees(bare_beta):.2f}; a fixed load {math.degrees(fixed_beta):.2f}), '
          f'H {H:.1f} N (here {ref_H:.1f}; a fixed load {fixed_H:.1f})')
    assert beta == pytest.approx(ref_beta, abs=1e-4)
    assert H == pytest.approx(ref_H, rel=1e-5)
    assert math.degrees(bare_beta) == pytest.approx(26.0, abs=0.1)
    assert abs(beta - bare_beta) < math.radians(5.0)
    assert math.degrees(fixed_beta) < 8.0


@pytest.mark.skipif(os.environ.get('BACKHOE_PROFILE') == 'lab-pc-no-numba',
                    reason='the profile without numba (tools/setup.sh) has no compiled kernels')
def test_the_compiled_terrain_step_equals_the_plain_python_one():
    from backhoe_dynamics.terrain import Terrain, terrain_step

    params = load_dynamics_params('jd47')
    assert hasattr(terrain_step, 'py_func'), 'numba is not compiling terrain_step'
    runs = []
    for step in (terrain_step, terrain_step.py_func):
        t = Terrain(params.soil, params.bucket)
        rng = np.random.default_rng(5)
        out = []
        for k in range(400):  # a drag toward the machine, then lifted and opened
            z = params.soil.ground_height + (-0.3 if k < 250 else 0.3)
            tip = np.array([2.5 - 0.004 * k, rng.normal(0, 0.01), z + rng.normal(0, 0.01)])
            phi = 0.5 if k < 300 else 1.6
            out.append(step(*t.arrays, tip, phi, 0.0, 1e-3 * 20))  # (surface, heap)
        runs.append((np.array(out), t.heights.copy(), t.load.copy()))
    (a, ha, la), (b, hb, lb) = runs
    assert la[L_VOLUME] + la[L_DUMPED] > 0.01  # it cut, filled and poured
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ha, hb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(la, lb, rtol=0, atol=1e-12)


@pytest.mark.parametrize('rake', [[0.1, 4.0], [-0.1, 1.0], [1.0, 0.5]])
def test_a_rake_range_outside_0_pi_or_reversed_is_refused_naming_the_key(tmp_path, rake):
    from backhoe_kinematics.parameters import ParameterError, params_path
    import yaml

    raw = yaml.safe_load(params_path('jd47', 'backhoe_dynamics').read_text())
    raw['soil']['rake_range'] = rake
    path = tmp_path / 'bad_rake.yaml'
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParameterError, match='soil.rake_range') as err:
        load_dynamics_params(path)
    assert str(path) in str(err.value)
