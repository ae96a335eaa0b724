import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import Grid
from fieldseek.planning.analytic_loop import diamond
from fieldseek.planning.visited import VisitedMap

GRID = Grid(40, 30, 0.5)
coords = st.tuples(st.floats(-2.0, 22.0), st.floats(-2.0, 17.0))


@settings(max_examples=60, deadline=None)
@given(st.lists(coords, min_size=1, max_size=15), st.floats(0.2, 3.0))
def test_incremental_counts_and_centroid_match_brute_force(centres, radius):
    vm = VisitedMap(GRID)
    surely_in = np.zeros(GRID.shape, dtype=bool)
    maybe_in = np.zeros(GRID.shape, dtype=bool)
    x, y = GRID.coordinates()
    for c in centres:
        vm.mark_polygon(diamond(np.array(c), radius))
        # brute force on the full grid: nodes with |dx| + |dy| <= radius (the diamond). Nodes
        # within rounding of its edge may go either way (hypothesis finds such cases, e.g. a
        # centre 1e-9 off a node), so the band |dx| + |dy| = radius (1 ± 1e-7) is not judged.
        l1 = np.abs(x[:, None] - c[0]) + np.abs(y[None, :] - c[1])
        surely_in |= l1 <= radius * (1 - 1e-7)
        maybe_in |= l1 <= radius * (1 + 1e-7)
    mask = vm.mask
    assert np.all(mask[surely_in]) and not np.any(mask[~maybe_in])
    # the running sums agree with a full pass over the mask
    assert vm.count == mask.sum()
    assert vm.fraction == mask.sum() / GRID.node_count
    i, j = np.nonzero(~mask)
    got = vm.unvisited_centroid()
    if i.size == 0:
        assert got is None
    else:
        np.testing.assert_allclose(got, [x[i].mean(), y[j].mean()], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got, vm.centroid_reference(), rtol=1e-12)


def test_marking_twice_adds_nothing_and_mask_is_read_only():
    vm = VisitedMap(GRID)
    square = np.array([[2.0, 2.0], [4.0, 2.0], [4.0, 4.0], [2.0, 4.0]])
    added = vm.mark_polygon(square)
    assert added == 25  # 5 x 5 nodes at spacing 0.5, edges included
    assert vm.mark_polygon(square) == 0
    assert vm.is_visited(np.array([[3.0, 3.0], [10.0, 10.0]])).tolist() == [True, False]
    mask = vm.mask
    assert not mask.flags.writeable


def test_polygon_outside_grid_marks_nothing():
    vm = VisitedMap(GRID)
    assert vm.mark_polygon(diamond(np.array([-10.0, -10.0]), 1.0)) == 0
    assert vm.count == 0
    np.testing.assert_allclose(vm.unvisited_centroid(), [9.75, 7.25])


def test_everything_visited_gives_no_centroid():
    g = Grid(5, 5, 1.0)
    vm = VisitedMap(g)
    vm.mark_polygon(np.array([[-1.0, -1.0], [5.0, -1.0], [5.0, 5.0], [-1.0, 5.0]]))
    assert vm.unvisited_count == 0
    assert vm.unvisited_centroid() is None
    assert vm.fraction == 1.0


def test_mark_kernel_equals_an_independent_formula():
    from fieldseek.planning.visited import mark_kernel

    rng = np.random.default_rng(6)
    shape = (17, 29)
    mask = np.zeros(shape, dtype=bool)
    sums = np.zeros(3, dtype=np.int64)
    expected = np.zeros(shape, dtype=bool)
    for _ in range(30):
        bi, bj = rng.integers(1, 8, size=2)
        i0, j0 = rng.integers(0, shape[0] - bi + 1), rng.integers(0, shape[1] - bj + 1)
        inside = rng.random((bi, bj)) < 0.6
        before = expected.sum()
        expected[i0:i0 + bi, j0:j0 + bj] |= inside
        added = mark_kernel(mask, sums, int(i0), int(j0), inside)
        assert added == expected.sum() - before
        np.testing.assert_array_equal(mask, expected)
        i, j = np.nonzero(expected)
        np.testing.assert_array_equal(sums, [i.size, i.sum(), j.sum()])
