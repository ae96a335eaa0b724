"""Tests of the robot sensors: interpolation, noise statistics, faults, footprint."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2, kstest

from fieldseek.field.grid import Grid
from fieldseek.robots import (
    SensorModel,
    footprint_mean,
    footprint_variance,
    measure,
    measure_footprint,
)

GRID = Grid(41, 31, 0.5)
X, Y = GRID.coordinates()
LINEAR = 1.0 + 0.3 * X[:, None] - 0.7 * Y[None, :]
LX, LY = GRID.extent


def linear(p):
    return 1.0 + 0.3 * p[:, 0] - 0.7 * p[:, 1]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0, LX), st.floats(0, LY)), min_size=1, max_size=8))
def test_point_reading_exact_on_linear_field(points):
    p = np.array(points)
    z = measure(LINEAR, GRID, p, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(z, linear(p), atol=1e-12)


def test_noise_statistics_match_noise_std():
    noise_std, n = 0.05, 20000
    p = np.full((n, 2), [7.3, 4.1])
    z = measure(LINEAR, GRID, p, noise_std, np.random.default_rng(1)) - linear(p[:1])[0]
    assert abs(z.mean()) < 4.0 * noise_std / np.sqrt(n)
    lo, hi = chi2.ppf([0.001, 0.999], n - 1)
    assert lo < (n - 1) * z.var(ddof=1) / noise_std**2 < hi
    assert kstest(z / noise_std, "norm").pvalue > 1e-3


def test_same_seed_same_readings_and_buffer_reuse():
    p = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    out = np.empty(3)
    a = measure(LINEAR, GRID, p, 0.1, np.random.default_rng(7), dropout=0.2, out=out)
    b = measure(LINEAR, GRID, p, 0.1, np.random.default_rng(7), dropout=0.2)
    assert a is out
    np.testing.assert_array_equal(a, b)


def test_dropout_fraction_and_inactive_robots():
    n, dropout = 10000, 0.2
    p = np.full((n, 2), [2.0, 2.0])
    active = np.ones(n, bool)
    active[:100] = False
    z = measure(LINEAR, GRID, p, 0.05, np.random.default_rng(2), active=active, dropout=dropout)
    assert np.isnan(z[:100]).all()
    missing = np.isnan(z[100:]).mean()
    assert abs(missing - dropout) < 4.0 * np.sqrt(dropout * (1 - dropout) / (n - 100))
    assert np.isfinite(z[100:][~np.isnan(z[100:])]).all()


def test_all_missing_does_not_raise():
    p = np.zeros((4, 2))
    z = measure(LINEAR, GRID, p, 0.05, np.random.default_rng(0), active=np.zeros(4, bool))
    assert np.isnan(z).all()
    z = measure(LINEAR, GRID, p, 0.05, np.random.default_rng(0), dropout=1.0)
    assert np.isnan(z).all()


def test_invalid_noise_or_dropout_rejected():
    with pytest.raises(ValueError):
        measure(LINEAR, GRID, np.zeros((1, 2)), -1.0, np.random.default_rng(0))
    with pytest.raises(ValueError):
        measure(LINEAR, GRID, np.zeros((1, 2)), 0.1, np.random.default_rng(0), dropout=1.5)


def test_footprint_is_mean_of_square_nodes():
    rng = np.random.default_rng(3)
    field = rng.normal(size=GRID.shape)
    p = np.array([[5.2, 4.9]])  # nodes x in [4.2, 6.2] -> i 9..12, y in [3.9, 5.9] -> j 8..11
    got = footprint_mean(field, GRID, p, 1.0)
    np.testing.assert_allclose(got, field[9:13, 8:12].mean())


def test_footprint_clipped_at_boundary_and_point_fallback():
    rng = np.random.default_rng(4)
    field = rng.normal(size=GRID.shape)
    corner = footprint_mean(field, GRID, np.array([[0.0, 0.0]]), 0.6)
    np.testing.assert_allclose(corner, field[0:2, 0:2].mean())
    off_node = np.array([[1.2, 1.3]])  # half-width 0.1: no node in the square
    np.testing.assert_allclose(footprint_mean(field, GRID, off_node, 0.1),
                               measure(field, GRID, off_node, 0.0, rng))


@settings(max_examples=30, deadline=None)
@given(st.floats(2.0, LX - 2.0), st.floats(2.0, LY - 2.0))
def test_footprint_on_linear_field_centred_square(x, y):
    # Node-centred squares are symmetric: the mean is the value at the node.
    i, j = GRID.nearest_node(np.array([x, y]))
    p = np.array([[i * GRID.spacing, j * GRID.spacing]])
    np.testing.assert_allclose(footprint_mean(LINEAR, GRID, p, 1.0), linear(p), atol=1e-12)


def test_footprint_variance_matches_uniform_square():
    assert footprint_variance(0.0, 1.0) == 0.0
    for h in (0.5, 1.0, 3.0):
        assert footprint_variance(h, 1.0) == pytest.approx(h * h / 3.0, rel=1e-3)


def test_sensor_model_dispatch_and_noise():
    p = np.array([[5.0, 5.0], [10.0, 7.5]])
    point = SensorModel(0.0)
    foot = SensorModel(0.0, sensing="footprint", footprint_half_width=1.0)
    rng = np.random.default_rng(0)
    np.testing.assert_allclose(point.read(LINEAR, GRID, p, rng), linear(p))
    quad = X[:, None] ** 2 + 0 * Y[None, :]
    # footprint of x² about a node: x0² + mean of node offsets² (= 2/3·... on a 0.5 grid)
    expected = p[:, 0] ** 2 + np.mean((np.arange(-2, 3) * 0.5) ** 2)
    np.testing.assert_allclose(foot.read(quad, GRID, p, rng), expected)
    noisy = measure_footprint(LINEAR, GRID, np.full((5000, 2), 5.0), 1.0, 0.1, rng)
    assert abs(noisy.std() - 0.1) < 0.005
    assert point.footprint_variance(0.5) == 0.0
    with pytest.raises(ValueError, match="robots.sensing"):
        SensorModel(0.1, sensing="laser")  # type: ignore[arg-type]


# The shared compiled kernels against independent numpy formulas (the step-kernel differential
# test cannot see a bug inside a kernel both of its paths call).
ODD = Grid(19, 26, 0.7)


def _independent_readings(field, grid, pts, footprint, h):
    from scipy.interpolate import RegularGridInterpolator

    x, y = grid.coordinates()
    lx, ly = grid.extent
    clamped = np.c_[np.clip(pts[:, 0], 0, lx), np.clip(pts[:, 1], 0, ly)]
    point = RegularGridInterpolator((x, y), field)(clamped)
    if not footprint:
        return point
    out = point.copy()
    for k, (px, py) in enumerate(pts):  # a few robots: a loop over points, not grid cells
        inside = (np.abs(x[:, None] - px) <= h + 1e-9) & (np.abs(y[None, :] - py) <= h + 1e-9)
        if inside.any():
            out[k] = field[inside].mean()
    return out


@pytest.mark.parametrize(("footprint", "h"), [(False, 0.0), (True, 1.3), (True, 0.2)])
def test_clean_reading_kernel_equals_an_independent_formula(footprint, h):
    from fieldseek.robots.sensors import clean_reading_kernel

    rng = np.random.default_rng(21)
    field = rng.normal(size=ODD.shape)
    lx, ly = ODD.extent
    pts = np.c_[rng.uniform(-0.5, lx + 0.5, 60), rng.uniform(-0.5, ly + 0.5, 60)]
    out = np.empty(len(pts))
    clean_reading_kernel(field, pts, ODD.spacing, footprint, h, out)
    np.testing.assert_allclose(out, _independent_readings(field, ODD, pts, footprint, h),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("dropout", [0.0, 0.4])
def test_noise_and_faults_kernel_equals_an_independent_formula(dropout):
    from fieldseek.robots.faults import noise_and_faults_kernel

    rng = np.random.default_rng(22)
    n = 400
    clean, normals, uniforms = rng.normal(size=n), rng.normal(size=n), rng.random(n)
    active = rng.random(n) > 0.2
    values = clean.copy()
    noise_and_faults_kernel(values, 0.3, normals, uniforms if dropout else np.empty(0),
                            dropout, active)
    expected = np.where(~active | (uniforms < dropout), np.nan, clean + 0.3 * normals)
    np.testing.assert_array_equal(values, expected)
    assert np.isnan(values).sum() > (n * 0.15)
