import subprocess
import sys

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.planning.base import Command


def test_result_has_every_array_with_the_contract_shapes(small_scenario):
    res = fs.run_episode(small_scenario, strategy="proposed", seed=1)
    k1, n = res.steps + 1, small_scenario.robots.count
    assert res.steps == small_scenario.run.steps
    for name in ("mapping_error", "normalized_error", "rmse", "value_estimate", "value_true",
                 "coverage", "mode"):
        assert getattr(res, name).shape == (k1,), name
    for name in ("center", "gradient_estimate", "gradient_true"):
        assert getattr(res, name).shape == (k1, 2), name
    assert res.robots.shape == (k1, n, 2)
    assert res.truth_final.shape == res.estimate_final.shape == small_scenario.grid.shape
    assert res.destinations.shape[1] == 2 and len(res.destination_steps) == len(res.destinations)
    assert set(res.mode) <= {"seek", "explore"}
    np.testing.assert_allclose(res.center, res.robots.mean(axis=1), atol=1e-12)
    assert np.all(np.diff(res.coverage) >= 0)
    assert list(res.snapshot_steps) == [0, 20, 40, 60, 80]
    # The reconstruction starts from zero and only Γ is filled at step 0: e_M(0) is nearly
    # the whole mass of the truth (measured 0.9991-0.9994 over seeds 0-7), and 80 steps take
    # it to 0.56-0.62 of that.
    assert 0.998 < res.normalized_error[0] < 1.0
    assert res.mapping_error[-1] < 0.65 * res.mapping_error[0]


def test_every_robot_stays_inside_the_domain(small_scenario):
    for strategy in fs.available_strategies():
        res = fs.run_episode(small_scenario, strategy=strategy, seed=2)
        assert np.all(small_scenario.grid.contains(res.robots)), strategy


def test_same_seed_gives_identical_results_and_another_seed_does_not(small_scenario):
    a = fs.run_episode(small_scenario, strategy="random", seed=3)
    b = fs.run_episode(small_scenario, strategy="random", seed=3)
    c = fs.run_episode(small_scenario, strategy="random", seed=4)
    assert a.equals(b)
    assert not a.equals(c)


def test_observing_the_run_does_not_change_it(small_scenario):
    seen = []
    quiet = fs.run_episode(small_scenario, seed=5)
    watched = fs.run_episode(small_scenario, seed=5, progress=lambda k, n: seen.append(k))
    assert quiet.equals(watched)
    assert seen == list(range(1, small_scenario.run.steps + 1))


def test_netcdf_round_trip_is_exact(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario, seed=6)
    path = res.save(tmp_path / "run.nc")
    back = fs.EpisodeResult.load(path)
    assert back.equals(res, ignore_wall_time=False)
    assert back.summary() == res.summary()

    import xarray as xr
    with xr.open_dataset(path) as ds:
        assert ds.attrs["strategy"] == "proposed" and ds.attrs["seed"] == 6
        assert ds["truth_snapshots"].dims == ("time", "y", "x")  # CF order; x across
        assert "flag_meanings" in ds["mode"].attrs


def test_the_filter_tracks_the_truth_along_the_path(small_scenario):
    res = fs.run_episode(small_scenario, seed=7)
    err = np.abs(res.value_estimate - res.value_true)[10:]
    assert np.median(err) < 2 * small_scenario.robots.noise_std
    g, gt = res.gradient_estimate[10:], res.gradient_true[10:]
    strong = np.linalg.norm(gt, axis=1) > 0.05
    cos = np.sum(g[strong] * gt[strong], axis=1) / (
        np.linalg.norm(g[strong], axis=1) * np.linalg.norm(gt[strong], axis=1))
    assert np.median(np.degrees(np.arccos(np.clip(cos, -1, 1)))) < 10.0


def test_source_limit_ends_the_episode(small_scenario):
    sc = small_scenario.with_overrides({"planner.source_limit": 1, "run.steps": 300})
    res = fs.run_episode(sc, seed=0)
    assert len(res.sources_found) == 1
    assert res.steps < 300
    assert res.snapshot_steps[-1] == res.steps


@pytest.mark.parametrize("seed", [1, 3, 8])
def test_faults_do_not_stop_the_run(small_scenario, seed):
    sc = small_scenario.with_overrides({"robots.dropout": 0.2, "robots.failure_step": 30})
    res = fs.run_episode(sc, seed=seed)
    assert res.steps == sc.run.steps
    assert np.all(np.isfinite(res.value_estimate))
    lost = res.robots[30:, -1]
    np.testing.assert_array_equal(lost, np.broadcast_to(lost[0], lost.shape))
    # The survivors move on; a seek leg may hold still on arrival until its gradient is
    # significant (seed 8 holds one step since issue 23's jump-away rule changed its path).
    moving = np.diff(res.robots[29:, 0], axis=0).any(axis=1)
    assert moving.mean() > 0.9 and moving[-5:].any()
    err = np.abs(res.value_estimate - res.value_true)[40:]
    assert np.median(err) < 0.15  # measured 0.050, 0.048, 0.097 (0.05-0.20 over seeds 0-7)


def test_a_user_planner_plugs_in(small_scenario):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Eastward:
        name: str = "eastward"

        def init(self, ctx, rng):
            return 0

        def step(self, state, obs, ctx, rng):
            return state + 1, Command(velocity=np.array([ctx.speed, 0.0]), mode="east",
                                      done=state >= 9)

    res = fs.run_episode(small_scenario, planner=Eastward())
    assert res.strategy == "eastward" and res.steps == 9
    np.testing.assert_allclose(res.center[-1] - res.center[0], [9.0, 0.0], atol=1e-9)


@pytest.mark.parametrize(("velocity", "message"), [
    ([0.5, 0.0], None),  # a list is accepted
    ([np.nan, 0.0], "non-finite velocity"),
    ([1.0, 2.0, 3.0], r"velocity of shape \(3,\)"),
])
def test_a_user_planners_velocity_is_checked(small_scenario, velocity, message):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Fixed:
        name: str = "fixed"

        def init(self, ctx, rng):
            return None

        def step(self, state, obs, ctx, rng):
            return state, Command(velocity=velocity, mode="fixed")

    if message is None:
        res = fs.run_episode(small_scenario, planner=Fixed(), steps=4)
        np.testing.assert_allclose(res.center[-1] - res.center[0], [2.0, 0.0], atol=1e-9)
    else:
        with pytest.raises(ValueError, match=f"planner 'fixed' returned a {message}"):
            fs.run_episode(small_scenario, planner=Fixed(), steps=4)


def test_unknown_strategy_is_refused(small_scenario):
    with pytest.raises(ValueError, match="known strategies"):
        fs.run_episode(small_scenario, strategy="teleport")


#: The tests below of where ``proposed`` and ``gradient`` go and what they declare run on the
#: paper mapper, the compiled one (they were written when it was the default): the planners
#: do not read the map, so their episodes are the same step for step with the default plume
#: mapper (checked by the test that follows), which takes ~100x longer to give them (~6 s for
#: a 600-step episode in a wind, against 0.05 s).
FAST_MAPPER = "paper"


def test_where_proposed_and_gradient_go_does_not_depend_on_the_mapper():
    emitters = fs.load_scenario("advection")
    emitters = emitters.with_overrides({"field.sources": [
        {"position": list(s.position), "emission": 0.1} for s in emitters.field.sources]})
    # proposed in a wind past both of its declarations (steps 55 and 117), gradient past its one
    for sc, strategy, steps in ((emitters, "proposed", 130),
                                (fs.load_scenario("paper"), "gradient", 40)):
        plume = fs.run_episode(sc, strategy=strategy, seed=0, steps=steps, method="plume")
        fast = fs.run_episode(sc, strategy=strategy, seed=0, steps=steps, method=FAST_MAPPER)
        assert len(plume.sources_found) >= 1, strategy
        np.testing.assert_array_equal(fast.robots, plume.robots)
        np.testing.assert_array_equal(fast.mode, plume.mode)
        np.testing.assert_array_equal(fast.sources_found, plume.sources_found)
        np.testing.assert_array_equal(fast.source_steps, plume.source_steps)


@pytest.mark.slow
def test_paper_proposed_finds_both_sources_and_gradient_finds_one():
    sc = fs.load_scenario("paper")
    truth = sc.source_positions()
    both = 0
    for seed in range(20):
        res = fs.run_episode(sc, strategy="proposed", seed=seed, method=FAST_MAPPER)
        m = res.source_match
        first = m.errors[m.found & ~m.duplicate]  # the first declaration of each true source
        if len(first) >= 2 and np.all(np.sort(first)[:2] <= 3.0):
            both += 1
    assert both >= 19  # measured 20/20, the first declaration of each within 1.03
    for seed in range(3):
        res = fs.run_episode(sc, strategy="gradient", seed=seed, method=FAST_MAPPER)
        assert len(res.sources_found) == 1
        assert np.min(np.linalg.norm(truth - res.sources_found[0], axis=1)) <= 3.0


def test_sources_in_a_wind_are_matched_where_the_plume_was_when_declared():
    sc = fs.load_scenario("advection")
    for seed in range(3):
        res = fs.run_episode(sc, seed=seed, method=FAST_MAPPER)
        v = np.array(sc.field.advection)
        np.testing.assert_allclose(res.true_sources_at(100),
                                   sc.source_positions() + v * 100 * sc.field.dt)
        assert len(res.sources_found) >= 1
        # Matched against the drifted plumes, every declaration is close to one; the planner
        # tracks declared plumes with the wind, so no plume is declared twice.
        assert np.all(res.source_errors <= 2.0)  # measured 0.82-1.31 over seeds 0-2
        assert len(res.sources_found) <= len(sc.field.sources)
        assert res.summary()["duplicate_declarations"] == 0


def test_the_filter_uncertainty_is_recorded_and_roughly_calibrated_on_paper():
    # The filter's process noise is tuned to the paper's plume scale (width 8): there the error
    # lies within 2σ on 85-90% of the steps (95% would be exact calibration). On narrower
    # plumes (width 5) it is over-confident (~30-50%); see the issue notes.
    res = fs.run_episode(fs.load_scenario("paper"), seed=0)
    assert res.value_std.shape == (res.steps + 1,) and res.gradient_std.shape == (res.steps + 1, 2)
    assert np.all(res.value_std > 0) and np.all(res.gradient_std > 0)
    assert res.value_std[-1] < res.value_std[0]  # the prior is wide; readings shrink it
    z = (res.value_estimate - res.value_true)[10:] / res.value_std[10:]
    assert np.mean(np.abs(z) <= 2.0) >= 0.8


def test_the_warm_up_loads_every_kernel_an_episode_uses():
    # In a fresh process (so that nothing else has loaded a kernel yet): after
    # load_step_kernels, episodes of every strategy call no kernel for the first time, so
    # their wall_seconds contain no loading or compiling.
    code = """
import gc, numba, fieldseek as fs
from fieldseek.experiment.runner import load_step_kernels
def loaded():
    return {o.py_func.__qualname__: len(o.signatures) for o in gc.get_objects()
            if isinstance(o, numba.core.registry.CPUDispatcher)}
load_step_kernels()
for method in ("paper", "plume", "enkf"):
    load_step_kernels(fs.build_mapper(method))
before = loaded()
for method in ("paper", "plume", "enkf"):
    for strategy in ("proposed", "gradient", "lawnmower", "random"):
        fs.run_episode(fs.load_scenario("paper"), strategy=strategy, seed=0, steps=60,
                       method=method)
print(sorted(k for k, n in loaded().items() if n != before.get(k)))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def _with_declarations(res, positions, steps):
    import dataclasses

    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    return dataclasses.replace(res, sources_found=pos, source_steps=np.asarray(steps),
                               source_values=np.ones(len(pos)))


def test_a_duplicate_declaration_is_counted_and_does_not_move_another_match():
    # Three sources; a second declaration of the first must not be matched one-to-one to
    # the third source (that reported a declaration 2.3 cells from a source as 56 away).
    res = fs.run_episode(fs.load_scenario("three-sources"), steps=1)
    res = _with_declarations(res, [[26.0, 25.0], [25.0, 27.3], [75.0, 30.5], [90.0, 95.0]],
                             [10, 20, 30, 40])
    np.testing.assert_allclose(res.source_errors[:3], [1.0, 2.3, 0.5])
    s = res.summary()
    assert s["sources_found"] == 4 and len(s["source_errors"]) == 4
    assert (s["true_sources_found"], s["duplicate_declarations"], s["false_declarations"]) == (
        2, 1, 1)


def test_an_emitters_maximum_downwind_is_matched_to_its_wake():
    # An emitter stays put but its plume maximum lies downwind; an initial plume drifts.
    sc = fs.load_scenario("advection").with_overrides({"field.sources": [
        {"position": [25.0, 35.0], "emission": 0.1},
        {"position": [55.0, 70.0]}]})
    res = fs.run_episode(sc, steps=1)
    v = np.array(sc.field.advection)
    downwind = np.array([25.0, 35.0]) + 14.0 * v / np.linalg.norm(v)  # 14 cells downwind
    drifted = np.array([55.0, 70.0]) + v * 300
    res = _with_declarations(res, [downwind, drifted + [1.0, 0.0], [55.0, 70.0]],
                             [300, 300, 300])
    np.testing.assert_allclose(res.source_errors[:2], [0.0, 1.0], atol=1e-9)
    # Where the drifting plume was: 33.5 from it now, 20 from the end of the emitter's wake.
    assert res.source_errors[2] == pytest.approx(20.0)
    s = res.summary()
    assert (s["true_sources_found"], s["duplicate_declarations"], s["false_declarations"]) == (
        2, 0, 1)


def test_emitting_sources_in_a_wind_are_declared_once():
    # An emitter's maximum stays at a fixed point downwind while declared plumes are looked
    # for where the wind has carried them: before the planner took each declared source as
    # its whole trail (from where declared to where drifted), these runs declared the two
    # emitters 4-5 times each.
    sc = fs.load_scenario("advection")
    sc = sc.with_overrides({"run.steps": 600, "field.sources": [
        {"position": list(s.position), "emission": 0.1} for s in sc.field.sources]})
    for seed in range(3):
        s = fs.run_episode(sc, seed=seed, method=FAST_MAPPER).summary()
        assert s["sources_found"] == 2, s["source_positions"]
        assert (s["true_sources_found"], s["duplicate_declarations"]) == (2, 0)
        assert max(s["source_errors"]) <= 1.0  # measured 0.0-0.2 from the emitters' wakes


def test_found_means_within_one_view_scope_width_of_the_formation():
    # The found radius is the scope width 2 x robots.formation_radius: 6 by default.
    for radius, found in ((3.0, 0), (4.0, 1)):
        sc = fs.load_scenario("three-sources").with_overrides(
            {"robots.formation_radius": radius})
        res = _with_declarations(fs.run_episode(sc, steps=1), [[32.0, 25.0]], [5])
        assert res.source_errors[0] == pytest.approx(7.0)
        assert res.summary()["true_sources_found"] == found
        assert res.summary()["false_declarations"] == 1 - found


class _CountingState:
    """A plume state that notes the step of every read of its σ."""

    def __init__(self, inner, reads):
        self.inner, self.reads, self.step = inner, reads, 0

    @property
    def std(self):
        self.reads.append(self.step)
        return self.inner.std

    def __getattr__(self, name):  # mean, unseen_std, unseen_expected, diffusion, ...
        return getattr(self.inner, name)


class _CountingMapper:
    """The plume mapper, its state wrapped in :class:`_CountingState`."""

    name = "plume"

    def __init__(self, inner):
        self.inner, self.reads = inner, []

    def init(self, ctx, rng):
        return _CountingState(self.inner.init(ctx, rng), self.reads)

    def update(self, state, readings, ctx):
        state.inner, state.step = self.inner.update(state.inner, readings, ctx), readings.step
        return state

    def forecast(self, state, ctx):
        state.inner = self.inner.forecast(state.inner, ctx)
        return state


def _plume_scenario(small_scenario, **overrides):
    return small_scenario.with_overrides({"estimation.method": "plume", "run.steps": 25,
                                          "run.record_every": 10, **overrides})


@pytest.mark.slow
def test_the_sigma_is_read_only_at_snapshots_and_at_the_end(small_scenario):
    sc = _plume_scenario(small_scenario)
    mapper = _CountingMapper(sc.estimation.mapper)
    res = fs.run_episode(sc, strategy="proposed", seed=3, mapper=mapper)
    asked = {0, 10, 20, 25}  # the snapshots and the last step
    assert set(mapper.reads) == asked
    assert set(np.flatnonzero(np.isfinite(res.expected_error))) == asked
    assert list(res.snapshot_steps) == [0, 10, 20, 25]
    every = _plume_scenario(small_scenario, **{"run.expected_error_every": 4})
    res4 = fs.run_episode(every, strategy="proposed", seed=3)
    assert set(np.flatnonzero(np.isfinite(res4.expected_error))) == asked | {4, 8, 12, 16, 24}
    # the same values where both computed them, and the same map and path
    np.testing.assert_array_equal(res4.expected_error[sorted(asked)],
                                  res.expected_error[sorted(asked)])
    np.testing.assert_array_equal(res4.robots, res.robots)


@pytest.mark.slow
def test_confidence_stops_at_the_first_step_whose_expected_error_is_below_it(small_scenario):
    every = _plume_scenario(small_scenario, **{"run.expected_error_every": 1,
                                               "run.steps": 60})
    free = fs.run_episode(every, strategy="proposed", seed=1)
    assert np.isfinite(free.expected_error).all()
    threshold = float(np.quantile(free.expected_error, 0.3))  # crossed within the run
    k = int(np.argmax(free.expected_error <= threshold))
    sc = _plume_scenario(small_scenario, **{"planner.confidence": threshold, "run.steps": 60})
    stopped = fs.run_episode(sc, strategy="proposed", seed=1)
    assert stopped.confidence_step == k and stopped.steps == k
    np.testing.assert_array_equal(stopped.expected_error, free.expected_error[: k + 1])


def test_snapshots_are_float32_unless_asked_and_the_final_fields_float64(small_scenario,
                                                                          tmp_path):
    lean = fs.run_episode(small_scenario, seed=2)
    exact = fs.run_episode(small_scenario.with_overrides({"run.precision": "float64"}), seed=2)
    assert lean.truth_snapshots.dtype == lean.estimate_snapshots.dtype == np.float32
    assert exact.truth_snapshots.dtype == np.float64
    # the paper mapper has no σ: no stack at all (not a NaN one), and the readers cope
    assert lean.std_snapshots is None and exact.std_snapshots is None
    assert np.isnan(lean.estimate_std_final).all() and np.isnan(lean.calibration).all()
    assert lean.summary()["final_std_mean"] is None
    # the precision changes only the stacks: the same episode, the same float64 finals
    np.testing.assert_array_equal(lean.mapping_error, exact.mapping_error)
    for name in ("truth_final", "estimate_final"):
        assert getattr(lean, name).dtype == np.float64
        np.testing.assert_array_equal(getattr(lean, name), getattr(exact, name))
    np.testing.assert_array_equal(lean.truth_snapshots, exact.truth_snapshots.astype(np.float32))
    back = fs.EpisodeResult.load(lean.save(tmp_path / "lean.nc"))
    assert back.equals(lean) and back.truth_snapshots.dtype == np.float32
    assert back.std_snapshots is None and back.truth_final.dtype == np.float64
    with pytest.raises(fs.ScenarioError, match=r"^run\.precision = 'float16'"):
        small_scenario.with_overrides({"run.precision": "float16"})


@pytest.mark.slow
def test_a_mapper_with_sigma_keeps_a_float32_sigma_stack_and_a_float64_final(small_scenario,
                                                                             tmp_path):
    res = fs.run_episode(_plume_scenario(small_scenario), seed=0)
    assert res.std_snapshots is not None and res.std_snapshots.dtype == np.float32
    assert res.std_snapshots.shape == res.truth_snapshots.shape
    assert res.estimate_std_final.dtype == np.float64
    np.testing.assert_allclose(res.std_snapshots[-1], res.estimate_std_final, rtol=1e-6)
    assert 0.0 <= res.summary()["final_calibration"] <= 1.0
    back = fs.EpisodeResult.load(res.save(tmp_path / "plume.nc"))
    assert back.equals(res)


def test_a_wrapped_mapper_without_sigma_runs_and_stores_no_sigma(small_scenario):
    # a plugin wrapping `paper` (no σ: NaN) that says so passes the runner's output check
    # (estimation.mapper.check_map_outputs reads σ only from a mapper that has one)
    from fieldseek.estimation.registry import build_mapper

    class Wrapped:
        has_std = False

        def __init__(self):
            self.inner = build_mapper("paper", {})
            self.name = "wrapped-paper"

        def init(self, ctx, rng):
            return self.inner.init(ctx, rng)

        def update(self, state, readings, ctx):
            return self.inner.update(state, readings, ctx)

        def forecast(self, state, ctx):
            return self.inner.forecast(state, ctx)

    res = fs.run_episode(small_scenario.with_overrides({"estimation.method": "paper"}),
                         seed=0, steps=12, mapper=Wrapped())
    plain = fs.run_episode(small_scenario.with_overrides({"estimation.method": "paper"}),
                           seed=0, steps=12)
    assert res.std_snapshots is None
    np.testing.assert_array_equal(res.estimate_final, plain.estimate_final)
