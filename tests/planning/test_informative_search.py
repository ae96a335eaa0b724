"""The informative planner's search for sources not yet found, and its adoption of mapped ones."""

from dataclasses import dataclass

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.field.grid import Grid
from fieldseek.planning.base import PlanningContext
from fieldseek.planning.informative import (
    CoveredObservation,
    InformativeParams,
    InformativePlanner,
    InformativeState,
)
from fieldseek.planning.proposed import ProposedState
from fieldseek.planning.search_cover import (
    cover_shape,
    detection_probability,
    initial_cover,
    leg_gains,
    mark_cover,
)
from fieldseek.planning.visited import VisitedMap

R = 10.0


def test_a_reading_covers_its_detection_disc_and_overlap_does_not_add():
    shape, cell = cover_shape((100.0, 100.0), R)
    assert cell == pytest.approx(R / 4) and shape == (40, 40)
    cover = np.zeros(shape)
    mark_cover(cover, cell, 50.0, 50.0, R)
    a, b = 21, 19  # the cell centred at (53.75, 48.75)
    rho = np.hypot((a + 0.5) * cell - 50.0, (b + 0.5) * cell - 50.0)
    assert cover[a, b] == pytest.approx(float(detection_probability(np.array(rho), R)))
    again = cover.copy()
    mark_cover(again, cell, 50.0, 50.0, R)
    np.testing.assert_array_equal(again, cover)  # the same reading twice rules out no more
    assert cover[0, 0] == 0.0 and cover.max() <= 1.0


def test_a_leg_into_fresh_ground_gains_its_swept_band_and_none_where_covered():
    shape, cell = cover_shape((200.0, 200.0), R)
    cover = np.zeros(shape)
    start = np.array([100.0, 100.0])
    fresh = leg_gains(cover, cell, start, np.array([[160.0, 100.0]]), R)[0]
    # a band of the disc's effective width 2 ∫P_d = 2 Γ(5/4) R ≈ 1.81 R over 60 units, plus
    # the two half discs at its ends, ∫P_d dA = π Γ(3/2) R² ≈ 2.78 R²
    band = 60.0 * 1.813 * R + np.pi * R * R * 0.886
    assert fresh == pytest.approx(band, rel=0.1)
    for x in np.arange(100.0, 161.0, 1.0):
        mark_cover(cover, cell, float(x), 100.0, R)
    # readings 1 unit apart leave slivers between their discs
    assert leg_gains(cover, cell, start, np.array([[160.0, 100.0]]), R)[0] < 1e-3 * fresh
    north = leg_gains(cover, cell, start, np.array([[100.0, 160.0]]), R)[0]
    assert 0.6 * fresh < north < fresh  # the start's disc is already covered


def test_the_prior_tapers_to_nothing_at_the_walls():
    c0 = initial_cover((100.0, 100.0), R, 1.0)
    assert c0[0, 20] == pytest.approx(1.0 - 1.25 / R) and c0[20, 20] == 0.0  # cell centre 1.25 in
    assert not initial_cover((100.0, 100.0), R, 0.0).any()


def _ctx(grid, wind=(0.0, 0.0)):
    return PlanningContext(grid=grid, speed=1.0, dt=1.0, margin=3.0, start=np.array([10.0, 10]),
                           scope_width=6.0, source_limit=None, advection=np.array(wind))


@dataclass
class _Map:
    mean: np.ndarray
    std: np.ndarray
    sources: np.ndarray
    diffusion: float = 0.1
    advection: np.ndarray = None  # type: ignore[assignment]


def test_with_nothing_found_it_heads_for_ground_no_reading_has_ruled_out():
    grid = Grid(101, 101, 1.0)
    ctx = _ctx(grid)
    planner = InformativePlanner(informative=InformativeParams(detection=R, wall=0.0))
    cover = planner.init(ctx, np.random.default_rng(0)).cover
    shape, cell = cover_shape(grid.extent, R)
    for y in np.arange(5.0, 96.0, 1.0):  # a sweep up x = 20 and x = 40: the west is known
        mark_cover(cover, cell, 20.0, float(y), R)
        mark_cover(cover, cell, 40.0, float(y), R)
    std = np.full(grid.shape, 0.01)
    std[:10, :] = 1.0  # σ of the noise near the west wall: ignored while nothing is found
    m = _Map(np.zeros(grid.shape), std, np.zeros((0, 2)))
    obs = CoveredObservation(0, np.array([45.0, 50.0]), 0.0, np.zeros(2), np.eye(2),
                             VisitedMap(grid), m, cover=cover)
    dest = planner.choose_destination(obs, ctx, np.random.default_rng(0))
    assert dest is not None and dest[0] > 55.0  # east, past the swept lanes


def test_in_a_wind_the_cover_drifts_with_the_plumes():
    grid = Grid(101, 101, 1.0)
    ctx = _ctx(grid, wind=(0.5, 0.0))
    planner = InformativePlanner(informative=InformativeParams(detection=R, wall=0.0))
    st = planner.init(ctx, np.random.default_rng(0))
    m = _Map(np.zeros(grid.shape), np.full(grid.shape, 0.01), np.zeros((0, 2)))
    obs = fs.planning.base.Observation(40, np.array([50.0, 50.0]), 0.0, np.zeros(2), np.eye(2),
                                       VisitedMap(grid), m)
    st2, _ = planner.step(st, obs, ctx, np.random.default_rng(0))
    _, cell = cover_shape(grid.extent, R)
    a = np.unravel_index(int(np.argmax(st2.cover)), st2.cover.shape)
    # read at x = 50 at t = 40: the plume frame point is 50 - 0.5 * 40 = 30
    assert (a[0] + 0.5) * cell == pytest.approx(30.0, abs=cell)
    assert st.cover.max() == 0.0  # the old state is untouched


class _OneSource:
    """A toy mapper: one Gaussian plume it reports from step ``at`` on, settled."""

    name = "one"

    def __init__(self, at, where=(30.0, 30.0), offset=0.0):
        self.at, self.where, self.offset = at, np.asarray(where), offset

    def init(self, ctx, rng):
        x, y = (c.reshape(-1) for c in ctx.grid.coordinates())
        x, y = x[:, None], y[None, :]
        z = 5.0 * np.exp(-((x - self.where[0]) ** 2 + (y - self.where[1]) ** 2) / 50.0)
        return _Map(z + self.offset, np.full(ctx.grid.shape, 1e-3), np.zeros((0, 2)), 0.1,
                    np.zeros(2))

    def update(self, state, readings, ctx):
        if readings.step >= self.at:
            state.sources = self.where[None, :].copy()
        return state

    def forecast(self, state, ctx):
        return state


def test_a_settled_mapped_source_is_declared_where_the_mapper_has_it(small_scenario):
    sc = small_scenario.with_overrides({"run.steps": 30, "field.sources": [
        {"position": [30.0, 30.0], "amplitude": 5.0, "width": 5.0}]})
    res = fs.run_episode(sc, strategy="informative", seed=0, mapper=_OneSource(at=5))
    assert len(res.sources_found) == 1
    np.testing.assert_allclose(res.sources_found[0], [30.0, 30.0])
    settle = InformativeParams().settle
    assert int(res.source_steps[0]) == 5 + settle - 1  # reported at 5, settled 5 steps on


def test_a_mapped_source_the_readings_contradict_is_not_adopted(small_scenario):
    sc = small_scenario.with_overrides({"run.steps": 30})
    # the map is 3 units above everything the filter reads: the map is not to be believed
    res = fs.run_episode(sc, strategy="informative", seed=0,
                         mapper=_OneSource(at=5, offset=3.0))
    assert not np.any(np.all(np.isclose(res.sources_found, [30.0, 30.0]), axis=1))


def test_state_is_threaded_not_shared():
    grid = Grid(51, 51, 1.0)
    st = InformativePlanner().init(_ctx(grid), np.random.default_rng(0))
    assert isinstance(st, InformativeState) and isinstance(st.inner, ProposedState)
    assert st.cover.shape == cover_shape(grid.extent, InformativeParams().detection)[0]


def test_the_look_ahead_scores_what_a_leg_leads_to():
    from fieldseek.planning.search_cover import two_leg_gains

    shape, cell = cover_shape((200.0, 200.0), R)
    cover = np.zeros(shape)
    start = np.array([100.0, 100.0])
    ends = np.array([[130.0, 100.0], [100.0, 130.0]])
    box = (3.0, 197.0, 3.0, 197.0)
    one = leg_gains(cover, cell, start, ends, R) / 30.0
    none = two_leg_gains(cover, cell, start, ends, np.zeros((0, 2)), box, R, 1.0)
    np.testing.assert_allclose(none, one)  # no second leg: the one-leg rate
    # ground north of y = 135 is known: a leg north leads nowhere new, one east does
    for x in np.arange(0.0, 200.0, 2.0):
        for y in np.arange(135.0, 200.0, 5.0):
            mark_cover(cover, cell, float(x), float(y), R)
    turns = 30.0 * np.array([[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    east, north = two_leg_gains(cover, cell, start, ends, turns, box, R, 1.0)
    assert east > north
    assert cover[0, 0] == 0.0  # the cover is not modified


def test_a_new_plume_noticed_on_the_way_ends_the_explore_leg():
    grid = Grid(101, 101, 1.0)
    ctx = _ctx(grid)
    planner = InformativePlanner()
    st = planner.init(ctx, np.random.default_rng(0))
    inner = ProposedState(mode="explore", destination=np.array([90.0, 50.0]), explore_left=50)
    quiet = InformativeState(inner, st.cover, quiet=True)  # the gradient was weak on the leg
    m = _Map(np.zeros(grid.shape), np.full(grid.shape, 0.01), np.zeros((0, 2)))

    def at(gradient, state=quiet):
        obs = fs.planning.base.Observation(10, np.array([50.0, 50.0]), 0.5, np.asarray(gradient),
                                           1e-6 * np.eye(2), VisitedMap(grid), m)
        return planner.step(state, obs, ctx, np.random.default_rng(0))[1]

    assert at([0.0, 1e-9]).mode == "explore"  # insignificant: the leg goes on
    assert at([0.0, 0.1]).mode == "seek"  # a significant gradient: climb it
    # a leg that set out in this gradient (never weak since) is leaving that plume: go on
    assert at([0.0, 0.1], InformativeState(inner, st.cover, quiet=False)).mode == "explore"


def test_the_search_keys_are_read_and_checked():
    from fieldseek.planning.registry import build_planner

    p = build_planner("informative", {"detection": 15.0, "prior": 2.0, "wall": 0.0,
                                      "lookahead": 0, "adopt": False, "settle": 3,
                                      "interrupt": False, "patience": 12})
    assert p.informative == InformativeParams(detection=15.0, prior=2.0, wall=0.0, lookahead=0,
                                              adopt=False, settle=3, interrupt=False,
                                              patience=12)
    with pytest.raises(fs.ScenarioError, match=r"planner\.informative\.detection = 0\.0"):
        fs.load_scenario("paper").with_overrides({"planner.informative.detection": 0.0})
    with pytest.raises(ValueError, match=r"InformativeParams\.settle = 0: must be an integer"):
        InformativeParams(settle=0)
