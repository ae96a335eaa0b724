"""Sensor faults checked for value (issue 26): the burst chain's first step drawn from its
stationary distribution (in the sensor model and in the compiled episode), the entry
probability that makes f stationary, and a stuck sensor that has no node to report."""

import math

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.field.grid import Grid
from fieldseek.robots.faults import STUCK_ROBOT, SensorFaults
from fieldseek.robots.sensors import SensorModel, camera_patch

GRID = Grid(30, 25, 0.5)
X, Y = GRID.coordinates()
FIELD = 1.0 + 0.3 * X[:, None] - 0.7 * Y[None, :]
ROBOTS = np.array([[3.1, 4.2], [7.0, 6.0]])


def _within(fraction, p, n, sigmas=4.0):
    """|fraction − p| within ``sigmas`` binomial standard errors of n draws."""
    return abs(fraction - p) <= sigmas * math.sqrt(p * (1.0 - p) / n)


@pytest.mark.parametrize(("f", "length"), [(0.3, 8.0), (0.6, 3.0)])
def test_the_first_two_steps_are_in_a_burst_with_the_stationary_probability(f, length):
    # Step 0 draws from the stationary distribution (P = f), and from there the chain stays
    # stationary: P(step 1 in a burst) = f (1 − 1/L) + (1 − f) enter = f exactly when
    # enter = f / (L (1 − f)). 4000 seeded episodes of two steps: 4 standard errors ≈ 0.03.
    faults = SensorFaults(burst_dropout=f, burst_length=length)
    assert faults.burst_enter == pytest.approx(f / (length * (1.0 - f)), rel=1e-15)
    assert f * (1 - faults.burst_leave) + (1 - f) * faults.burst_enter == pytest.approx(f)
    model = SensorModel(0.05, faults=faults)
    n = 4000
    first = np.empty(n, dtype=bool)
    second = np.empty(n, dtype=bool)
    for s in range(n):
        state, frng = model.fault_state(GRID.spacing), np.random.default_rng(1000 + s)
        rng = np.random.default_rng(s)
        first[s] = np.isnan(model.read(FIELD, GRID, ROBOTS, rng, step=0, fault_rng=frng,
                                       state=state)).all()
        second[s] = np.isnan(model.read(FIELD, GRID, ROBOTS, rng, step=1, fault_rng=frng,
                                        state=state)).all()
    assert _within(first.mean(), f, n), first.mean()
    assert _within(second.mean(), f, n), second.mean()
    # and the chain remembers: P(step 1 in a burst | step 0 in one) = 1 − 1/L
    assert _within(second[first].mean(), 1.0 - 1.0 / length, int(first.sum()))


@pytest.mark.slow
def test_the_compiled_episode_draws_the_first_burst_step_with_probability_f():
    # The runner's compiled step (its own copy of the chain's first step): a burst at step 0
    # leaves the filter at its prior (value std 10 instead of ~0.3).
    f = 0.5
    sc = fs.load_scenario("paper").with_overrides({
        "domain.size": [30, 30], "robots.start": [8.0, 8.0], "run.steps": 1,
        "run.record_every": 1, "robots.burst_dropout": f, "robots.burst_length": 10.0,
        "field.sources": [{"position": [12.0, 14.0], "amplitude": 10.0, "width": 4.0}]})
    n = 300
    blind = np.array([fs.run_episode(sc, seed=s).value_std[0] > 1.0 for s in range(n)])
    assert _within(blind.mean(), f, n), blind.mean()  # the entry probability would give 0.1


def test_a_stuck_camera_reports_nothing_where_its_square_has_no_node():
    model = SensorModel(0.05, "camera", camera_half_width=1.5,
                        faults=SensorFaults(stuck_step=1))
    state, rng = model.fault_state(GRID.spacing), np.random.default_rng(1)
    per = model.slots_per_robot(GRID.spacing)
    mine = slice(STUCK_ROBOT * per, (STUCK_ROBOT + 1) * per)
    path = [ROBOTS, ROBOTS + 0.2, np.array([[0.3, 11.8], [7.0, 6.0]]),
            np.array([[14.4, 0.2], [7.0, 6.0]])]  # then to two walls: half its square off Ω
    reads = [model.read(FIELD, GRID, pos, rng, step=k, state=state)
             for k, pos in enumerate(path)]
    captured = ~np.isnan(reads[1][mine])  # a square off the node lattice has fewer nodes
    assert captured.sum() >= per // 2
    for k in (2, 3):
        off = np.isnan(camera_patch(FIELD, GRID, path[k], 1.5)[0][mine])
        assert (off & captured).sum() >= per // 4  # frozen values where no node is now
        assert np.isnan(reads[k][mine][off]).all()  # no finite reading where no node is
        on = ~off & captured
        np.testing.assert_array_equal(reads[k][mine][on], reads[1][mine][on])
