import numpy as np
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
