"""The plume mapper knows when its model fails: shape misfit, unseen growth, unseen sources."""

from dataclasses import dataclass, replace

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.mapper import MappingContext
from fieldseek.estimation.plume.fit import Model
from fieldseek.estimation.plume.geometry import model_field
from fieldseek.estimation.plume.mapper import PlumeMapper
from fieldseek.estimation.plume.misfit import growth_doubt, misfit_doubt, source_misfit
from fieldseek.estimation.plume.model import KIND_EMITTER, KIND_PLUME
from fieldseek.estimation.plume.options import GateOptions
from fieldseek.estimation.plume.unseen import unseen_std
from fieldseek.field.grid import Grid

#: The misfit test switched off (the gate as it was before it).
BLIND = GateOptions(misfit_low=1e9, misfit_high=2e9, growth_low=1e9, growth_high=2e9)


@dataclass(frozen=True)
class _Keep(PlumeMapper):
    """The plume mapper that keeps its last state for the test to inspect."""

    box: list = None  # type: ignore[assignment]

    def update(self, state, readings, ctx):
        out = super().update(state, readings, ctx)
        self.box[:] = [out]
        return out


def _streak(tmp_path):
    """A 50² field no Gaussian plume fits: a narrow streak, 12 along and 2.5 across."""
    x, y = np.meshgrid(np.arange(50.0), np.arange(50.0), indexing="ij")
    along = (x - 25.0) * 0.8 + (y - 25.0) * 0.6
    across = -(x - 25.0) * 0.6 + (y - 25.0) * 0.8
    z = 6.0 * np.exp(-0.5 * ((along / 12.0) ** 2 + (across / 2.5) ** 2))
    z[0, :] = z[-1, :] = z[:, 0] = z[:, -1] = 0.0
    path = tmp_path / "streak.npy"
    np.save(path, z)
    return path


def test_a_shape_the_model_cannot_express_is_doubted_and_not_worse_than_the_paper(
        small_scenario, tmp_path):
    sc = small_scenario.with_overrides({"field.initial": str(_streak(tmp_path)),
                                        "field.sources": [{"position": [25.0, 25.0],
                                                           "amplitude": 6.0, "width": 5.0}]})
    worst_blind = 0.0
    for strategy in ("proposed", "gradient"):
        paper = fs.run_episode(sc, strategy=strategy, seed=0).mapping_error[-1]
        box: list = []
        plume = fs.run_episode(sc, strategy=strategy, seed=0,
                               mapper=_Keep(box=box)).mapping_error[-1]
        assert plume <= 1.02 * paper, strategy
        assert box[0].source_doubt.max() > 0.5  # the streak's fit is contradicted
        blind = fs.run_episode(sc, strategy=strategy, seed=0,
                               mapper=PlumeMapper(checks=BLIND)).mapping_error[-1]
        worst_blind = max(worst_blind, blind / paper)
    assert worst_blind > 1.2  # without the test the fit's extrapolation is worse than paper


def test_gaussian_plumes_pass_the_misfit_test(small_scenario):
    box: list = []
    res = fs.run_episode(small_scenario, strategy="proposed", seed=0, mapper=_Keep(box=box))
    state = box[0]
    chi2, count = source_misfit(state, 3.0, small_scenario.robots.noise_std)
    assert state.model.count == 2 and np.all(count >= 20)
    assert np.all(chi2 < 1.5)  # ≈ 1: the readings are as close as their noise
    assert not misfit_doubt(GateOptions(), state, small_scenario.robots.noise_std).any()
    assert res.normalized_error[-1] < 0.02


def _state(grid, model, t):
    ctx = MappingContext(grid=grid, boundary="dirichlet", scheme="auto", dt=1.0,
                         diffusion=model.theta, advection=model.v.copy(), noise_std=0.05,
                         steps=200)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    state.model, state.t = model, t
    state.trusted = np.ones(model.count, dtype=bool)
    return mapper, state, ctx


def test_an_emitter_whose_growth_no_reading_saw_is_doubted():
    grid = Grid(40, 40, 1.0)
    src = np.array([[20.0, 20.0, np.log(4.0), 1.0, 0.1]])
    model = Model(src, np.array([KIND_EMITTER]), 0.1, np.zeros(2))
    _, state, _ = _state(grid, model, 100.0)
    near = np.array([[21.0, 20.0], [20.0, 22.0]])
    state.record(near, 10.0, np.ones(2), np.zeros(2))
    # Mass gained since t = 10: R (100 - 10) / (A + 10 R) = 9 / 2, far beyond growth_high.
    assert growth_doubt(GateOptions(), state)[0] == 1.0
    state.model.src[0, 4] = 1e-3  # a release too small to matter: 0.09 / 1.01
    assert growth_doubt(GateOptions(), state)[0] == 0.0
    state.record(near, 100.0, np.ones(2), np.zeros(2))  # seen now
    state.model.src[0, 4] = 0.1
    assert growth_doubt(GateOptions(), state)[0] == 0.0
    state.model.kinds[0] = KIND_PLUME  # a plume does not grow
    assert growth_doubt(GateOptions(), state)[0] == 0.0


def test_the_sigma_of_an_unseen_source_covers_what_no_reading_ruled_out_and_shrinks():
    grid = Grid(60, 60, 1.0)
    model = Model(np.array([[10.0, 30.0, np.log(5.0), 10.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.zeros(2))
    mapper, state, ctx = _state(grid, model, 0.0)
    state.mean[:] = 0.0
    state.mean[10, 30] = 10.0  # the map's peak: the scale of a hidden plume
    lane = np.stack([np.full(60, 5.0), np.arange(60.0)], axis=1)
    state.record(lane, 0.0, np.zeros(60), np.zeros(60))
    sd, mean = unseen_std(mapper, state, ctx)
    # The expected hidden concentration lives where σ does, and deep inside the open region
    # it is λ a 2π s² (Campbell), well below √(2/π) σ = √(2/π) a √(λ π s²) for λ π s² < 1.
    assert np.all((mean > 0.0) == (sd > 0.0)) and np.all(mean >= 0.0)
    assert mean[55, 30] < np.sqrt(2.0 / np.pi) * sd[55, 30]
    # Detection range of a peak-10 width-5 plume at 3 σ of 0.05: 5 √(2 ln 66.7) = 14.5.
    assert sd[55, 30] > 10.0 * ctx.noise_std  # far from the lane: a plume may hide there
    assert np.all(sd[:8, :] == 0.0)  # beside the lane: ruled out
    assert np.all(np.isfinite(sd)) and sd.shape == grid.shape
    for x in (20.0, 35.0, 50.0):  # the team sweeps on
        state.record(np.stack([np.full(60, x), np.arange(60.0)], axis=1), 0.0,
                             np.zeros(60), np.zeros(60))
        smaller, mean = unseen_std(mapper, state, ctx)
        assert np.all(smaller <= sd + 1e-12)
        sd = smaller
    assert not sd.any() and not mean.any()  # every node ruled out


@pytest.mark.parametrize("strategy", ["lawnmower", "gradient"])
def test_a_path_that_misses_a_plume_gets_an_honest_sigma(small_scenario, strategy):
    # The lawn-mower's first lanes and the climb to the first source never reach the
    # (38, 36) plume in 80 steps; the σ of a source not yet found covers it.
    sc = small_scenario
    with_prior = fs.run_episode(sc, strategy=strategy, seed=0, mapper=PlumeMapper())
    without = fs.run_episode(sc, strategy=strategy, seed=0, mapper=PlumeMapper(
        checks=replace(GateOptions(), unseen_floor=1e9)))
    assert with_prior.calibration[-1] > without.calibration[-1] + 0.1
    assert with_prior.calibration[-1] >= 0.85


def test_mass_the_model_does_not_explain_hands_the_map_to_the_paper():
    from fieldseek.estimation.plume.gate import stale_weight

    grid = Grid(40, 40, 1.0)
    model = Model(np.array([[20.0, 20.0, np.log(4.0), 5.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.zeros(2))
    mapper, state, ctx = _state(grid, model, 10.0)
    h = ctx.dt / state.stepper.substeps
    state.model_map[:] = model_field(model, ctx, state.t, state.quad, h)
    assert not stale_weight(mapper, state, ctx, state.quad, h).any()  # M = F: trusted
    state.model_map[30:36, 30:36] += 2.0  # a history the fit no longer stands behind
    g = stale_weight(mapper, state, ctx, state.quad, h)
    assert np.all(g[30:36, 30:36] == 1.0) and g[20, 20] == 0.0
    windy = Model(model.src.copy(), model.kinds.copy(), 0.1, np.array([0.1, 0.0]))
    _, state_w, ctx_w = _state(grid, windy, 10.0)
    state_w.model_map[30:36, 30:36] = 2.0  # with wind M − F is the walls' effect: not judged
    assert not stale_weight(mapper, state_w, ctx_w, state_w.quad, h).any()
