import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import (
    Grid,
    order_polygon,
    polygon_mask,
    sample_bilinear,
    sample_bilinear_reference,
)

GRID = Grid(30, 20, 0.5)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(-5, 5), b=st.floats(-5, 5), c=st.floats(-5, 5),
       xs=st.lists(st.tuples(st.floats(0, 14.5), st.floats(0, 9.5)), min_size=1, max_size=8))
def test_bilinear_is_exact_on_linear_fields(a, b, c, xs):
    x, y = GRID.coordinates()
    field = a + b * x[:, None] + c * y[None, :]
    pts = np.array(xs)
    expected = a + b * pts[:, 0] + c * pts[:, 1]
    np.testing.assert_allclose(sample_bilinear(field, GRID, pts), expected, atol=1e-9)
    np.testing.assert_allclose(sample_bilinear_reference(field, GRID, pts), expected, atol=1e-9)


def test_bilinear_hits_nodes_and_clamps_outside():
    field = np.random.default_rng(0).random(GRID.shape)
    pts = np.array([[1.0, 2.5], [14.5, 9.5], [-3.0, 4.0]])
    got = sample_bilinear(field, GRID, pts)
    assert got[0] == field[2, 5]
    assert got[1] == field[29, 19]
    assert got[2] == field[0, 8]


def brute_force_inside(grid, poly, slack):
    x, y = grid.coordinates()
    X, Y = np.meshgrid(x, y, indexing="ij")
    inside = np.ones(grid.shape, dtype=bool)
    n = len(poly)
    for e in range(n):
        (x1, y1), (x2, y2) = poly[e], poly[(e + 1) % n]
        inside &= (x2 - x1) * (Y - y1) - (y2 - y1) * (X - x1) >= -slack * np.hypot(x2 - x1, y2 - y1)
    return inside


@settings(max_examples=40, deadline=None)
@given(cx=st.floats(-2, 16), cy=st.floats(-2, 11), r=st.floats(0.3, 4.0),
       n=st.integers(3, 8), phase=st.floats(0, 6.3))
def test_polygon_mask_matches_brute_force(cx, cy, r, n, phase):
    ang = phase + 2 * np.pi * np.arange(n) / n
    verts = np.c_[cx + r * np.cos(ang), cy + r * np.sin(ang)][::-1]  # clockwise on purpose
    i0, j0, mask = polygon_mask(GRID, verts)
    full = np.zeros(GRID.shape, dtype=bool)
    if mask.size:
        full[i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]] = mask
    # Nodes within 1e-6 of an edge may fall either way; every other node must agree.
    surely_in = brute_force_inside(GRID, order_polygon(verts), -1e-6)
    maybe_in = brute_force_inside(GRID, order_polygon(verts), 1e-6)
    assert np.all(full[surely_in])
    assert not np.any(full[~maybe_in])


def test_contains_and_clip_respect_margin():
    pts = np.array([[0.5, 0.5], [13.0, 8.0], [20.0, -1.0]])
    np.testing.assert_array_equal(GRID.contains(pts, margin=1.0), [False, True, False])
    clipped = GRID.clip(pts, margin=1.0)
    assert np.all(GRID.contains(clipped, margin=1.0 - 1e-12))


# Each compiled kernel against an independent formula, on a non-square grid with spacing != 1.
ODD = Grid(23, 17, 0.7)


def test_bilinear_kernel_equals_scipy_linear_interpolation():
    from scipy.interpolate import RegularGridInterpolator

    from fieldseek.field.grid import bilinear_kernel

    rng = np.random.default_rng(11)
    field = rng.normal(size=ODD.shape)
    lx, ly = ODD.extent
    pts = np.c_[rng.uniform(-2.0, lx + 2.0, 200), rng.uniform(-2.0, ly + 2.0, 200)]
    out = np.empty(len(pts))
    bilinear_kernel(field, pts, ODD.spacing, out)
    x, y = ODD.coordinates()
    clamped = np.c_[np.clip(pts[:, 0], 0.0, lx), np.clip(pts[:, 1], 0.0, ly)]
    expected = RegularGridInterpolator((x, y), field, method="linear")(clamped)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_polygon_mask_kernel_equals_a_full_grid_half_plane_test(seed):
    from fieldseek.field.grid import polygon_mask_kernel

    rng = np.random.default_rng(seed)
    x, y = ODD.coordinates()
    X, Y = np.meshgrid(x, y, indexing="ij")
    for _ in range(20):
        n = int(rng.integers(3, 7))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = rng.uniform(0.5, 4.0)
        c = rng.uniform([-1.0, -1.0], [ODD.extent[0] + 1.0, ODD.extent[1] + 1.0])
        poly = c + r * np.c_[np.cos(ang), np.sin(ang)]  # counter-clockwise, convex
        left = [(b[0] - a[0]) * (Y - a[1]) - (b[1] - a[1]) * (X - a[0])
                for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True)]
        margin = np.min(left, axis=0)
        i0, j0, mask = polygon_mask_kernel(rng.permutation(poly), ODD.spacing, ODD.nx, ODD.ny)
        full = np.zeros(ODD.shape, dtype=bool)
        full[i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]] = mask
        clear = np.abs(margin) > 1e-6
        np.testing.assert_array_equal(full[clear], (margin >= 0)[clear])
        if mask.size:  # the box lies within Γ's bounding box (the fill touches no more)
            lo, hi = poly.min(axis=0), poly.max(axis=0)
            assert i0 * ODD.spacing >= lo[0] - 1e-9 and j0 * ODD.spacing >= lo[1] - 1e-9
            assert (i0 + mask.shape[0] - 1) * ODD.spacing <= hi[0] + 1e-9
            assert (j0 + mask.shape[1] - 1) * ODD.spacing <= hi[1] + 1e-9
