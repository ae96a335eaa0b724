"""The informative planner: explore where the map is uncertain; Algorithm 1 without a σ map."""

from dataclasses import dataclass

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.paper import PaperMapper
from fieldseek.planning.base import PlanningContext
from fieldseek.planning.informative import InformativeParams, InformativePlanner, strip_scores
from fieldseek.planning.registry import build_planner
from fieldseek.studies.stats import median_with_interval


def _ctx(grid):
    return PlanningContext(grid=grid, speed=1.0, dt=1.0, margin=3.0, start=np.array([10.0, 10]),
                           scope_width=6.0, source_limit=None)


def test_strip_score_is_the_swept_uncertainty_per_step(small_scenario):
    grid = small_scenario.grid
    ctx = _ctx(grid)
    std = np.zeros(grid.shape)
    std[30:, :] = 2.0  # uncertain for x >= 30 only
    centre = np.array([25.0, 25.0])
    s = strip_scores(std, ctx, centre, np.array([[45.0, 25.0], [5.0, 25.0], [25.0, 25.0]]))
    assert s[1] == 0.0 and s[2] == 0.0  # a leg through known ground, and no leg at all
    # 15 of the 20 units of the eastward leg lie in σ = 2 over the strip's 6-unit width
    # (bilinear ramps at x = 29..30 and a sample per unit spacing: within one cell).
    assert s[0] == pytest.approx(2.0 * 15.0 * 6.0 / 20.0, rel=0.1)


@dataclass
class _State:
    mean: np.ndarray
    std: np.ndarray
    diffusion: float = 0.1
    advection: np.ndarray = None  # type: ignore[assignment]
    sources: np.ndarray = None  # type: ignore[assignment]


@dataclass(frozen=True)
class CornerUncertain:
    """A toy mapper: knows everything but the top-right corner."""

    name: str = "corner"

    def init(self, ctx, rng):
        std = np.full(ctx.grid.shape, 1e-3)
        std[35:, 35:] = 5.0
        return _State(np.zeros(ctx.grid.shape), std, 0.1, np.zeros(2), np.zeros((0, 2)))

    def update(self, state, readings, ctx):
        return state

    def forecast(self, state, ctx):
        return state


def test_destinations_head_for_the_uncertain_region(small_scenario):
    res = fs.run_episode(small_scenario, strategy="informative", seed=0, mapper=CornerUncertain())
    assert len(res.destinations) >= 1
    first = res.destinations[0]
    start = res.center[int(res.destination_steps[0])]
    heading = (first - start) / np.linalg.norm(first - start)
    assert heading @ (np.array([42.0, 42.0]) - start) / np.linalg.norm([42 - start[0],
                                                                         42 - start[1]]) > 0.7


def test_without_a_sigma_map_it_is_proposed(small_scenario):
    a = fs.run_episode(small_scenario, strategy="informative", seed=4)
    b = fs.run_episode(small_scenario, strategy="proposed", seed=4)
    np.testing.assert_array_equal(a.center, b.center)
    np.testing.assert_array_equal(a.destinations, b.destinations)


def test_options_are_read_and_checked():
    p = build_planner("informative", {"radii": [0.3, 1.0], "candidates": 8,
                                      "temperature": 0.5})
    assert isinstance(p, InformativePlanner)
    assert p.informative == InformativeParams(radii=(0.3, 1.0), candidates=8, temperature=0.5)
    with pytest.raises(ValueError, match=r"planner\.informative\.radii = 3"):
        build_planner("informative", {"radii": 3})
    with pytest.raises(fs.ScenarioError, match=r"planner\.informative\.radii = \[0\.0\]"):
        fs.load_scenario("paper").with_overrides({"planner.informative.radii": [0.0]})
    with pytest.raises(fs.ScenarioError, match=r"planner\.informative_radii: moved to "
                                               r"\[planner\.informative\] radii"):
        fs.load_scenario("paper").with_overrides({"planner.informative_radii": [1.0]})


def test_confidence_ends_the_episode_when_the_map_expects_a_small_error(small_scenario):
    @dataclass(frozen=True)
    class Sure(CornerUncertain):
        name: str = "sure"

        def init(self, ctx, rng):
            st = super().init(ctx, rng)
            st.mean[:] = 1.0
            st.std[:] = 0.5
            return st

        def update(self, state, readings, ctx):
            state.std *= 0.9  # grows more certain every step
            return state

    sc = small_scenario.with_overrides({"planner.confidence": 0.05,
                                        "estimation.method": "plume"})
    res = fs.run_episode(sc, strategy="random", seed=0, mapper=Sure())
    expected = np.sqrt(2 / np.pi) * 0.5 * 0.9 ** (np.arange(res.steps + 1) + 1)
    np.testing.assert_allclose(res.expected_error, expected, rtol=1e-9)
    k = int(np.argmax(expected <= 0.05))
    assert res.steps == k and res.confidence_step == k
    assert res.summary()["confidence_step"] == k and "confident" in res.end_reason
    assert fs.run_episode(small_scenario, strategy="random", seed=0,
                          mapper=Sure()).confidence_step == -1  # off by default


def test_confidence_needs_a_mapper_with_a_sigma(small_scenario, tmp_path, capsys):
    # the paper's map has no σ: nothing to expect its error from, so no stop at step 0
    with pytest.raises(fs.ScenarioError, match=r"^planner\.confidence = 0\.05: needs a mapper "
                                               r"with a σ .* the 'paper' mapper has none"):
        small_scenario.with_overrides({"planner.confidence": 0.05})
    sc = small_scenario.with_overrides({"planner.confidence": 0.05,
                                        "estimation.method": "plume"})
    with pytest.raises(fs.ScenarioError, match=r"^planner\.confidence = 0\.05: .* 'paper'"):
        fs.run_episode(sc, seed=0, steps=3, method="paper")
    with pytest.raises(fs.ScenarioError, match=r"^planner\.confidence = 0\.05: .* 'paper'"):
        fs.run_episode(sc, seed=0, steps=3, mapper=PaperMapper())
    from fieldseek.cli import main

    out = tmp_path / "o"
    assert main(["run", "paper", "--method", "paper", "--set", "planner.confidence=0.05",
                 "--out", str(out)]) == 2
    assert "planner.confidence = 0.05" in capsys.readouterr().err and not out.exists()
    # and the paper map's expected-error column is NaN from the first step, not 0
    res = fs.run_episode(small_scenario, seed=0, steps=3)
    assert np.isnan(res.expected_error).all()


def test_steps_to_error_is_the_first_step_it_stays_below(small_scenario):
    res = fs.run_episode(small_scenario, strategy="random", seed=0, steps=5)
    res.normalized_error = np.array([1.0, 0.04, 0.2, 0.04, 0.03, 0.01])
    assert res.steps_to_error(0.05) == 3
    assert res.steps_to_error(0.02) == 5
    assert res.steps_to_error(0.001) is None
    assert res.steps_to_error(2.0) == 0


def test_median_interval_is_distribution_free_and_knows_never():
    m = median_with_interval(np.arange(1.0, 21.0))
    assert m.median == 10.5 and m.n == 20 and m.reached == 20
    assert m.ci95 == (6.0, 15.0)  # order statistics 6 and 15 of 20 (binomial, >= 95%)
    never = median_with_interval([5.0, np.inf, np.inf])
    assert never.median == np.inf and never.reached == 1
    assert never.as_dict()["median"] is None


def test_where_the_mapper_is_silent_unvisited_ground_counts_as_uncertain(small_scenario):
    from fieldseek.planning.base import Observation
    from fieldseek.planning.visited import VisitedMap

    grid = small_scenario.grid
    ctx = _ctx(grid)
    visited = VisitedMap(grid)
    west = np.zeros(grid.shape, dtype=bool)
    west[:25, :] = True  # x < 25 visited
    visited.mark_mask(0, 0, west)
    # A source model sure of itself everywhere, with more σ in the visited west than in the
    # unvisited east: it says nothing of plumes it has not met.
    std = np.full(grid.shape, 1e-4)
    std[:25, :] = 1e-3
    mean = np.zeros(grid.shape)
    mean[10:14, 20:24] = 4.0
    state = _State(mean, std, 0.1, np.zeros(2), np.zeros((0, 2)))
    centre = np.array([25.0, 25.0])
    obs = Observation(0, centre, 0.0, np.zeros(2), np.eye(2), visited, map=state)
    rng = np.random.default_rng(0)
    floored = InformativePlanner(informative=InformativeParams(unseen=0.1))
    east = floored.choose_destination(obs, ctx, rng)
    assert east is not None and east[0] > centre[0] + 5  # toward the unvisited half
    blind = InformativePlanner(informative=InformativeParams(unseen=0.0))
    west_choice = blind.choose_destination(obs, ctx, rng)
    assert west_choice is not None and west_choice[0] < centre[0] - 5  # σ alone: the west


def test_the_mappers_share_for_unfound_sources_is_removed_not_counted_twice(small_scenario):
    from fieldseek.estimation.mapper import known_std

    @dataclass
    class Plain:
        std: np.ndarray

    @dataclass
    class Split:
        std: np.ndarray
        unseen_std: np.ndarray

    rng = np.random.default_rng(3)
    model = rng.uniform(0.0, 1.0, (6, 5))
    unseen = rng.uniform(0.0, 2.0, (6, 5))
    total = np.hypot(model, unseen)
    np.testing.assert_allclose(known_std(Split(total, unseen), total), model, atol=1e-12)
    assert known_std(Plain(total), total) is total
    # The plume mapper splits its σ so: the share is part of σ and never above it.
    sc = small_scenario.with_overrides({"run.steps": 20})
    mapper = fs.build_mapper("plume")
    seen = []

    class Probe:
        name = "probe"

        def init(self, ctx, rng):
            return mapper.init(ctx, rng)

        def update(self, state, readings, ctx):
            out = mapper.update(state, readings, ctx)
            seen.append((out.std.copy(), out.unseen_std.copy()))
            return out

        def forecast(self, state, ctx):
            return mapper.forecast(state, ctx)

    fs.run_episode(sc, strategy="proposed", seed=0, mapper=Probe())
    std, share = seen[-1]
    assert share.max() > 0.0, "the prior for unfound sources is on by default"
    assert np.all(share <= std + 1e-12)


def test_the_pure_steps_to_error_agrees_with_the_result_method(small_scenario):
    from fieldseek.experiment.metrics import steps_to_error

    curve = np.array([1.0, 0.04, 0.2, 0.04, 0.03, 0.01])
    assert [steps_to_error(curve, x) for x in (0.05, 0.02, 0.001, 2.0)] == [3, 5, None, 0]
    assert steps_to_error(np.array([0.5, np.nan, 0.01]), 0.1) == 2  # NaN counts as above
