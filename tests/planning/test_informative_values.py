"""The informative planner's scores checked for value, not direction (issue 26): the
two-leg discovery rate against a dense computation, the chosen destination against a score
computed in the test (the unseen-source σ counted once, the look-ahead's σ term kept), and
the settle test with a drifting and a creeping source."""

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from fieldseek.field.grid import Grid
from fieldseek.planning.base import PlanningContext
from fieldseek.planning.informative import (
    CoveredObservation,
    InformativePlanner,
    InformativeState,
    strip_scores,
)
from fieldseek.planning.proposed import ProposedState
from fieldseek.planning.search_cover import (
    REACH,
    cover_shape,
    initial_cover,
    leg_gains,
    mark_cover,
    two_leg_gains,
)
from fieldseek.planning.visited import VisitedMap

GRID = Grid(61, 61, 1.0)


def _ctx(advection=(0.0, 0.0), grid=GRID):
    return PlanningContext(grid=grid, speed=1.0, dt=1.0, margin=3.0,
                           start=np.array([30.0, 30.0]), scope_width=6.0, source_limit=None,
                           advection=np.asarray(advection, dtype=np.float64))


def _dense_pass(cover, cell, a, b, radius):
    """Gain of the leg a → b on ``cover`` and the cover it leaves, by brute force."""
    mx, my = cover.shape
    cx = (np.arange(mx) + 0.5) * cell
    cy = (np.arange(my) + 0.5) * cell
    px, py = np.meshgrid(cx, cy, indexing="ij")
    u = np.asarray(b, float) - np.asarray(a, float)
    length2 = float(u @ u)
    t = np.zeros_like(px) if length2 == 0.0 else np.clip(
        ((px - a[0]) * u[0] + (py - a[1]) * u[1]) / length2, 0.0, 1.0)
    d = np.hypot(px - a[0] - t * u[0], py - a[1] - t * u[1])
    p = np.where(d <= REACH * radius, np.exp(-((d / radius) ** 4)), 0.0)
    gain = np.maximum(p - cover, 0.0).sum() * cell * cell
    return gain, np.maximum(cover, p)


def test_two_leg_rates_equal_a_dense_computation():
    radius, step = 8.0, 1.5
    shape, cell = cover_shape(GRID.extent, radius)
    rng = np.random.default_rng(4)
    cover = initial_cover(GRID.extent, radius, 1.0)
    cover = np.maximum(cover, 0.6 * rng.random(shape))  # a patchy cover, not only 0 and 1
    mark_cover(cover, cell, 30.0, 30.0, radius)
    start = np.array([30.0, 30.0])
    ends = np.array([[45.0, 30.0], [30.0, 12.0], [18.0, 41.0], [30.5, 30.0]])
    angles = 2 * np.pi * np.arange(6) / 6
    turns = 14.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    box = (3.0, 57.0, 3.0, 57.0)
    got = two_leg_gains(cover, cell, start, ends, turns, box, radius, step)
    one = leg_gains(cover, cell, start, ends, radius)
    for k, end in enumerate(ends):
        g1, after = _dense_pass(cover, cell, start, end, radius)
        assert one[k] == pytest.approx(g1, rel=1e-12, abs=1e-12)
        t1 = max(math.hypot(*(end - start)) / step, 1.0)
        best = g1 / t1
        for turn in turns:
            x2 = end + turn
            if not (box[0] <= x2[0] <= box[1] and box[2] <= x2[1] <= box[3]):
                continue
            g2, _ = _dense_pass(after, cell, end, x2, radius)
            t2 = max(math.hypot(*turn) / step, 1.0)
            best = max(best, (g1 + g2) / (t1 + t2))
        assert got[k] == pytest.approx(best, rel=1e-12), k
    # the two-leg rate really wins somewhere (else the check above were the one-leg one's)
    assert np.any(got > one / np.maximum(np.hypot(*(ends - start).T) / step, 1.0) * 1.01)


@dataclass
class _Map:
    mean: np.ndarray
    std: np.ndarray
    unseen_std: np.ndarray
    sources: np.ndarray


def _scene(grid=GRID):
    x, y = grid.coordinates()
    X, Y = np.meshgrid(x, y, indexing="ij")
    known = 0.05 + 1.0 * np.exp(-((X - 48.0) ** 2 + (Y - 32.0) ** 2) / (2 * 8.0 ** 2))
    unseen = 3.0 * np.exp(-((X - 10.0) ** 2 + (Y - 30.0) ** 2) / (2 * 8.0 ** 2))
    mean = np.zeros(grid.shape)
    mean[30, 30] = 0.02  # a tiny mass per source: the discovery term is small beside σ
    return _Map(mean, np.sqrt(known ** 2 + unseen ** 2), unseen, np.array([[30.0, 30.0]]))


def _expected_scores(planner, obs, ctx, cover, count_unseen, lookahead_sigma, area=2):
    """The score of every candidate, written out from the module's formula.

    ``area`` is the power of the spacing in a node's area (2; 1 is a bug's).
    """
    grid = ctx.grid
    p = planner.informative
    k = p.candidates
    angles = 2 * np.pi * np.arange(k) / k
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    radii = np.asarray(p.radii) * planner.destination.distance
    cands = (obs.centre + (radii[:, None, None] * unit[None]).reshape(-1, 2))
    hx, hy = ctx.upper
    m = ctx.margin
    cands = cands[(cands[:, 0] >= m) & (cands[:, 0] <= hx) & (cands[:, 1] >= m)
                  & (cands[:, 1] <= hy)]
    std = obs.map.std if count_unseen else np.sqrt(
        np.maximum(obs.map.std ** 2 - obs.map.unseen_std ** 2, 0.0))
    sigma = math.sqrt(2 / math.pi) * strip_scores(std, ctx, obs.centre, cands)
    mass = np.abs(obs.map.mean).sum() * grid.spacing ** area / len(obs.map.sources)
    scale = p.prior * mass / (grid.extent[0] * grid.extent[1])
    _, cell = cover_shape(grid.extent, p.detection)
    gain = leg_gains(cover, cell, obs.centre, cands, p.detection)
    travel = np.maximum(np.hypot(*(cands - obs.centre).T) / ctx.step_length, 1.0)
    score = sigma + scale * gain / travel
    pool = np.argsort(-score)[:12]
    angles2 = 2 * np.pi * np.arange(p.lookahead) / p.lookahead
    turns = planner.destination.distance * np.stack([np.cos(angles2), np.sin(angles2)], 1)
    rate = two_leg_gains(cover, cell, obs.centre, cands[pool], turns, (m, hx, m, hy),
                         p.detection, ctx.step_length)
    score[pool] = (sigma[pool] if lookahead_sigma else 0.0) + scale * rate
    return cands, score


def test_the_destination_maximises_the_score_with_the_unseen_sigma_counted_once():
    planner = InformativePlanner()
    ctx = _ctx()
    the_map = _scene()
    centre = np.array([30.0, 30.0])
    cover = initial_cover(GRID.extent, planner.informative.detection, planner.informative.wall)
    _, cell = cover_shape(GRID.extent, planner.informative.detection)
    mark_cover(cover, cell, 30.0, 30.0, planner.informative.detection)
    obs = CoveredObservation(10, centre, 0.0, np.zeros(2), np.eye(2) * 1e-4, VisitedMap(GRID),
                             the_map, 0.01, cover=cover, shift=np.zeros(2))
    got = planner.choose_destination(obs, ctx, np.random.default_rng(0))
    cands, right = _expected_scores(planner, obs, ctx, cover, False, True)
    best = cands[int(np.argmax(right))]
    np.testing.assert_allclose(got, best, atol=1e-12)
    assert best[0] > 30.0  # east: towards what the mapper models, not the unseen share
    # the scene tells the bugs apart: each would choose another destination
    for wrong in (_expected_scores(planner, obs, ctx, cover, True, True),
                  _expected_scores(planner, obs, ctx, cover, False, False)):
        assert np.hypot(*(wrong[0][int(np.argmax(wrong[1]))] - best)) > 1.0


def test_a_sources_mass_weighs_the_discovery_term_in_area_units():
    # On a grid of spacing 0.5 a node's area is 0.25: the mass M̄ = Σ|ẑ| Δ² per source sets
    # how far the discovery term competes with σ; at this mass σ's leg (east) and the
    # search's differ, and a mass counted in Δ (twice as large here) chooses the other.
    grid = Grid(121, 121, 0.5)
    ctx = _ctx(grid=grid)
    planner = InformativePlanner()
    x, y = grid.coordinates()
    X, Y = np.meshgrid(x, y, indexing="ij")
    known = 0.05 + np.exp(-((X - 48.0) ** 2 + (Y - 32.0) ** 2) / (2 * 8.0 ** 2))
    mean = np.zeros(grid.shape)
    mean[60, 60] = 1024.0
    the_map = _Map(mean, known, np.zeros(grid.shape), np.array([[30.0, 30.0]]))
    detection = planner.informative.detection
    cover = initial_cover(grid.extent, detection, planner.informative.wall)
    _, cell = cover_shape(grid.extent, detection)
    mark_cover(cover, cell, 30.0, 30.0, detection)
    obs = CoveredObservation(10, np.array([30.0, 30.0]), 0.0, np.zeros(2), np.eye(2) * 1e-4,
                             VisitedMap(grid), the_map, 0.01, cover=cover, shift=np.zeros(2))
    got = planner.choose_destination(obs, ctx, np.random.default_rng(0))
    cands, right = _expected_scores(planner, obs, ctx, cover, False, True)
    best = cands[int(np.argmax(right))]
    np.testing.assert_allclose(got, best, atol=1e-12)
    wrong_c, wrong = _expected_scores(planner, obs, ctx, cover, False, True, area=1)
    assert np.hypot(*(wrong_c[int(np.argmax(wrong))] - best)) > 1.0


def _settle_run(planner, ctx, path):
    """``steady`` of one reported source along ``path`` (one position per step)."""
    state = InformativeState(ProposedState(), np.zeros((1, 1)))
    out = []
    for k, pos in enumerate(path):
        obs = SimpleNamespace(step=k, map=SimpleNamespace(sources=np.array([pos])))
        mapped, anchors, steady = planner._settled(state, obs, ctx)
        state = InformativeState(state.inner, state.cover, mapped, anchors, steady)
        out.append(int(steady[0]))
    return out


def test_a_source_drifting_with_the_wind_settles_and_a_creeping_one_restarts():
    planner = InformativePlanner()
    v = np.array([0.32, -0.24])
    windy = _ctx(v)
    # an initial plume carried by the wind: still in the plume frame, steady every step
    drift = [np.array([20.0, 40.0]) + v * k for k in range(8)]
    assert _settle_run(planner, windy, drift) == list(range(1, 9))
    # the same path without wind moves 0.4 spacings a step: a streak lasts 3 steps (≤ 1
    # spacing from its anchor), then restarts from where it stands
    assert _settle_run(planner, _ctx(), drift) == [1, 2, 3, 1, 2, 3, 1, 2]
    # a decaying source reported at one place (the fit's jitter of 0.1 spacing): steady
    jitter = [np.array([20.0, 40.0]) + 0.1 * np.array([(-1) ** k, 0.0]) for k in range(6)]
    assert _settle_run(planner, windy, [p + v * k for k, p in enumerate(jitter)]) == \
        [1, 2, 3, 4, 5, 6]
