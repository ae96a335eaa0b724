import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import Grid
from fieldseek.planning import analytic_loop as h
from fieldseek.planning.base import DeclaredSource, Observation, PlanningContext, clamp_velocity
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.proposed import GradientPlanner, ProposedPlanner
from fieldseek.planning.seeking import (
    SeekParams,
    SeekState,
    gradient_significance,
    local_maximum,
    points_at_declared,
    seek_step,
)
from fieldseek.planning.visited import VisitedMap

GRID = Grid(50, 40, 1.0)
CTX = PlanningContext(GRID, 1.5, 0.5, 3.0, np.array([5.0, 5.0]), 6.0, None)
vec = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)).map(np.array)
inside = st.tuples(st.floats(3.0, 46.0), st.floats(3.0, 36.0)).map(np.array)


def in_box(p, ctx=CTX, tol=1e-9):
    return bool(ctx.grid.contains(p, ctx.margin - tol))


@settings(max_examples=200, deadline=None)
@given(vec, inside)
def test_clamped_velocity_within_speed_and_margin(v, c):
    out = clamp_velocity(v, c, CTX)
    assert np.linalg.norm(out) <= CTX.speed * (1 + 1e-12)
    assert in_box(c + out * CTX.dt)


@settings(max_examples=200, deadline=None)
@given(vec, inside, st.floats(1e-6, 10.0))
def test_seek_step_velocity_invariants(g, c, noise):
    obs = Observation(0, c, 1.0, g, np.eye(2) * noise**2, VisitedMap(GRID))
    _, v, event, _ = seek_step(SeekState(), obs, (), SeekParams(), CTX)
    assert event == "climb"
    assert np.linalg.norm(v) <= CTX.speed * (1 + 1e-12)
    assert in_box(c + v * CTX.dt)
    snr = np.linalg.norm(g) / noise
    significant = snr >= 3.0 * (1 + 1e-6)
    if significant and in_box(c + CTX.speed * CTX.dt * g / np.linalg.norm(g), tol=-1e-6):
        np.testing.assert_allclose(v, CTX.speed * g / np.linalg.norm(g), rtol=1e-9, atol=1e-12)
    if snr < 3.0 * (1 - 1e-6):
        np.testing.assert_array_equal(v, 0.0)  # no heading yet: hold


def test_gradient_significance():
    assert gradient_significance(np.array([3.0, 4.0]), np.eye(2)) == pytest.approx(5.0)
    assert gradient_significance(np.array([3.0, 0.0]), np.diag([9.0, 1.0])) == pytest.approx(1.0)
    assert gradient_significance(np.array([1e-9, 0.0]), np.zeros((2, 2))) == np.inf
    assert gradient_significance(np.zeros(2), np.zeros((2, 2))) == 0.0


def _state(centres, values):
    return SeekState(np.asarray(centres, float), np.asarray(values, float))


def test_local_maximum_fires_on_dither_not_on_climb():
    p = SeekParams(window=8)
    climb = _state([[k, 0.0] for k in range(9)], np.linspace(1.0, 2.0, 9))
    assert local_maximum(climb, p) is None
    dither = _state([[10.0 + (k % 2), 5.0] for k in range(9)], np.full(9, 4.0))
    np.testing.assert_allclose(local_maximum(dither, p), [10 + 4 / 9, 5.0])
    rising_dither = _state(dither.centres, np.linspace(3.0, 4.0, 9))
    assert local_maximum(rising_dither, p) is None
    short = _state(dither.centres[:8], dither.values[:8])
    assert local_maximum(short, p) is None


def test_local_maximum_is_scale_free():
    p = SeekParams(window=8)
    rng = np.random.default_rng(0)
    centres = [[10.0 + (k % 2), 5.0] for k in range(9)]
    values = 1.0 + 0.001 * rng.standard_normal(9)
    for scale in (1e-6, 1.0, 1e6):
        assert local_maximum(_state(centres, values * scale), p) is not None


def test_points_at_declared():
    src = (DeclaredSource(np.array([10.0, 0.0]), 0, 1.0),)
    c = np.zeros(2)
    assert points_at_declared(c, np.array([1.0, 0.3]), src, 20.0)
    assert not points_at_declared(c, np.array([1.0, 0.5]), src, 20.0)
    assert not points_at_declared(c, np.array([-1.0, 0.0]), src, 20.0)


def test_params_validation():
    with pytest.raises(ValueError, match="window"):
        SeekParams(window=2)
    with pytest.raises(ValueError, match="oscillation_ratio"):
        SeekParams(oscillation_ratio=1.5)
    with pytest.raises(ValueError, match="temperature"):
        DestinationParams(temperature=0.0)
    with pytest.raises(ValueError, match="similarity"):
        DestinationParams(similarity="cosine")  # type: ignore[arg-type]


PAPER = h.HarnessConfig()
TRUTH = PAPER.plumes.positions


def _check_invariants(run, cfg):
    ctx = cfg.context()
    for cmd, c in zip(run.commands, run.centres, strict=False):
        assert np.linalg.norm(cmd.velocity) <= ctx.speed * (1 + 1e-12)
        assert in_box(c + cmd.velocity * ctx.dt, ctx)
        assert cmd.mode in ("seek", "explore")


def test_same_seed_same_episode():
    a = h.run(ProposedPlanner(), PAPER, 7)
    b = h.run(ProposedPlanner(), PAPER, 7)
    np.testing.assert_array_equal(a.centres, b.centres)
    np.testing.assert_array_equal(a.destinations, b.destinations)


def test_source_limit_ends_episode():
    cfg = dataclasses.replace(PAPER, source_limit=1)
    run = h.run(ProposedPlanner(), cfg, 0)
    assert run.commands[-1].done and len(run.sources) == 1
    assert np.min(np.linalg.norm(TRUTH - run.sources[0], axis=1)) <= 3.0


def test_no_source_declared_twice_on_a_long_run():
    cfg = dataclasses.replace(PAPER, steps=1500, source_limit=None)
    for seed in range(3):
        run = h.run(ProposedPlanner(), cfg, seed)
        _check_invariants(run, cfg)
        s = run.sources
        gaps = np.linalg.norm(s[:, None] - s[None], axis=2) + np.eye(len(s)) * 1e9
        assert np.all(gaps > ProposedPlanner().seek.radius(cfg.context()))
        assert h.false_count(s, TRUTH, 3.0) == 0


@pytest.mark.slow
def test_paper_field_proposed_finds_both_gradient_finds_one():
    both = 0
    for seed in range(20):
        run = h.run(ProposedPlanner(), PAPER, seed)
        _check_invariants(run, PAPER)
        both += h.found_all(run.sources, TRUTH, 3.0) and h.false_count(run.sources, TRUTH, 3.0) == 0
        g = h.run(GradientPlanner(), PAPER, seed)
        assert len(g.sources) == 1
        assert np.min(np.linalg.norm(TRUTH - g.sources[0], axis=1)) <= 3.0
    assert both >= 19  # measured 20/20


def test_declared_sources_drift_with_the_wind():
    import dataclasses

    from fieldseek.field.grid import Grid
    from fieldseek.planning.base import DeclaredSource, PlanningContext, drifted

    ctx = PlanningContext(grid=Grid(50, 50, 1.0), speed=1.0, dt=0.5, margin=3.0,
                          start=np.array([5.0, 5.0]), scope_width=6.0, source_limit=None,
                          advection=np.array([0.2, -0.1]))
    src = (DeclaredSource(np.array([10.0, 20.0]), step=4, value=3.0),)
    moved = drifted(src, 14, ctx)
    np.testing.assert_allclose(moved[0].position, [10.0 + 0.2 * 5, 20.0 - 0.1 * 5])
    assert moved[0].step == 4 and moved[0].value == 3.0
    still = dataclasses.replace(ctx, advection=np.zeros(2))
    assert drifted(src, 14, still) is src


def test_declared_sources_in_a_wind_are_their_trails():
    from fieldseek.field.grid import Grid
    from fieldseek.planning.base import DeclaredSource, PlanningContext, declared_trails
    from fieldseek.planning.seeking import near_declared, points_at_declared

    ctx = PlanningContext(grid=Grid(60, 60, 1.0), speed=1.0, dt=1.0, margin=3.0,
                          start=np.array([5.0, 5.0]), scope_width=6.0, source_limit=None,
                          advection=np.array([0.1, 0.05]))
    src = (DeclaredSource(np.array([20.0, 20.0]), step=0, value=1.0),)
    here = declared_trails(src, 200, ctx)
    np.testing.assert_allclose(here[0].position, [40.0, 30.0])
    np.testing.assert_allclose(here[0].origin, [20.0, 20.0])
    assert (here[0].step, here[0].value) == (0, 1.0)
    # Where an emitter was declared, where a plume has drifted, and on the way between, a
    # maximum is the same source; beside the trail or beyond its ends it is not.
    for point in ([21.0, 20.0], [39.0, 30.0], [30.0, 27.0]):
        assert near_declared(np.array(point), here, 4.0), point
    for point in ([30.0, 20.0], [45.0, 33.0], [15.0, 17.0]):
        assert not near_declared(np.array(point), here, 4.0), point
    # A gradient points at the trail when it aims between its ends, as seen from the centre.
    centre = np.array([30.0, 10.0])
    for g, aims in (([0.0, 1.0], True), ([-0.6, 1.0], True), ([1.0, 2.0], True),
                    ([1.0, 0.2], False), ([-1.0, 0.1], False), ([0.0, -1.0], False)):
        assert points_at_declared(centre, np.array(g), here, 10.0) is aims, g
        assert not points_at_declared(centre, np.array(g), src, 10.0) or aims
    still = PlanningContext(grid=ctx.grid, speed=1.0, dt=1.0, margin=3.0, start=ctx.start,
                            scope_width=6.0, source_limit=None)
    assert declared_trails(src, 200, still) is src
