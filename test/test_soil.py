"""The soil: the fundamental earthmoving equation against the textbook passive wedges, the
named soils, and a terrain that the bucket cuts, fills from and dumps on, with nothing lost."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

import backhoe_kinematics as bk
from backhoe_dynamics.params import load_dynamics_params, load_soil_material, soil_names
from backhoe_dynamics.sim import Command, Simulator
from backhoe_dynamics.soil import (cutting_force, S_COHESION, S_DELTA, S_GAMMA, S_PHI, S_SIZE,
                                   S_WIDTH, soil_constants)
from backhoe_dynamics.terrain import L_DUMPED, L_DUMPS, L_SURCHARGE, L_VOLUME


def _blade(gamma, phi_deg, delta_deg=0.0, cohesion=0.0, width=1.0):
    c = np.zeros(S_SIZE)
    c[S_GAMMA], c[S_PHI], c[S_DELTA] = gamma, math.radians(phi_deg), math.radians(delta_deg)
    c[S_COHESION], c[S_WIDTH] = cohesion, width
    return c


def test_a_smooth_vertical_blade_meets_rankines_passive_pressure():
    """Rankine's passive earth pressure on a smooth vertical wall (any soil-mechanics text,
    e.g. Craig's Soil Mechanics, ch. 11): K_p = tan^2(45 + phi/2) = 3 for phi = 30 deg, so
    1/2 gamma d^2 K_p = 2430 N per metre for gamma = 18 kN/m^3 and d = 0.3 m, on a failure
    plane at 45 - phi/2 = 30 deg; a cohesion c adds 2 c d sqrt(K_p) (10.392 kN for 10 kPa)."""
    H, V, beta = cutting_force(_blade(18e3, 30.0), math.pi / 2, 0.3)
    assert H == pytest.approx(2430.0, abs=1e-6)
    assert V == pytest.approx(0.0, abs=1e-6)
    assert math.degrees(beta) == pytest.approx(30.0, abs=1e-4)
    H, _, _ = cutting_force(_blade(18e3, 30.0, cohesion=10e3), math.pi / 2, 0.3)
    assert H == pytest.approx(2430.0 + 2 * 10e3 * 0.3 * math.sqrt(3.0), abs=1e-6)


def test_a_rough_vertical_blade_meets_coulombs_passive_wedge():
    """Coulomb's passive wedge with wall friction delta (Das, Principles of Geotechnical
    Engineering, the table of Coulomb's K_p for a vertical wall and a level backfill):
    phi = 30 deg, delta = 20 deg: K_p = 6.105; the resultant 1/2 gamma d^2 K_p at delta to
    the wall's normal, its horizontal part cos(delta) of it."""
    gamma, d = 18e3, 0.3
    H, V, _ = cutting_force(_blade(gamma, 30.0, 20.0), math.pi / 2, d)
    P = math.hypot(H, V)
    assert P / (0.5 * gamma * d * d) == pytest.approx(6.105, abs=5e-4)
    assert math.degrees(math.atan2(-V, H)) == pytest.approx(20.0, abs=1e-6)


def test_the_named_soils_resist_in_order_and_more_with_depth():
    bucket = load_dynamics_params("jd47")
    forces = {}
    for name in soil_names():
        c = soil_constants(load_soil_material(name), bucket.bucket.width, bucket.soil)
        H = [cutting_force(c, math.radians(60), d)[0] for d in (0.1, 0.2, 0.4)]
        assert H[0] < H[1] < H[2]
        forces[name] = H[2]
    print({k: f"{v / 1e3:.1f} kN" for k, v in forces.items()}, "at 0.4 m, rake 60 deg")
    assert set(forces) == {"loose_sand", "loam", "clay"}
    assert forces["loose_sand"] < forces["loam"] < forces["clay"]


def _dig_and_dump(geom, params, seconds=None):
    """The report's digging cycle as setpoints (reverse kinematics, no teleop): reach out,
    plunge, drag, curl, lift, swing, dump (phi 100 deg above the ground), return."""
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


@pytest.fixture(scope="module")
def dig():
    geom = bk.load_geometry("jd47")
    params = load_dynamics_params("jd47")
    return geom, params, *_dig_and_dump(geom, params)


def test_what_leaves_the_terrain_is_in_the_bucket_or_back_on_the_terrain(dig):
    geom, params, sim, rec = dig
    balance, volume, dumped, payload = rec.T
    moved = max(volume.max(), dumped.max())
    print(f"bucket held up to {volume.max() * 1e3:.1f} L, dumped {dumped.max() * 1e3:.1f} L, "
          f"{sim.terrain.load[L_DUMPS]:.0f} dump(s); balance off by at most "
          f"{np.abs(balance).max():.2e} m^3")
    assert volume.max() > 0.5 * params.bucket.capacity  # it dug
    assert volume.max() <= params.bucket.capacity + 1e-12
    assert dumped[-1] > 0.5 * volume.max() and sim.terrain.load[L_DUMPS] == 1  # and dumped
    assert np.abs(balance).max() <= 1e-6 * moved
    # The load rode on the bucket link: the rigid body carried its mass.
    held = volume > 0.5 * params.bucket.capacity
    np.testing.assert_allclose(payload[held], volume[held] * params.soil.material.density,
                               atol=0.5)


def test_the_terrain_changes_only_under_the_bucket(dig):
    geom, params, sim, _ = dig
    h = sim.terrain.heights
    changed = np.argwhere(np.abs(h - params.soil.ground_height) > 1e-12)
    assert len(changed) > 10
    x, y = sim.terrain.cell_centres()
    # The arm dug at swing 0 (the surcharge left within the spoil radius of where the
    # bucket came out) and dumped at 60 deg, 2.2 m out: every changed cell is near the
    # arm's plane in the one or under the bucket at the other.
    dug = np.abs(y[changed[:, 1]]) <= params.bucket.spoil_radius + 2 * params.soil.resolution
    xc, yc = x[changed[:, 0]], y[changed[:, 1]]
    pile = ((np.abs(np.degrees(np.arctan2(yc, xc)) - 60.0) < 25.0)
            & (np.hypot(xc, yc) < 2.2 + params.bucket.spoil_radius * 1.5))
    assert np.all(dug | pile)
    assert h.min() < params.soil.ground_height - 0.1  # a trench
    assert h.max() > params.soil.ground_height + 0.01  # a spoil pile


def test_the_load_weighs_on_the_arm():
    geom = bk.load_geometry("jd47")
    params = load_dynamics_params("jd47")
    sim = Simulator(geom, params)
    q = sim.theta
    empty = sim.model.gravity(q)
    sim.model.set_payload(100.0, params.bucket.load_com)
    full = sim.model.gravity(q)
    # 100 kg about 1.5-2.5 m out from the boom pivot: the boom feels about 2 kN m more.
    assert 1.0e3 < abs(full[1] - empty[1]) < 3.0e3
    sim.reset_terrain()
    np.testing.assert_allclose(sim.model.gravity(q), empty, atol=1e-9)


def test_a_reset_flattens_the_terrain_and_empties_the_bucket(dig):
    geom, params, _, _ = dig
    sim, _ = _dig_and_dump(geom, params, seconds=14.0)  # stopped with the bucket lifted, full
    assert sim.terrain.load[L_VOLUME] > 0 and sim.model.payload > 0
    sim.reset_terrain()
    assert np.all(sim.terrain.heights == params.soil.ground_height)
    assert np.all(sim.terrain.load == 0) and sim.model.payload == 0


@pytest.mark.skipif(os.environ.get("BACKHOE_PROFILE") == "lab-pc-no-numba",
                    reason="the profile without numba (tools/setup.sh) has no compiled kernels")
def test_the_compiled_terrain_step_equals_the_plain_python_one():
    from backhoe_dynamics.terrain import Terrain, terrain_step

    params = load_dynamics_params("jd47")
    assert hasattr(terrain_step, "py_func"), "numba is not compiling terrain_step"
    runs = []
    for step in (terrain_step, terrain_step.py_func):
        t = Terrain(params.soil, params.bucket)
        rng = np.random.default_rng(5)
        out = []
        for k in range(400):  # a drag toward the machine, then lifted and opened
            z = params.soil.ground_height + (-0.3 if k < 250 else 0.3)
            tip = np.array([2.5 - 0.004 * k, rng.normal(0, 0.01), z + rng.normal(0, 0.01)])
            phi = 0.5 if k < 300 else 1.6
            out.append(step(t.heights, t.grid, t.pending, t.npending, t.load, tip, phi, 0.0,
                            1e-3 * 20))
        runs.append((np.array(out), t.heights.copy(), t.load.copy()))
    (a, ha, la), (b, hb, lb) = runs
    assert la[L_VOLUME] + la[L_DUMPED] > 0.01  # it cut, filled and poured
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ha, hb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(la, lb, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rake", [[0.1, 4.0], [-0.1, 1.0], [1.0, 0.5]])
def test_a_rake_range_outside_0_pi_or_reversed_is_refused_naming_the_key(tmp_path, rake):
    import yaml

    from backhoe_kinematics.parameters import ParameterError, params_path

    raw = yaml.safe_load(params_path("jd47", "backhoe_dynamics").read_text())
    raw["soil"]["rake_range"] = rake
    path = tmp_path / "bad_rake.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ParameterError, match="soil.rake_range") as err:
        load_dynamics_params(path)
    assert str(path) in str(err.value)
