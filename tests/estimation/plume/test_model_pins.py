"""Values of the plume mapper's model paths, pinned against references at the settings that
exercise them: several PDE substeps, wind in every direction, a blend weight strictly between
0 and 1 (issue 26). The fit's own trajectory is not pinned here, only what the model and the
state must satisfy whatever the fit does."""

from dataclasses import dataclass, fields, replace

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.plume.fit import OFFSET_ROWS, Model
from fieldseek.estimation.plume.gate import mix, std_field
from fieldseek.estimation.plume.geometry import geometry, model_field
from fieldseek.estimation.plume.mapper import PlumeMapper
from fieldseek.estimation.plume.model import KIND_EMITTER, KIND_PLUME, predict_kernel
from fieldseek.estimation.plume.unseen import unseen_std
from fieldseek.field.grid import Grid


def _ctx(grid, boundary="dirichlet", dt=2.0, theta=0.5):
    # dt = 2, θ = 0.5 on a unit grid: the explicit stepper takes several substeps a step.
    return MappingContext(grid=grid, boundary=boundary, scheme="auto", dt=dt,
                          diffusion=theta, advection=np.zeros(2), noise_std=0.05, steps=40)


def _carried_error(state, ctx, steps, boundary):
    h = ctx.dt / state.stepper.substeps
    model = model_field(state.model, ctx, state.t, state.quad, h)
    if boundary == "dirichlet":
        model[0, :] = model[-1, :] = model[:, 0] = model[:, -1] = 0.0
    return np.abs(state.model_map - model).sum() / np.abs(model).sum()


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann", "outflow"])
@pytest.mark.parametrize("centre", [(17.0, 22.0), (3.0, 20.0)])  # mid-domain, beside a wall
def test_an_emitters_release_over_several_substeps_keeps_the_carried_map_the_models(boundary,
                                                                                   centre):
    # The release R h is added after each of the stepper's substeps (h = dt / substeps); the
    # model's emitter integrates its puffs with the same h. A release of R dt per substep (or
    # R h once per step) leaves the carried map several times (or 1/substeps of) the model's.
    # Each wall kind, beside a wall too: a windless outflow wall is the zero-flux one, its
    # mirror half a cell out (on the wall node the carried map was 1.6 % off in 20 steps).
    grid = Grid(40, 40, 1.0)
    ctx = _ctx(grid, boundary)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    assert state.stepper.substeps >= 3  # the setting this test is about
    before = state.model.copy()
    state.model = Model(np.array([[*centre, np.log(3.0), 1.0, 0.4]]),
                        np.array([KIND_EMITTER]), ctx.diffusion, np.zeros(2))
    mapper._inject(state, before, ctx, state.quad, ctx.dt / state.stepper.substeps)
    steps = 20
    for _ in range(steps):
        state = mapper.forecast(state, ctx)
    assert state.t == pytest.approx(steps * ctx.dt)
    # the stepper's own error against the analytic model is ~0.1 % (see test_mapper)
    assert _carried_error(state, ctx, steps, boundary) < 5e-3


def test_the_mappers_own_step_uses_the_substep_of_its_stepper():
    # Through update(): the mapper computes h itself. Readings of a known emitter, the model
    # started at it: whatever the fit then does, the carried map must stay the model's.
    grid = Grid(40, 40, 1.0)
    ctx = _ctx(grid)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    true = np.array([[20.0, 19.0, np.log(3.0), 1.0, 0.4]])
    kinds = np.array([KIND_EMITTER])
    before = state.model.copy()
    state.model = Model(true.copy(), kinds.copy(), ctx.diffusion, np.zeros(2))
    h = ctx.dt / state.stepper.substeps
    mapper._inject(state, before, ctx, state.quad, h)
    geom = geometry(ctx, state.model, h)
    rng = np.random.default_rng(1)
    ring = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 8,
                                                                  endpoint=False)])
    for k in range(12):
        pts = np.array([20.0, 19.0]) + (3.0 + 0.5 * (k % 4)) * ring
        out = np.empty(len(pts))
        predict_kernel(true, kinds, np.array([ctx.diffusion, 0.0, 0.0]), pts[:, 0].copy(),
                       pts[:, 1].copy(), np.full(len(pts), k * ctx.dt), geom, *state.quad,
                       out, np.empty((0, 0)), False)
        readings = Readings(step=k, positions=pts, values=out + 0.05 * rng.standard_normal(8),
                            noise_std=0.05, centre=np.array([20.0, 19.0]),
                            filter_mean=np.zeros(6))
        state = mapper.update(state, readings, ctx)
        state = mapper.forecast(state, ctx)
    assert (state.model.kinds == KIND_EMITTER).any()
    assert _carried_error(state, ctx, 12, "dirichlet") < 1e-2


@pytest.mark.parametrize("wind", [(0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5)])
def test_a_reading_rules_out_hidden_sources_where_it_would_see_them_now(wind):
    # A reading at r taken at t_i rules out hidden plumes that drift with v: at time t the
    # ruled-out disc is centred at r + v (t − t_i), not r − v (t − t_i).
    grid = Grid(60, 60, 1.0)
    v = np.asarray(wind)
    ctx = replace(_ctx(grid, dt=1.0, theta=0.05), advection=v)
    mapper = PlumeMapper()
    state = mapper.init(ctx, np.random.default_rng(0))
    state.model = Model(np.zeros((0, 5)), np.zeros(0, dtype=np.int64), ctx.diffusion, v.copy())
    state.trusted = np.zeros(0, dtype=bool)
    state.mean[:] = 0.0
    state.mean[30, 30] = 5.0  # the map's peak sets the hidden plume's scale (a = 5)
    here = np.array([[30.0, 30.0]])
    state.history.append(here, 0.0, np.array([0.0]), np.zeros((OFFSET_ROWS, 1)))
    state.t = 30.0
    std, _ = unseen_std(mapper, state, ctx)
    ahead = np.rint((here[0] + v * state.t) / grid.spacing).astype(int)
    behind = np.rint((here[0] - v * state.t) / grid.spacing).astype(int)
    deep = std.max()
    assert deep > 0.0
    assert std[ahead[0], ahead[1]] < 0.05 * deep  # ruled out where it would be seen now
    assert std[behind[0], behind[1]] > 0.9 * deep  # 30 units behind: still open


def test_the_blend_weighs_the_models_variance_by_one_minus_g_squared():
    # σ² = (1 − g)² σ_model² + (g (M − paper))² + σ_unseen² (a convex mix of the model map M
    # and the paper's map P with weight g): checked at g = 0 and at g = 0.3 everywhere.
    grid = Grid(40, 40, 1.0)
    ctx = _ctx(grid, dt=1.0, theta=0.1)
    mapper = PlumeMapper(discrepancy=0.1)
    state = mapper.init(ctx, np.random.default_rng(0))
    before = state.model.copy()
    state.model = Model(np.array([[20.0, 20.0, np.log(3.0), 4.0, 0.0]]),
                        np.array([KIND_PLUME]), ctx.diffusion, np.zeros(2))
    mapper._inject(state, before, ctx, state.quad, 1.0)
    state.trusted = np.ones(1, dtype=bool)
    state.source_doubt = np.zeros(1)
    state.paper.mean[:] = 0.5 * state.model_map + 0.2
    state.doubt[:] = 0.0
    mix(state)  # the map's peak sets the scale of a hidden source (no reading: open everywhere)
    state._std = None
    s0 = std_field(mapper, state, ctx).copy()
    unseen = state.unseen.copy()
    assert unseen.min() > 0.1  # the unseen share enters squared, beside the model's
    g = 0.3
    state.doubt[:] = g
    s1 = std_field(mapper, state, ctx)
    assert np.array_equal(state.unseen, unseen)  # the same unseen share in both
    model_var = s0 ** 2 - unseen ** 2
    assert model_var.max() > 1e-4  # a model variance for the weight to act on
    expect = (1 - g) ** 2 * model_var + (g * (state.model_map - state.paper.mean)) ** 2 \
        + unseen ** 2
    np.testing.assert_allclose(s1 ** 2, expect, rtol=1e-9, atol=1e-12)


@dataclass(frozen=True)
class _Counting(PlumeMapper):
    """The plume mapper recording (its step, source count) after each update."""

    counts: list = None  # type: ignore[assignment]

    def update(self, state, readings, ctx):
        step = state.step
        out = super().update(state, readings, ctx)
        self.counts.append((step, out.model.count))
        return out


@pytest.mark.slow
@pytest.mark.parametrize("every", [3, 4])
def test_the_structure_changes_only_on_the_steps_of_search_every(small_scenario, every):
    # A non-default option the factory reads must reach the step: a source is added (or
    # dropped) only on a step that is a multiple of search_every (default 5).
    sc = small_scenario.with_overrides({"estimation.method": "plume",
                                        "estimation.plume.search_every": every,
                                        "run.steps": 60})
    built = sc.estimation.mapper
    assert built.search_every == every
    counts: list = []
    fs.run_episode(sc, strategy="proposed", seed=0,
                   mapper=_Counting(**{f.name: getattr(built, f.name)
                                       for f in fields(PlumeMapper) if f.init},
                                    counts=counts))
    changes = [step for (step, n), (_, before) in zip(counts[1:], counts, strict=False)
               if n != before]
    assert counts[0][1] <= 1 and changes  # sources are found on the way
    assert all(step % every == 0 for step in changes), changes
