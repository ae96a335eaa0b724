"""The mapper protocol: the runner drives a mapper, the paper's fast path equals its readable
path, user mappers plug in by object or by name, and the episode guards its outputs."""

from dataclasses import dataclass

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.enkf.mapper import EnKFMapper
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.paper.mapper import PaperMapper
from fieldseek.estimation.registry import available_mappers, build_mapper, register_mapper
from fieldseek.experiment.runner import EpisodeError
from fieldseek.planning.base import Command


@dataclass(frozen=True)
class ReadablePaper(PaperMapper):
    """The paper mapper through its public update/forecast (the runner's generic path)."""

    name: str = "readable-paper"


@pytest.mark.parametrize("overrides", [
    {},
    {"estimation.paper.fill": "interpolate", "robots.dropout": 0.3},
    {"estimation.paper.fill": "truth", "domain.boundary": "neumann",
     "field.advection": [0.1, 0.05]},
    {"robots.failure_step": 20, "robots.count": 5},
    {"robots.sensing": "camera", "robots.camera_half_width": 2.5, "robots.dropout": 0.2},
    {"robots.sensing": "camera", "robots.camera_half_width": 2.0, "estimation.paper.fill":
     "interpolate", "robots.outlier_rate": 0.05, "robots.stuck_step": 15},
])
def test_paper_fast_path_equals_its_readable_path(small_scenario, overrides):
    sc = small_scenario.with_overrides(overrides) if overrides else small_scenario
    fast = fs.run_episode(sc, strategy="proposed", seed=2)
    slow = fs.run_episode(sc, strategy="proposed", seed=2,
                          mapper=ReadablePaper(fill=sc.estimation.mapper.fill))
    assert slow.estimation_method == "readable-paper" and fast.estimation_method == "paper"
    np.testing.assert_allclose(slow.mapping_error, fast.mapping_error, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(slow.estimate_snapshots, fast.estimate_snapshots, rtol=1e-12,
                               atol=1e-12)
    assert slow.mode.tolist() == fast.mode.tolist()
    np.testing.assert_array_equal(slow.diffusion_estimate, fast.diffusion_estimate)


@dataclass
class _MeanState:
    mean: np.ndarray
    std: np.ndarray
    diffusion: float
    advection: np.ndarray
    sources: np.ndarray
    seen: list


@dataclass(frozen=True)
class ConstantMapper:
    """Maps the mean of every valid reading so far onto the whole grid (a toy user mapper)."""

    name: str = "constant"

    def init(self, ctx, rng):
        shape = ctx.grid.shape
        return _MeanState(np.zeros(shape), np.ones(shape), 0.3, np.array([0.5, -0.5]),
                          np.array([[1.0, 2.0]]), [])

    def update(self, state, readings, ctx):
        assert readings.positions.shape == (readings.values.size, 2)
        state.seen.extend(readings.values[np.isfinite(readings.values)].tolist())
        state.mean[:] = np.mean(state.seen)
        return state

    def forecast(self, state, ctx):
        return state


def test_a_user_mapper_is_driven_and_recorded(small_scenario):
    res = fs.run_episode(small_scenario, strategy="lawnmower", seed=0, mapper=ConstantMapper())
    assert res.estimation_method == "constant"
    # The recorded error is the error of the mapper's map, not of any other estimate.
    level = res.estimate_final[0, 0]
    assert np.all(res.estimate_final == level) and level > 0
    np.testing.assert_allclose(res.mapping_error[-1], np.abs(res.truth_final - level).sum())
    np.testing.assert_array_equal(res.diffusion_estimate, 0.3)
    np.testing.assert_array_equal(res.advection_estimate[-1], [0.5, -0.5])
    np.testing.assert_array_equal(res.source_estimates, [[1.0, 2.0]])
    np.testing.assert_array_equal(res.estimate_std_final, 1.0)
    assert res.summary()["final_std_mean"] == 1.0


def test_a_registered_mapper_is_built_by_name_from_the_scenario(small_scenario):
    register_mapper("constant-test", lambda options: ConstantMapper(name="constant-test"))
    assert "constant-test" in available_mappers()
    sc = small_scenario.with_overrides({"estimation.method": "constant-test"})
    assert fs.run_episode(sc, seed=0, steps=5).estimation_method == "constant-test"
    assert fs.run_episode(small_scenario, seed=0, steps=5,
                          method="constant-test").estimation_method == "constant-test"


def test_unknown_method_and_bad_estimation_keys_are_refused_naming_the_key(small_scenario):
    with pytest.raises(fs.ScenarioError, match="estimation.method"):
        small_scenario.with_overrides({"estimation.method": "nope"})
    with pytest.raises(fs.ScenarioError, match="estimation.identify"):
        small_scenario.with_overrides({"estimation.identify": ["wind"]})
    with pytest.raises(fs.ScenarioError, match="estimation.identify"):
        small_scenario.with_overrides({"estimation.identify": ["diffusion", "diffusion"]})
    with pytest.raises(fs.ScenarioError, match="estimation.prior_diffusion"):
        small_scenario.with_overrides({"estimation.prior_diffusion": 0.0})
    with pytest.raises(ValueError, match="unknown estimation method"):
        build_mapper("nope", {})
    with pytest.raises(fs.ScenarioError, match=r"estimation\.paper\.ensemble: unknown key "
                                               r"\(known: fill\)"):
        small_scenario.with_overrides({"estimation.paper.ensemble": 8})


def test_the_paper_mapper_has_no_uncertainty_and_no_sources(small_scenario):
    res = fs.run_episode(small_scenario, seed=1)
    assert np.isnan(res.estimate_std_final).all()
    summary = res.summary()
    assert summary["final_std_mean"] is None and summary["final_calibration"] is None
    assert summary["estimation_method"] == "paper" and summary["source_estimates"] == []
    assert summary["diffusion_estimate"] == small_scenario.field.diffusion


def test_context_starts_from_the_prior_only_for_identified_parameters(small_scenario):
    ctx = MappingContext(grid=small_scenario.grid, boundary="dirichlet", scheme="auto", dt=1.0,
                         diffusion=0.1, advection=np.array([0.2, 0.0]), noise_std=0.05,
                         steps=10, identify=("diffusion",), prior_diffusion=0.05,
                         prior_advection=np.array([0.0, 0.3]))
    assert ctx.start_diffusion == 0.05
    np.testing.assert_array_equal(ctx.start_advection, [0.2, 0.0])


def test_planners_see_the_mappers_state(small_scenario):
    seen = []

    @dataclass(frozen=True)
    class Peek:
        name: str = "peek"

        def init(self, ctx, rng):
            return None

        def step(self, state, obs, ctx, rng):
            seen.append(obs.map.mean.shape)
            return None, Command(np.array([0.5, 0.5]), "peek")

    fs.run_episode(small_scenario, seed=0, steps=3, planner=Peek())
    assert seen == [small_scenario.grid.shape] * 4


def test_a_runaway_planner_is_clamped_to_the_speed_and_counted(small_scenario):
    @dataclass(frozen=True)
    class Runaway:
        name: str = "runaway"

        def init(self, ctx, rng):
            return None

        def step(self, state, obs, ctx, rng):
            return None, Command(np.array([100.0, 0.0]), "runaway")

    res = fs.run_episode(small_scenario, seed=0, steps=10, planner=Runaway())
    step = np.linalg.norm(np.diff(res.center, axis=0), axis=1)
    assert np.all(step <= small_scenario.robots.speed * small_scenario.field.dt + 1e-9)
    assert res.speed_clamps == 10 and res.summary()["speed_clamps"] == 10


def test_a_planner_returning_a_bare_command_gets_a_message_naming_the_protocol(small_scenario):
    @dataclass(frozen=True)
    class Bare:
        name: str = "bare"

        def init(self, ctx, rng):
            return None

        def step(self, state, obs, ctx, rng):
            return Command(np.zeros(2), "bare")

    with pytest.raises(EpisodeError, match=r"pair \(state, Command\)"):
        fs.run_episode(small_scenario, seed=0, steps=3, planner=Bare())


def test_a_field_that_overflows_stops_with_one_line_naming_the_cause(small_scenario,
                                                                     overflowing_truth):
    overflowing_truth(at=7)
    with pytest.raises(EpisodeError, match="true field became non-finite at step 7 "):
        fs.run_episode(small_scenario, seed=0)


def test_a_mapper_that_goes_non_finite_is_named(small_scenario):
    @dataclass(frozen=True)
    class Broken(ConstantMapper):
        name: str = "broken"

        def update(self, state, readings, ctx):
            state.mean[:] = np.nan if readings.step == 4 else 0.0
            return state

    with pytest.raises(EpisodeError, match="mapper 'broken' produced a non-finite map at step 4"):
        fs.run_episode(small_scenario, seed=0, mapper=Broken())


def test_readings_carry_the_planners_declarations(small_scenario):
    declared = []

    @dataclass(frozen=True)
    class Spy(ConstantMapper):
        name: str = "spy"

        def update(self, state, readings: Readings, ctx):
            declared.append(len(readings.declared))
            return super().update(state, readings, ctx)

    res = fs.run_episode(small_scenario, strategy="proposed", seed=0, mapper=Spy())
    assert len(res.sources_found) >= 1
    assert declared[-1] == len(res.sources_found)
    assert declared[0] == 0 and sorted(declared) == declared


def test_netcdf_round_trip_keeps_the_mapper_fields(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario, strategy="random", seed=0, mapper=ConstantMapper())
    back = fs.EpisodeResult.load(res.save(tmp_path / "r.nc"))
    assert back.equals(res, ignore_wall_time=False)
    assert back.estimation_method == "constant"


def test_result_file_labels_snapshots_by_step_compresses_and_names_units(small_scenario,
                                                                         tmp_path):
    import xarray as xr

    res = fs.run_episode(small_scenario, strategy="random", seed=0)
    path = res.save(tmp_path / "r.nc")
    with xr.open_dataset(path) as ds:
        last = int(res.snapshot_steps[-1])
        # snapshots are labelled by their time (CF), fields on (time, y, x)
        np.testing.assert_array_equal(ds["truth_snapshots"].sel(time=last * res.dt).T,
                                      res.truth_snapshots[-1])
        assert int(ds["snapshot_steps"].sel(time=last * res.dt)) == last
        np.testing.assert_array_equal(ds["final_truth"].T, res.truth_final)
        assert ds["center"].attrs["units"] == "m" and ds["x"].attrs["units"] == "m"
        assert ds["diffusion_estimate"].attrs["units"] == "m2 s-1"
        assert ds["truth_snapshots"].encoding.get("zlib") is True


def test_an_episode_that_ends_early_says_why(small_scenario):
    limited = small_scenario.with_overrides({"planner.source_limit": 1})
    res = fs.run_episode(limited, strategy="proposed", seed=0)
    assert res.steps < limited.run.steps
    assert res.end_reason.startswith("planner.source_limit = 1 sources declared, at step")
    crowded = fs.load_scenario("paper").with_overrides({
        "domain.size": [40, 40], "robots.start": [20.0, 20.0], "robots.formation_radius": 18.0,
        "field.sources": [{"position": [20.0, 20.0]}]})
    res = fs.run_episode(crowded, strategy="proposed", seed=0)
    assert res.steps < crowded.run.steps
    assert "Algorithm 1 found no unvisited destination" in res.summary()["end_reason"]
    full = fs.run_episode(small_scenario, strategy="lawnmower", seed=0, steps=5)
    assert full.end_reason == "budget"


def test_a_methods_own_keys_reach_its_factory_and_are_checked(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "enkf",
                                        "estimation.enkf.prior_length": 7.0,
                                        "estimation.enkf.parameter_weight": 0.5})
    mapper = sc.estimation.mapper
    assert mapper.prior_length == 7.0 and mapper.parameter_weight == 0.5
    assert build_mapper("enkf").prior_length == EnKFMapper.prior_length  # the class's default
    with pytest.raises(fs.ScenarioError, match=r"estimation\.enkf\.parameter_weight = 2\.0"):
        small_scenario.with_overrides({"estimation.enkf.parameter_weight": 2.0})
    with pytest.raises(fs.ScenarioError, match=r"estimation\.enkf\.ensemble = 1000000"):
        small_scenario.with_overrides({"estimation.enkf.ensemble": 10**6})
    # a table of a method not chosen is checked too, and an old flat key names its new place
    with pytest.raises(fs.ScenarioError, match=r"estimation\.enkf\.ensemble = 1: must be"):
        small_scenario.with_overrides({"estimation.enkf.ensemble": 1})
    with pytest.raises(fs.ScenarioError, match=r"estimation\.ensemble: moved to "
                                               r"\[estimation\.enkf\] ensemble"):
        small_scenario.with_overrides({"estimation.ensemble": 8})


def test_the_plume_keys_reach_its_factory_and_are_checked(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "plume",
                                        "estimation.plume.max_sources": 2,
                                        "estimation.plume.discrepancy_power": 0.5})
    mapper = sc.estimation.mapper
    assert mapper.max_sources == 2 and mapper.discrepancy_power == 0.5
    with pytest.raises(fs.ScenarioError, match=r"estimation\.plume\.discrepancy_power = 0\.0"):
        small_scenario.with_overrides({"estimation.plume.discrepancy_power": 0.0})
    with pytest.raises(fs.ScenarioError, match=r"estimation\.plume_max_sources: moved to "
                                               r"\[estimation\.plume\] max_sources"):
        small_scenario.with_overrides({"estimation.plume_max_sources": 2})


def test_identification_needs_a_learning_mapper_and_stable_priors(small_scenario):
    with pytest.raises(fs.ScenarioError, match="estimation.identify .* the 'paper' mapper"):
        small_scenario.with_overrides({"estimation.identify": ["diffusion"]})  # paper fixture
    with pytest.raises(fs.ScenarioError, match="estimation.prior_diffusion: dt = 1 needs"):
        small_scenario.with_overrides({"estimation.method": "plume",
                                       "estimation.identify": ["diffusion"],
                                       "estimation.prior_diffusion": 1e5})
    ok = small_scenario.with_overrides({"estimation.method": "enkf",
                                        "estimation.identify": ["diffusion", "advection"],
                                        "estimation.prior_diffusion": 0.05})
    assert ok.estimation.identify == ("diffusion", "advection")
