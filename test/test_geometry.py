"""Parameter files: the API the lab's scripts use, their numbers, and bad files."""
from __future__ import annotations

import math
from pathlib import Path
import sys

import backhoe_kinematics as bk
from backhoe_kinematics.loader import geometry_from_dict
from backhoe_kinematics.parameters import params_path
import numpy as np
import pytest
import yaml

SCRIPTS = Path(__file__).resolve().parents[1] / 'backhoe_kinematics' / 'scripts'
IN = 0.0254


def test_lab_api(geom):
    assert geom.dh.a.shape == geom.dh.alpha.shape == geom.dh.d.shape == (4,)
    assert len(geom.links) == 4
    for i, link in enumerate(geom.links):
        assert link.name == bk.LINK_NAMES[i]
        assert link.mass > 0
        assert link.com.shape == (3,)
        assert link.inertia.shape == (3, 3)
        assert np.all(np.linalg.eigvalsh(link.inertia) > 0)
    c = geom.cylinders
    assert c.min_length.shape == c.max_length.shape == (5,)
    assert np.all(c.min_length < c.max_length)
    assert c.relief_pressure > 1e6  # Pa, not psi or bar


def test_jd47_numbers_from_the_report():
    g = bk.load_geometry()  # the default is the JD 47
    assert g.name == 'jd47'
    masses_lb = np.array([link.mass for link in g.links]) / 0.45359237
    np.testing.assert_allclose(masses_lb, [74.799154, 108.92037, 95.274297, 64.423099], rtol=1e-7)
    # Boom Izz: 16083.935 lb in^2, about its COM.
    assert g.links[1].inertia[2, 2] == pytest.approx(16083.935 * 0.45359237 * IN**2, rel=1e-7)
    np.testing.assert_allclose(g.cylinders.max_length[2:] / IN, [44.625, 44.625, 37.125])
    np.testing.assert_allclose(g.cylinders.min_length[3:] / IN, [27.25, 23.375])
    assert g.cylinders.relief_pressure == pytest.approx(2500 * 6894.757, rel=1e-6)


def test_bobcat_strokes_give_its_published_joint_limits():
    """
    The file's angles are converted to the report's form right.

    Right if the strokes reproduce the joint limits the file states (theta_2..4).
    """
    g = bk.load_geometry('bobcat435')
    lo, hi = g.joint_range
    np.testing.assert_allclose(np.degrees(lo[1:]), np.degrees(g.joint_limits_min[1:]), atol=0.35)
    np.testing.assert_allclose(np.degrees(hi[1:]), np.degrees(g.joint_limits_max[1:]), atol=0.35)
    # Its boom cylinder is mirrored: extending it raises the boom.
    c = g.cylinders
    y = (c.min_length + c.max_length) / 2
    y_up = y.copy()
    y_up[2] += 0.01
    assert bk.cylinders_to_joints(g, y_up)[1] > bk.cylinders_to_joints(g, y)[1]


def test_jd47_fit_reproduces_the_dealer_figures():
    """Reach, depth, swing arc and bucket rotation of the fitted JD 47, computed afresh."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        import fit_jd47
    finally:
        sys.path.remove(str(SCRIPTS))
    g = bk.load_geometry('jd47')
    reach, depth = fit_jd47.reach_and_depth(g)
    assert reach == pytest.approx(114.0, abs=0.5)
    assert depth == pytest.approx(91.0, abs=0.5)
    lo, hi = g.joint_range
    assert math.degrees(hi[0] - lo[0]) == pytest.approx(180.0, abs=1e-6)
    assert math.degrees(hi[3] - lo[3]) == pytest.approx(180.0, abs=0.01)
    # The file states the residuals it was written with.
    text = params_path('jd47').read_text()
    assert f'reach at ground: {reach:.4f} in' in text
    assert f'digging depth: {depth:.4f} in' in text
    # And its joint limits are the strokes' range.
    np.testing.assert_allclose(g.joint_limits_min, lo, atol=1e-12)
    np.testing.assert_allclose(g.joint_limits_max, hi, atol=1e-12)


def _raw(name='jd47'):
    return yaml.safe_load(params_path(name).read_text())


@pytest.mark.parametrize('mutate, needle', [
    (lambda r: r['linkage']['boom'].pop('r_1A'), 'linkage.boom.r_1A'),
    (lambda r: r['dh'].__setitem__('a', [0.2, 1.4, 1.0]), 'dh.a'),
    (lambda r: r['dh']['a'].__setitem__(1, float('nan')), 'dh.a[1]'),
    (lambda r: r['cylinders'].__setitem__('relief_pressure', 'high'), 'relief_pressure'),
    (lambda r: r['linkage']['stick'].__setitem__('sense', 0), 'linkage.stick.sense'),
    (lambda r: r['cylinders']['max_length'].__setitem__(3, 0.5), 'stick'),
    (lambda r: r['links'][2].__setitem__('inertia', [1, 0, 0, 0, 1, 0, 0, 0, 5]),
     'links[2].inertia'),
    (lambda r: r['dh'].__setitem__('alpha', [0.0, 0.0, 0.0, 0.0]), 'dh.alpha'),
    # A bucket stroke so long the four-bar passes a dead point.
    (lambda r: r['cylinders']['max_length'].__setitem__(4, 1.2), 'dead point'),
    # Inches where metres belong, psi where pascals do.
    (lambda r: r['cylinders'].__setitem__('max_length', [26.25, 26.25, 44.625, 44.625, 37.125]),
     'cylinders.max_length'),
    (lambda r: r['dh'].__setitem__('a', [9.91, 55.31, 38.89, 15.69]), 'dh.a'),
    (lambda r: r['cylinders'].__setitem__('bore', [2.0, 2.0, 2.75, 2.5, 2.5]), 'cylinders.bore'),
    (lambda r: r['cylinders'].__setitem__('relief_pressure', 2500), 'relief_pressure'),
])
def test_malformed_parameter_file_is_a_clear_error(mutate, needle):
    raw = _raw()
    mutate(raw)
    with pytest.raises(bk.ParameterError) as err:
        geometry_from_dict(raw, source='test.yaml')
    assert needle in str(err.value) and 'test.yaml' in str(err.value)


def test_bad_files(tmp_path):
    with pytest.raises(bk.ParameterError, match='unknown parameter file'):
        bk.load_geometry('jd48')
    with pytest.raises(bk.ParameterError, match='cannot read'):
        bk.load_geometry(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('dh: [unclosed\n')
    with pytest.raises(bk.ParameterError, match='not valid YAML'):
        bk.load_geometry(bad)
    bad.write_text('- a list\n')
    with pytest.raises(bk.ParameterError, match='mapping'):
        bk.load_geometry(bad)


def test_a_copied_file_loads_by_path(tmp_path):
    dst = tmp_path / 'mine.yaml'
    dst.write_text(params_path('bobcat435').read_text())
    g = bk.load_geometry(dst)
    assert g.name == 'bobcat435' and g.source == str(dst)
