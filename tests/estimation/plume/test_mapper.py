"""The plume mapper: its forward model against the project's stepper, the fit, the structural
search, identification of θ and v, the never-worse gate and the uncertainty."""

from dataclasses import dataclass, replace

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.plume.fit import Bounds, History, Model, lm_fit
from fieldseek.estimation.plume.geometry import model_field
from fieldseek.estimation.plume.mapper import PlumeMapper
from fieldseek.estimation.plume.model import (
    KIND_EMITTER,
    KIND_PLUME,
    field_kernel,
    mirrors,
    predict_kernel,
    quadrature,
)
from fieldseek.estimation.plume.options import GateOptions
from fieldseek.estimation.plume.search import propose_wind
from fieldseek.field.grid import Grid, sample_bilinear
from fieldseek.field.pde import make_stepper
from fieldseek.field.sources import emission_field, gaussian_sources
from fieldseek.planning.base import Command

QUAD = quadrature(12)


def _geom(grid, boundary, v, h, images=True):
    sign = -1.0 if boundary == "dirichlet" else 1.0
    ims = [sign if (images and v[a] == 0.0) else 0.0 for a in range(2)]
    return np.array([grid.spacing, grid.nx, grid.ny, *ims,
                     *mirrors(grid.extent, grid.spacing, boundary), h])


def _truth(grid, src, kind, theta, v, dt, boundary, steps):
    """The project's stepper run from the source's initial plume with its release."""
    pos = src[None, :2]
    w = np.exp(src[2])
    release = emission_field(grid, pos, [src[4]], [w]) if kind == KIND_EMITTER else None
    stepper = make_stepper(grid, theta, v, dt, boundary, "auto", release)
    z = gaussian_sources(grid, pos, [src[3]], [w])
    if boundary == "dirichlet":
        z[0, :] = z[-1, :] = z[:, 0] = z[:, -1] = 0.0
    return stepper.advance(z, steps), dt / stepper.substeps


def _model_field(grid, src, kind, theta, v, t, geom):
    out = np.zeros(grid.shape)
    field_kernel(src[None], np.array([kind]), np.array([theta, *v]), t, geom, *QUAD,
                 np.ones(1, dtype=bool), 1.0, out)
    return out


@pytest.mark.parametrize(("boundary", "v", "kind", "dt", "theta", "tol"), [
    ("dirichlet", (0.0, 0.0), KIND_PLUME, 1.0, 0.1, 2e-3),     # images, exact but for the tail
    ("neumann", (0.0, 0.0), KIND_PLUME, 1.0, 0.1, 2e-3),       # mirrored half a cell out
    ("dirichlet", (0.0, 0.0), KIND_EMITTER, 1.0, 0.1, 2e-3),   # release: quadrature + end terms
    ("dirichlet", (0.0, 0.0), KIND_EMITTER, 2.0, 0.5, 2e-3),   # substeps (h = dt / 5)
    ("dirichlet", (0.1, 0.05), KIND_PLUME, 1.0, 0.1, 3e-3),    # wind, far from the walls
    ("dirichlet", (0.1, 0.05), KIND_EMITTER, 1.0, 0.1, 2e-3),
])
def test_forward_model_matches_the_projects_stepper(boundary, v, kind, dt, theta, tol):
    # With wind there are no images: that plume starts and stays far from the walls, and is
    # wide enough (w = 8) for Lax–Wendroff's dispersion (~0.6 % at w = 4) to be small.
    windy = v != (0.0, 0.0)
    grid = Grid(110, 110, 1.0) if windy else Grid(90, 90, 1.0)
    pos, width = ((42.0, 45.0), 8.0) if windy else ((22.0, 27.0), 4.0)
    src = np.array([*pos, np.log(width), 5.0, 0.2 if kind == KIND_EMITTER else 0.0])
    steps = 150 if dt == 1.0 else 60
    truth, h = _truth(grid, src, kind, theta, v, dt, boundary, steps)
    geom = _geom(grid, boundary, v, h)
    model = _model_field(grid, src, kind, theta, v, steps * dt, geom)
    if boundary == "dirichlet":
        model[0, :] = model[-1, :] = model[:, 0] = model[:, -1] = 0.0
    assert np.abs(model - truth).sum() / np.abs(truth).sum() < tol
    # A reading is the bilinear interpolation of the node field: predicted exactly.
    pts = np.random.default_rng(0).uniform(5.0, 85.0, size=(64, 2))
    out = np.empty(64)
    predict_kernel(src[None], np.array([kind]), np.array([theta, *v]), pts[:, 0].copy(),
                   pts[:, 1].copy(), np.full(64, steps * dt), geom, *QUAD, out,
                   np.empty((0, 0)), False)
    np.testing.assert_allclose(out, sample_bilinear(model, grid, pts), atol=1e-4)


def test_without_images_the_walls_are_missing_and_the_wall_mirror_matters():
    # The image terms are what makes the Dirichlet case agree (the test above would fail
    # without them), and a Neumann wall mirrors half a cell outside its node.
    # The plume starts 4 widths from two walls (its initial tail beyond them is negligible)
    # and spreads into them.
    grid = Grid(60, 50, 1.0)
    src = np.array([12.0, 12.0, np.log(3.0), 5.0, 0.0])
    truth, h = _truth(grid, src, KIND_PLUME, 0.1, (0.0, 0.0), 1.0, "neumann", 200)
    good = _model_field(grid, src, KIND_PLUME, 0.1, (0.0, 0.0), 200.0,
                        _geom(grid, "neumann", (0.0, 0.0), h))
    bare = _model_field(grid, src, KIND_PLUME, 0.1, (0.0, 0.0), 200.0,
                        _geom(grid, "neumann", (0.0, 0.0), h, images=False))
    wrong = _geom(grid, "neumann", (0.0, 0.0), h)
    wrong[5:9] = mirrors(grid.extent, grid.spacing, "dirichlet")  # mirror on the wall node
    shifted = _model_field(grid, src, KIND_PLUME, 0.1, (0.0, 0.0), 200.0, wrong)
    err = [np.abs(f - truth).sum() / np.abs(truth).sum() for f in (good, bare, shifted)]
    assert err[0] < 2e-3 and err[1] > 10 * err[0] and err[2] > 3 * err[0]


def test_jacobian_matches_finite_differences():
    grid = Grid(50, 50, 1.0)
    src = np.array([[20.0, 22.0, np.log(5.0), 6.0, 0.0], [31.0, 25.0, np.log(5.0), 2.0, 0.1]])
    kinds = np.array([KIND_PLUME, KIND_EMITTER])
    glob = np.array([0.1, 0.05, -0.03])
    geom = _geom(grid, "dirichlet", glob[1:], 1.0, images=False)
    rng = np.random.default_rng(1)
    # Every reading within the terms' cutoff radius (5 σ): the skipped terms are not smooth.
    pts = rng.uniform([18.0, 18.0], [34.0, 30.0], size=(40, 2))
    ts = rng.uniform(0.0, 100.0, size=40)
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    out, jac = np.empty(40), np.empty((40, 13))
    predict_kernel(src, kinds, glob, x, y, ts, geom, *QUAD, out, jac, True)
    eps = 1e-6
    for col in range(13):
        s2, g2 = src.copy(), glob.copy()
        if col < 10:
            s2.flat[col] += eps
        elif col == 10:
            g2[0] *= np.exp(eps)  # the column is d/d log θ
        else:
            g2[col - 10] += eps
        o2 = np.empty(40)
        predict_kernel(s2, kinds, g2, x, y, ts, geom, *QUAD, o2, np.empty((0, 0)), False)
        np.testing.assert_allclose((o2 - out) / eps, jac[:, col], rtol=1e-3, atol=1e-5)


def _synthetic(model, grid, n_steps, rng, noise=0.05, path=None, clock=float):
    """Readings of ``model`` along a path (4 robots per step, at time ``clock(k)``)."""
    hist = History.allocate(8)
    geom = _geom(grid, "dirichlet", model.v, 1.0, images=False)
    for k in range(n_steps):
        centre = path(k)
        pts = centre + np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]])
        out = np.empty(4)
        predict_kernel(model.src, model.kinds, model.glob(), pts[:, 0].copy(),
                       pts[:, 1].copy(), np.full(4, clock(k)), geom, *QUAD, out,
                       np.empty((0, 0)), False)
        hist.append(pts, clock(k), out + noise * rng.standard_normal(4), np.zeros(4))
    return hist, geom


def _bounds(grid):
    return Bounds(np.zeros(2), np.array(grid.extent), (np.log(0.5), np.log(30.0)),
                  (np.log(0.005), np.log(2.0)), 1.0)


def _circle(centre, radius, period):
    return lambda k: np.asarray(centre) + radius * np.array(
        [np.cos(2 * np.pi * k / period), np.sin(2 * np.pi * k / period)])


def test_known_plume_parameters_are_recovered_and_the_history_grows_by_doubling():
    grid = Grid(60, 60, 1.0)
    truth = Model(np.array([[28.0, 31.0, np.log(6.0), 8.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.array([0.05, 0.02]))
    rng = np.random.default_rng(2)
    hist, geom = _synthetic(truth, grid, 150, rng, path=_circle([30.0, 32.0], 6.0, 50))
    assert hist.n == 600 and hist.data.shape[1] >= 600  # grown from a capacity of 8
    start = Model(np.array([[25.0, 35.0, np.log(4.0), 4.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.array([0.05, 0.02]))
    fit = lm_fit(start, hist, 0.05, (), _bounds(grid), geom, QUAD, 30)
    np.testing.assert_allclose(start.src[0, :2], [28.0, 31.0], atol=0.1)
    np.testing.assert_allclose(np.exp(start.src[0, 2]), 6.0, rtol=0.02)
    np.testing.assert_allclose(start.src[0, 3], 8.0, rtol=0.02)
    assert fit.chi2 / fit.n < 1.3


def test_theta_and_wind_are_identified_from_a_wrong_prior():
    grid = Grid(80, 80, 1.0)
    truth = Model(np.array([[25.0, 30.0, np.log(6.0), 8.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.array([0.1, 0.05]))
    rng = np.random.default_rng(3)
    # The robots circle the drifting plume's centre.
    hist, geom = _synthetic(truth, grid, 200, rng,
                            path=lambda k: np.array([25.0 + 0.1 * k, 30.0 + 0.05 * k])
                            + _circle([0.0, 0.0], 5.0, 40)(k))
    start = Model(np.array([[27.0, 31.0, np.log(5.0), 6.0, 0.0]]), np.array([KIND_PLUME]),
                  0.05, np.zeros(2))
    lm_fit(start, hist, 0.05, ("diffusion", "advection"), _bounds(grid), geom, QUAD, 40)
    assert abs(start.theta / 0.1 - 1.0) < 0.1
    np.testing.assert_allclose(start.v, [0.1, 0.05], atol=0.01)


def test_the_wind_restart_finds_the_drift_the_local_fit_misses():
    # The plume was seen in two windows 120 steps apart: started from v = 0 the fit explains
    # both windows with a fat, static plume; the drift of the fitted centre over the first
    # window gives the wind, and the restart from it fits the data to the noise.
    grid = Grid(90, 90, 1.0)
    truth = Model(np.array([[20.0, 25.0, np.log(5.0), 8.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.array([0.15, 0.1]))
    rng = np.random.default_rng(4)
    follow = _circle([0.0, 0.0], 4.0, 25)

    def clock(k):
        return float(k if k < 60 else k + 120)

    def path(k):
        t = clock(k)
        return np.array([20.0 + 0.15 * t, 25.0 + 0.1 * t]) + follow(k)

    hist, geom = _synthetic(truth, grid, 120, rng, path=path, clock=clock)
    local = Model(np.array([[45.0, 40.0, np.log(5.0), 5.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.zeros(2))
    fit_local = lm_fit(local, hist, 0.05, ("advection",), _bounds(grid), geom, QUAD, 40)
    assert fit_local.chi2 / fit_local.n > 5.0  # stuck in the wrong mode

    mapper = PlumeMapper()
    state = _state_with(local, hist, grid)
    # The track of the brightest source's centre: a source fitted to the first window
    # alone moves with the plume.
    for k in range(0, 60, 5):
        state.track[state.track_n] = (k, 20.0 + 0.15 * k, 25.0 + 0.1 * k)
        state.track_n += 1
    state.t = 59.0
    trial = propose_wind(mapper, state, None, _ctx(grid))
    fit = lm_fit(trial, hist, 0.05, ("advection",), _bounds(grid), geom, QUAD, 40)
    assert fit.chi2 / fit.n < 1.5
    np.testing.assert_allclose(trial.v, [0.15, 0.1], atol=0.01)


def _state_with(model, hist, grid):
    from fieldseek.estimation.plume.mapper import PlumeMapState

    shape = grid.shape
    state = PlumeMapState.__new__(PlumeMapState)
    state.model, state.history = model, hist
    state.track, state.track_n, state.t = np.zeros((200, 3)), 0, 0.0
    state.mean = np.zeros(shape)
    return state


def _one_source(small, **extra):
    return small.with_overrides({"field.sources": [
        {"position": [15.0, 18.0], "amplitude": 10.0, "width": 5.0, **extra}]})


@dataclass(frozen=True)
class _Keep(PlumeMapper):
    """The plume mapper that keeps its last state for the test to inspect."""

    box: list = None  # type: ignore[assignment]

    def update(self, state, readings, ctx):
        out = super().update(state, readings, ctx)
        self.box[:] = [out]
        return out


def test_the_information_criterion_chooses_one_or_two_sources(small_scenario):
    for sc, count in ((_one_source(small_scenario), 1), (small_scenario, 2)):
        box: list = []
        res = fs.run_episode(sc, strategy="proposed", seed=0, mapper=_Keep(box=box))
        assert box[0].model.count == count
        assert res.normalized_error[-1] < 0.02
        assert len(res.source_estimates) == count


@pytest.mark.parametrize("strategy", ["proposed", "informative"])
def test_two_plumes_two_widths_apart_are_told_apart(small_scenario, strategy):
    # Met first as one, the pair is fitted as one wide plume whose misfit inflates the fit's
    # noise scale; the add move must be triggered at the readings' own noise (at the fit's
    # scale no residual stood out: error ~0.4 for the whole run, no source trusted).
    sc = small_scenario.with_overrides({"run.steps": 120, "field.sources": [
        {"position": [18.0, 24.0], "amplitude": 5.5, "width": 5.0},
        {"position": [28.0, 26.0], "amplitude": 9.6, "width": 5.0}]})
    box: list = []
    res = fs.run_episode(sc, strategy=strategy, seed=0, mapper=_Keep(box=box))
    assert box[0].model.count == 2
    assert len(res.source_estimates) == 2
    assert res.normalized_error[-1] < 0.02


def test_an_emitter_in_wind_is_reported_where_it_emits(small_scenario):
    sc = _one_source(small_scenario, emission=0.1).with_overrides(
        {"field.sources": [{"position": [15.0, 18.0], "amplitude": 0.0, "width": 4.0,
                            "emission": 0.1}], "field.advection": [0.1, 0.05]})
    box: list = []
    res = fs.run_episode(sc, strategy="proposed", seed=1, mapper=_Keep(box=box))
    assert (box[0].model.kinds == KIND_EMITTER).any()
    np.testing.assert_allclose(res.source_estimates[0], [15.0, 18.0], atol=1.0)
    assert res.normalized_error[-1] < 0.02


@dataclass(frozen=True)
class _Line:
    """Drives the formation along a straight line (it sees what lies beside it)."""

    velocity: tuple
    name: str = "line"

    def init(self, ctx, rng):
        return None

    def step(self, state, obs, ctx, rng):
        return None, Command(np.asarray(self.velocity, dtype=np.float64), "line")


def test_a_plume_seen_only_by_its_tail_is_gated_and_not_worse_than_the_paper(small_scenario):
    # The robots pass 2.5 widths beside the plume, never near its centre, with noisy
    # readings; an eager search (adds at 1 σ) fits a plume to the tail. Its mass is poorly
    # determined: the gate doubts it and the map leans on the paper's there.
    sc = _one_source(small_scenario).with_overrides(
        {"robots.start": [12.0, 30.5], "robots.noise_std": 0.5, "field.sources": [
            {"position": [20.0, 18.0], "amplitude": 10.0, "width": 5.0}]})
    line = _Line((0.3, 0.0))
    paper = fs.run_episode(sc, seed=0, planner=line).normalized_error[-1]
    box: list = []
    gated = fs.run_episode(sc, seed=0, planner=line,
                           mapper=_Keep(box=box, add_threshold=1.0)).normalized_error[-1]
    assert box[0].model.count == 1 and box[0].source_doubt[0] > 0.5
    blind = _Keep(box=[], add_threshold=1.0, gate_low=1e9, gate_high=2e9, gate_seen=1e9)
    ungated = fs.run_episode(sc, seed=0, planner=line, mapper=blind).normalized_error[-1]
    assert gated <= 1.02 * paper and gated < ungated


def test_uncertainty_follows_the_error_into_the_far_field(small_scenario):
    res = fs.run_episode(small_scenario, strategy="proposed", seed=3, mapper=PlumeMapper())
    err = np.abs(res.truth_final - res.estimate_final)
    sd = res.estimate_std_final
    assert np.mean(err <= 2.0 * sd) >= 0.85
    assert res.summary()["final_calibration_all"] == pytest.approx(np.mean(err <= 2.0 * sd))
    # Not a blanket value: in the far field the model's own σ (without the σ of a source
    # not yet found, which covers the corners no reading came near) is as small as the
    # error there.
    res = fs.run_episode(small_scenario, strategy="proposed", seed=3, mapper=PlumeMapper(
        checks=GateOptions(unseen_floor=1e9)))
    err = np.abs(res.truth_final - res.estimate_final)
    sd = res.estimate_std_final
    z = np.abs(res.truth_final)
    far = (z < 1e-4 * z.max()) & (z > 0.0)
    near = z > 0.1 * z.max()
    assert np.median(sd[far]) < 1e-3 * np.median(sd[near])
    assert np.median(sd[far]) < 30.0 * np.median(err[far])


@pytest.mark.slow
def test_uncertainty_is_calibrated_on_the_paper_scenario():
    sc = fs.load_scenario("paper")
    inside = []
    for seed in (0, 1):
        res = fs.run_episode(sc, strategy="proposed", seed=seed, mapper=PlumeMapper())
        err = np.abs(res.truth_final - res.estimate_final)
        inside.append(np.mean(err <= 2.0 * res.estimate_std_final))
        assert res.normalized_error[-1] < 0.01
    assert 0.85 <= np.mean(inside) <= 0.99


def _ctx(grid):
    return MappingContext(grid=grid, boundary="dirichlet", scheme="auto", dt=1.0,
                          diffusion=0.1, advection=np.zeros(2), noise_std=0.05, steps=10)


def test_nan_readings_are_skipped_and_the_map_stays_finite():
    grid = Grid(30, 30, 1.0)
    ctx = _ctx(grid)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    pts = np.array([[10.0, 10.0], [12.0, 10.0], [11.0, 12.0]])
    for k in range(6):
        vals = np.array([np.nan, 1.0, 1.1]) if k % 2 else np.full(3, np.nan)
        r = Readings(step=k, positions=pts, values=vals, noise_std=0.05,
                     centre=pts.mean(axis=0), filter_mean=np.zeros(6))
        state = mapper.forecast(mapper.update(state, r, ctx), ctx)
        assert np.all(np.isfinite(state.mean)) and np.all(np.isfinite(state.std))
    assert state.history.n == 6  # three steps of two valid readings


def test_dropout_failure_and_footprint_episodes_beat_the_paper(small_scenario):
    for over in ({"robots.dropout": 0.3}, {"robots.failure_step": 20, "robots.count": 5},
                 {"robots.sensing": "footprint", "robots.footprint_half_width": 1.5},
                 {"domain.boundary": "neumann"}):
        sc = small_scenario.with_overrides(over)
        paper = fs.run_episode(sc, strategy="proposed", seed=1)
        plume = fs.run_episode(sc, strategy="proposed", seed=1, mapper=PlumeMapper())
        assert plume.normalized_error[-1] < 0.25 * paper.normalized_error[-1], over


def test_the_scenario_key_selects_the_mapper_and_options_are_read(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "plume",
                                        "estimation.plume.fill": "interpolate",
                                        "estimation.plume.max_sources": 2,
                                        "estimation.plume.add_iterations": 7})
    mapper = sc.estimation.mapper
    assert mapper.fill == "interpolate" and mapper.max_sources == 2
    assert mapper.add_iterations == 7 and fs.build_mapper("plume").add_iterations == 3
    res = fs.run_episode(sc, seed=0, steps=5)
    assert res.estimation_method == "plume"


@pytest.mark.parametrize(("wind", "fitted"), [
    ((0.0, 0.0), (False, False)),    # calm: the identified wind is exactly zero, walls images
    ((0.1, 0.0), (True, False)),     # wind along x only: v_y is held at zero
    ((-0.05, 0.04), (True, True)),   # both components needed
])
def test_the_search_chooses_which_wind_components_the_data_need(small_scenario, wind, fitted):
    sc = small_scenario.with_overrides({
        "estimation.method": "plume", "field.advection": list(wind),
        "estimation.identify": ["diffusion", "advection"],
        "estimation.prior_diffusion": 0.05, "estimation.prior_advection": [0.0, 0.0]})
    box: list = []
    fs.run_episode(sc, strategy="proposed", seed=0, mapper=_Keep(box=box))
    model = box[0].model
    assert tuple(model.wind_free) == fitted
    # A held component is exactly zero; a fitted one is within the 0.02.
    np.testing.assert_array_equal(model.v[~model.wind_free], 0.0)
    np.testing.assert_allclose(model.v, wind, atol=0.02)
    assert abs(model.theta / 0.1 - 1.0) < 0.1


def test_the_wind_statistics_say_which_components_the_readings_need():
    # One plume drifting along x only, circled by the robots: the Wald statistic of v_x is
    # huge, that of v_y is of the order of one (a χ²₁ draw); held at zero (the other
    # component fitted), v_x's score statistic is huge and v_y's again of the order of one.
    grid = Grid(80, 80, 1.0)
    truth = Model(np.array([[25.0, 30.0, np.log(6.0), 8.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.array([0.1, 0.0]))
    rng = np.random.default_rng(5)
    hist, geom = _synthetic(truth, grid, 150, rng,
                            path=lambda k: np.array([25.0 + 0.1 * k, 30.0])
                            + _circle([0.0, 0.0], 5.0, 40)(k))
    penalty = np.log(hist.n)
    fitted = truth.copy()
    fit = lm_fit(fitted, hist, 0.05, ("diffusion", "advection"), _bounds(grid), geom, QUAD, 20)
    assert fit.wind_test[0] > 100.0 * penalty and fit.wind_test[1] < penalty
    for axis, big in ((0, True), (1, False)):
        held = truth.copy()
        held.v[axis] = 0.0
        held.wind_free[axis] = False
        fit = lm_fit(held, hist, 0.05, ("diffusion", "advection"), _bounds(grid), geom,
                     QUAD, 20)
        assert held.v[axis] == 0.0  # a held component is not fitted
        assert (fit.wind_test[axis] > 100.0 * penalty) if big else (
            fit.wind_test[axis] < penalty)
    assert np.isnan(lm_fit(truth.copy(), hist, 0.05, ("diffusion",), _bounds(grid), geom,
                           QUAD, 1).wind_test).all()


@pytest.mark.parametrize(("boundary", "centre"), [
    ("dirichlet", (3.0, 20.0)), ("dirichlet", (20.0, 20.0)), ("neumann", (3.0, 20.0))])
def test_the_carried_map_of_an_emitter_stays_the_models_beside_a_wall(boundary, centre):
    # The stepped map and the analytic model it stands for must agree wherever the emitter
    # is: the release is the model's, images of the walls included. Without them an emitter
    # 3 units from a wall left its carried map 25 % (Dirichlet) and 17 % (Neumann) away from
    # the model in 40 steps, L1 (and a drop of that source left the difference in the map).
    grid = Grid(40, 40, 1.0)
    ctx = replace(_ctx(grid), boundary=boundary)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    before = state.model.copy()
    state.model = Model(np.array([[*centre, np.log(4.0), 2.0, 0.5]]), np.array([KIND_EMITTER]),
                        0.1, np.zeros(2))
    h = ctx.dt / state.stepper.substeps
    mapper._inject(state, before, ctx, state.quad, h)
    steps = 40
    for _ in range(steps):
        state = mapper.forecast(state, ctx)
    model = model_field(state.model, ctx, steps * ctx.dt, state.quad, h)
    if boundary == "dirichlet":
        model[0, :] = model[-1, :] = model[:, 0] = model[:, -1] = 0.0
    err = np.abs(state.model_map - model).sum() / np.abs(model).sum()
    assert err < 5e-3  # Dirichlet wall 0.1 %, middle 0.06 %, Neumann wall 0.05 %
