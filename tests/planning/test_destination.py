import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import Grid
from fieldseek.planning.analytic_loop import diamond
from fieldseek.planning.destination import (
    DestinationParams,
    candidate_ring,
    cosine_similarity,
    first_visited_along,
    nearest_unvisited,
    select_destination,
    softmax,
)
from fieldseek.planning.visited import VisitedMap

GRID = Grid(60, 50, 1.0)
MARGIN = 3.0


def visited_along(path, grid=GRID, radius=3.0):
    vm = VisitedMap(grid)
    for c in path:
        vm.mark_polygon(diamond(np.asarray(c, dtype=float), radius))
    return vm


def random_path(rng, n, grid=GRID):
    lx, ly = grid.extent
    p = rng.uniform([MARGIN, MARGIN], [lx - MARGIN, ly - MARGIN])
    out = [p]
    for _ in range(n):
        p = grid.clip(p + rng.normal(0, 1.5, 2), MARGIN)
        out.append(p)
    return out


def segment(start, end, t):
    return start + np.asarray(t)[..., None] * (end - start)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000))
def test_ray_traversal_matches_fine_sampling(seed):
    """Brute force: sample each segment finely; the traversal's t must be the entry point."""
    rng = np.random.default_rng(seed)
    vm = visited_along(random_path(rng, int(rng.integers(1, 40))))
    lx, ly = GRID.extent
    starts = rng.uniform([0, 0], [lx, ly], size=(8, 2))
    end = rng.uniform([0, 0], [lx, ly])
    t = first_visited_along(vm, starts, end)
    fine = np.linspace(0.0, 1.0, 20001)
    for k in range(8):
        hits = vm.is_visited(segment(starts[k], end, fine))
        if t[k] < 0:
            assert not hits.any()
            continue
        # just after t the segment is inside a visited cell ...
        assert vm.is_visited(segment(starts[k], end, min(t[k] + 1e-7, 1.0))[None])[0]
        # ... and no sampled point before t is
        assert not hits[fine < t[k] - 1e-9].any()
        # so the first sampled visited point is at t, up to one sample (or a corner clip)
        first = fine[np.argmax(hits)] if hits.any() else 1.0
        assert first >= t[k] - 1e-9


def test_ray_simple_cases():
    vm = VisitedMap(GRID)
    vm.mark_polygon(np.array([[9.6, 9.6], [10.4, 9.6], [10.4, 10.4], [9.6, 10.4]]))  # node 10,10
    t = first_visited_along(vm, np.array([[30.0, 10.0], [30.0, 30.0]]), np.array([0.0, 10.0]))
    np.testing.assert_allclose(t[0], (30.0 - 10.5) / 30.0)
    assert t[1] == -1.0


def test_softmax_and_similarity():
    p = softmax(np.array([1000.0, 999.0, -1e6]), 1.0)
    assert np.all(p >= 0) and p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(p[:2] / p[:2].sum(), [1 / (1 + np.exp(-1)), 1 / (1 + np.e)])
    s = cosine_similarity(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 1.0], [1.0, 0.0]]))
    np.testing.assert_allclose(s, [np.sqrt(0.5), 0.0])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["printed", "centre"]),
       st.sampled_from([0.1, 1.0, 10.0]), st.integers(1, 48), st.floats(2.0, 40.0))
def test_destination_inside_unvisited_and_probabilities(seed, sim, temp, k, d):
    rng = np.random.default_rng(seed)
    path = random_path(rng, int(rng.integers(1, 80)))
    vm = visited_along(path)
    params = DestinationParams(distance=d, candidates=k, temperature=temp, similarity=sim)
    was_visited = vm.mask.copy()
    choice = select_destination(path[-1], vm, MARGIN, params, rng)
    assert choice.fallback != "exhausted"
    dest = choice.destination
    assert GRID.contains(dest, MARGIN)
    i, j = GRID.nearest_node(dest)
    assert not was_visited[i, j]
    if choice.fallback in ("none", "grown"):
        p = choice.probabilities
        assert np.all(p >= 0) and p.sum() == pytest.approx(1.0)
        assert p.size == choice.feasible.sum() == choice.weights.size
        np.testing.assert_allclose(np.linalg.norm(dest - path[-1]), choice.distance)


def test_same_seed_same_destinations():
    path = random_path(np.random.default_rng(3), 50)
    vm = visited_along(path)
    params = DestinationParams()
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(42)
        runs.append([select_destination(path[-1], vm, MARGIN, params, rng).destination
                     for _ in range(10)])
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_weights_follow_equation_6():
    vm = visited_along([np.array([10.0, 25.0])])
    centre = np.array([10.0, 25.0])
    params = DestinationParams(distance=20.0, candidates=4, similarity="printed")
    choice = select_destination(centre, vm, MARGIN, params, np.random.default_rng(0))
    kept = choice.candidates[choice.feasible]
    cu = vm.unvisited_centroid()
    for c, w in zip(kept, choice.weights, strict=True):
        a, b = centre - cu, c - cu
        sim = a @ b / np.linalg.norm(a) / np.linalg.norm(b)
        # the diamond of radius 3 ends 3.5 cells from the centre along the axes
        np.testing.assert_allclose(w, sim * (20.0 - 3.5), rtol=1e-12)


def test_empty_ring_grows_distance_then_falls_back_to_nearest():
    g = Grid(40, 40, 1.0)
    vm = VisitedMap(g)
    vm.mark_polygon(np.array([[0.0, 0.0], [39.0, 0.0], [39.0, 39.0], [0.0, 39.0]]))
    # leave a single unvisited node: rebuild with everything but (30, 30) marked
    vm = VisitedMap(g)
    for poly in ([[0, 0], [39, 0], [39, 29.5], [0, 29.5]], [[0, 29.5], [29.5, 29.5],
                 [29.5, 39], [0, 39]], [[30.5, 29.5], [39, 29.5], [39, 39], [30.5, 39]],
                 [[29.5, 30.5], [30.5, 30.5], [30.5, 39], [29.5, 39]]):
        vm.mark_polygon(np.array(poly, dtype=float))
    assert vm.unvisited_count == 1
    params = DestinationParams(distance=5.0, candidates=8)
    choice = select_destination(np.array([10.0, 10.0]), vm, MARGIN, params,
                                np.random.default_rng(0))
    assert choice.fallback == "nearest"
    np.testing.assert_array_equal(choice.destination, [30.0, 30.0])
    assert choice.distance == pytest.approx(np.hypot(39.0, 39.0))


def test_grown_ring():
    vm = visited_along([np.array([30.0, 25.0])], radius=8.0)
    params = DestinationParams(distance=4.0, candidates=12)
    choice = select_destination(np.array([30.0, 25.0]), vm, MARGIN, params,
                                np.random.default_rng(1))
    assert choice.fallback == "grown"
    assert choice.distance == pytest.approx(9.0)  # 4 * 1.5 * 1.5, first ring leaving Γ


def test_nothing_unvisited_is_exhausted():
    g = Grid(20, 20, 1.0)
    vm = VisitedMap(g)
    # everything inside the margin box visited, only the border strip left
    vm.mark_polygon(np.array([[3.0, 3.0], [16.0, 3.0], [16.0, 16.0], [3.0, 16.0]]))
    assert vm.unvisited_count > 0
    choice = select_destination(np.array([10.0, 10.0]), vm, MARGIN, DestinationParams(),
                                np.random.default_rng(0))
    assert choice.fallback == "exhausted" and choice.destination is None
    assert nearest_unvisited(vm, np.array([10.0, 10.0]), MARGIN) is None


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_nearest_unvisited_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    vm = visited_along(random_path(rng, int(rng.integers(1, 200))), radius=5.0)
    p = rng.uniform([0, 0], GRID.extent)
    got = nearest_unvisited(vm, p, MARGIN)
    x, y = GRID.coordinates()
    ok = (~vm.mask) & GRID.contains(np.stack(np.meshgrid(x, y, indexing="ij"), -1), MARGIN)
    i, j = np.nonzero(ok)
    if i.size == 0:
        assert got is None
        return
    best = np.min(np.hypot(x[i] - p[0], y[j] - p[1]))
    assert np.hypot(*(got - p)) == pytest.approx(best)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["printed", "centre"]),
       st.floats(5.0, 40.0), st.integers(1, 48))
def test_selection_equals_the_readable_formulas(seed, similarity, distance, count):
    # select_destination runs compiled kernels; here Algorithm 1 is written out with the
    # public numpy functions and the two must agree on D, D_u, the weights and the draw.
    rng = np.random.default_rng(seed)
    vm = visited_along(random_path(rng, 40))
    centre = vm.grid.clip(rng.uniform([0.0, 0.0], vm.grid.extent), MARGIN)
    params = DestinationParams(distance=distance, candidates=count, similarity=similarity)
    choice = select_destination(centre, vm, MARGIN, params, np.random.default_rng(seed))
    if choice.fallback not in ("none", "grown"):
        return
    cands = candidate_ring(centre, choice.distance, count)
    np.testing.assert_allclose(choice.candidates, cands, rtol=0, atol=1e-12)
    feasible = vm.grid.contains(cands, MARGIN) & ~vm.is_visited(cands)
    np.testing.assert_array_equal(choice.feasible, feasible)
    kept, cu = cands[feasible], vm.unvisited_centroid()
    if similarity == "printed":
        sim = cosine_similarity(centre - cu, kept - cu)
    else:
        sim = cosine_similarity(cu - centre, kept - centre)
    t = first_visited_along(vm, kept, centre)
    w = sim * np.where(t < 0.0, 1.0, t) * np.linalg.norm(kept - centre, axis=1)
    np.testing.assert_allclose(choice.weights, w, rtol=1e-12, atol=1e-12)
    p = np.exp(w - w.max())
    np.testing.assert_allclose(choice.probabilities, p / p.sum(), rtol=1e-12, atol=1e-15)
    cdf = np.cumsum(choice.probabilities)
    u = np.random.default_rng(seed).random()
    expected = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), len(kept) - 1)
    assert choice.index == expected


@pytest.mark.parametrize("temperature", [0.3, 4.0, 25.0])
def test_probabilities_are_the_softmax_of_the_weights_over_the_temperature(temperature):
    # Eq. (8) with T != 1: p_i = exp(w_i / T) / sum_j exp(w_j / T), on a grid of spacing 0.8.
    grid = Grid(70, 55, 0.8)
    rng = np.random.default_rng(5)
    path = random_path(rng, 40, grid)
    vm = visited_along(path, grid)
    params = DestinationParams(distance=15.0, candidates=24, temperature=temperature)
    choice = select_destination(path[-1], vm, MARGIN, params, rng)
    assert choice.fallback == "none" and choice.weights.size >= 3
    w = choice.weights
    expected = np.exp((w - w.max()) / temperature)
    np.testing.assert_allclose(choice.probabilities, expected / expected.sum(), rtol=1e-12)
    np.testing.assert_allclose(softmax(w, temperature), expected / expected.sum(), rtol=1e-12)
    assert np.ptp(w) > temperature * 0.1  # the temperature matters for these weights


def test_away_keeps_only_candidates_behind_the_declared_source_and_falls_back_to_all():
    centre = np.array([30.0, 25.0])
    vm = visited_along([centre])
    params = DestinationParams(distance=15.0, candidates=12)
    uphill = np.array([1.0, 1.0])  # a declared source up the gradient, to the north-east
    full = select_destination(centre, vm, MARGIN, params, np.random.default_rng(2))
    back = select_destination(centre, vm, MARGIN, params, np.random.default_rng(2), uphill)
    offsets = back.candidates[back.feasible] - centre
    assert np.all(offsets @ uphill <= 0.0)  # none within 90° of it
    assert back.feasible.sum() == np.sum(full.feasible & ((full.candidates - centre) @ uphill
                                                          <= 0.0)) > 0
    for seed in range(10):
        dest = select_destination(centre, vm, MARGIN, params, np.random.default_rng(seed),
                                  uphill).destination
        assert (dest - centre) @ uphill <= 1e-9
    # Near the south-west corner every feasible candidate lies within 90° of (1, 1):
    corner = np.array([5.0, 5.0])
    vm2 = visited_along([corner])
    got = select_destination(corner, vm2, MARGIN, params, np.random.default_rng(0), uphill)
    plain = select_destination(corner, vm2, MARGIN, params, np.random.default_rng(0))
    assert plain.feasible.any()
    assert np.all((plain.candidates[plain.feasible] - corner) @ uphill > 0.0)
    np.testing.assert_array_equal(got.feasible, plain.feasible)
    np.testing.assert_array_equal(got.destination, plain.destination)
