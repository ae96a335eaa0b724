"""A truth replayed from a trajectory: bilinear in space, linear in time, refused uncovered."""

import numpy as np
import pytest

from fieldseek.errors import EpisodeError
from fieldseek.field.files import Trajectory
from fieldseek.field.grid import Grid
from fieldseek.field.replay import coverage_problem, make_replay

GRID = Grid(11, 9, 1.0)


def _linear_trajectory():
    # z = t + 2x - y is reproduced exactly by bilinear-in-space, linear-in-time interpolation
    x = np.linspace(-0.5, 10.5, 7)
    y = np.linspace(0.0, 8.0, 5)
    t = np.array([0.0, 3.0, 10.0])
    frames = t[:, None, None] + 2.0 * x[None, :, None] - y[None, None, :]
    return Trajectory(t, x, y, frames)


def test_replay_interpolates_exactly_a_field_linear_in_space_and_time():
    stepper = make_replay(_linear_trajectory(), GRID, dt=0.5, end_time=10.0)
    x, y = GRID.coordinates()
    expected = 2.0 * x[:, None] - y[None, :]
    np.testing.assert_allclose(stepper.initial(), expected, atol=1e-12)
    z, spare = stepper.initial(), np.empty(GRID.shape)
    for k in range(1, 8):
        z, spare = stepper.advance_into(z, spare)
        np.testing.assert_allclose(z, expected + 0.5 * k, atol=1e-12)
    with pytest.raises(EpisodeError, match="times end at 10"):
        stepper.advance(z, 20)


def test_a_trajectory_that_does_not_cover_is_refused_saying_what():
    t = _linear_trajectory()
    assert coverage_problem(t, GRID, 10.0) is None
    assert "times" in coverage_problem(t, GRID, 12.0)
    narrow = Trajectory(t.times, t.x[1:], t.y, t.frames[:, 1:])
    assert "grid does not cover the domain (x" in coverage_problem(narrow, GRID, 10.0)
    with pytest.raises(ValueError, match="y in"):
        make_replay(Trajectory(t.times, t.x, t.y[:-1], t.frames[:, :, :-1]), GRID, 1.0, 5.0)
