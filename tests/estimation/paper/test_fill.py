import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.estimation.paper.fill import ViewScopeFill, local_model
from fieldseek.field.grid import Grid, polygon_mask
from fieldseek.robots.formation import formation_offsets

GRID = Grid(40, 30, 1.0)


def corners(centre, radius=3.0, count=4, rotation=0.0):
    return np.asarray(centre) + formation_offsets(count, radius, rotation)


@settings(max_examples=30, deadline=None)
@given(cx=st.floats(4, 35), cy=st.floats(4, 25), a=st.floats(-2, 2), b=st.floats(-2, 2),
       c=st.floats(-2, 2), count=st.integers(3, 6), rot=st.floats(0, 3))
def test_interpolation_fill_is_exact_on_linear_fields_and_touches_only_gamma(
        cx, cy, a, b, c, count, rot):
    x, y = GRID.coordinates()
    linear = a + b * x[:, None] + c * y[None, :]
    pos = corners((cx, cy), count=count, rotation=rot)
    readings = a + pos @ np.array([b, c])
    centre = pos.mean(axis=0)
    mean = np.array([a + b * centre[0] + c * centre[1], b, c, 0, 0, 0])
    est = np.full(GRID.shape, -99.0)
    i0, j0, mask = ViewScopeFill("interpolate").apply(est, GRID, pos, readings, mean, centre)
    inside = np.zeros(GRID.shape, dtype=bool)
    inside[i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]] = mask
    np.testing.assert_allclose(est[inside], linear[inside], atol=1e-9)
    assert np.all(est[~inside] == -99.0)
    _, _, again = polygon_mask(GRID, pos)
    assert again.sum() == inside.sum() > 0


def test_local_model_fill_is_exact_on_quadratic_fields():
    x, y = GRID.coordinates()
    centre = np.array([20.0, 15.0])
    mean = np.array([1.0, 0.2, -0.1, 0.03, -0.02, 0.05])
    dx, dy = x[:, None] - centre[0], y[None, :] - centre[1]
    quad = (mean[0] + mean[1] * dx + mean[2] * dy
            + 0.5 * (mean[3] * dx**2 + 2 * mean[4] * dx * dy + mean[5] * dy**2))
    pos = corners(centre)
    est = np.zeros(GRID.shape)
    i0, j0, mask = ViewScopeFill("local-model").apply(est, GRID, pos, np.zeros(4), mean, centre)
    box = est[i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]]
    ref = quad[i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]]
    np.testing.assert_allclose(box[mask], ref[mask], atol=1e-12)
    np.testing.assert_allclose(local_model(mean, centre, pos), quad[tuple(pos.T.astype(int))],
                               atol=1e-12)


def test_missing_reading_falls_back_to_the_filter_model():
    centre = np.array([20.0, 15.0])
    pos = corners(centre)
    mean = np.array([2.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    readings = 2.0 + (pos - centre) @ mean[1:3]
    gappy = readings.copy()
    gappy[1] = np.nan
    full, holes = np.zeros(GRID.shape), np.zeros(GRID.shape)
    fill = ViewScopeFill("interpolate")
    fill.apply(full, GRID, pos, readings, mean, centre)
    fill.apply(holes, GRID, pos, gappy, mean, centre)
    np.testing.assert_allclose(holes, full, atol=1e-12)


def test_truth_fill_copies_the_truth_and_needs_it():
    truth = np.random.default_rng(0).random(GRID.shape)
    pos = corners((10.0, 10.0))
    est = np.zeros(GRID.shape)
    i0, j0, mask = ViewScopeFill("truth").apply(est, GRID, pos, np.zeros(4), np.zeros(6),
                                                pos.mean(0), truth)
    box = (slice(i0, i0 + mask.shape[0]), slice(j0, j0 + mask.shape[1]))
    np.testing.assert_array_equal(est[box][mask], truth[box][mask])
    with pytest.raises(ValueError, match="truth"):
        ViewScopeFill("truth").apply(est, GRID, pos, np.zeros(4), np.zeros(6), pos.mean(0))
    with pytest.raises(ValueError, match="fill must be one of"):
        ViewScopeFill("spline")


# fill_kernel against independent formulas, on a non-square grid with spacing != 1 and a
# formation turned off the axes (so that the z_xy term of the model shows).
ODD = Grid(31, 23, 0.7)
MEAN = np.array([1.0, 0.2, -0.1, 0.03, -0.04, 0.05])


def _quadratic(mean, centre, px, py):
    dx, dy = px - centre[0], py - centre[1]
    return (mean[0] + mean[1] * dx + mean[2] * dy
            + 0.5 * mean[3] * dx * dx + mean[4] * dx * dy + 0.5 * mean[5] * dy * dy)


def _gamma(grid, pos):
    x, y = grid.coordinates()
    poly = pos[np.argsort(np.arctan2(*(pos - pos.mean(0)).T[::-1]))]
    X, Y = np.meshgrid(x, y, indexing="ij")
    left = [(b[0] - a[0]) * (Y - a[1]) - (b[1] - a[1]) * (X - a[0])
            for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True)]
    return np.min(left, axis=0), X, Y


@pytest.mark.parametrize("mode", ["local-model", "interpolate", "truth"])
def test_fill_kernel_fills_gamma_by_an_independent_formula_and_nothing_else(mode):
    from fieldseek.estimation.paper.fill import FILL_CODES, fill_kernel

    centre = np.array([10.3, 7.9])
    pos = centre + formation_offsets(5, 3.2, rotation=0.4)
    margin, X, Y = _gamma(ODD, pos)
    truth = np.random.default_rng(1).random(ODD.shape)
    if mode == "interpolate":  # exact on a linear field whatever the triangle fan
        field = 0.5 + 0.3 * X - 0.2 * Y
        readings = 0.5 + pos @ np.array([0.3, -0.2])
        mean = np.array([0.5 + 0.3 * centre[0] - 0.2 * centre[1], 0.3, -0.2, 0, 0, 0])
    else:
        field = truth if mode == "truth" else _quadratic(MEAN, centre, X, Y)
        readings, mean = np.zeros(len(pos)), MEAN
    est = np.full(ODD.shape, -7.0)
    i0, j0, mask = polygon_mask(ODD, pos)
    fill_kernel(FILL_CODES[mode], est, i0, j0, mask, ODD.spacing, centre, mean, pos,
                readings, truth)
    inside, outside = margin > 1e-6, margin < -1e-6
    np.testing.assert_allclose(est[inside], field[inside], rtol=0, atol=1e-12)
    assert np.all(est[outside] == -7.0)
    assert inside.sum() > 20


def test_local_model_off_the_cross_axes_includes_the_cross_term():
    centre = np.array([4.0, -2.0])
    pts = centre + np.array([[2.0, 1.5], [-1.0, 3.0], [0.5, -2.5], [0.0, 0.0]])
    expected = _quadratic(MEAN, centre, pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(local_model(MEAN, centre, pts), expected, rtol=0, atol=1e-14)
    no_cross = MEAN.copy()
    no_cross[4] = 0.0
    assert np.abs(local_model(no_cross, centre, pts) - expected)[:3].min() > 0.01
