"""Tests of the first-order robot dynamics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import Grid
from fieldseek.robots import FirstOrderDynamics, limit_speed, step_positions

GRID = Grid(21, 11, 1.0)
vec = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))


def test_euler_step_exact_below_speed_limit():
    p = np.array([[5.0, 5.0], [10.0, 2.0]])
    u = np.array([[0.3, -0.4], [0.0, 0.5]])
    np.testing.assert_allclose(FirstOrderDynamics(1.0).step(p, u, 2.0, GRID), p + 2.0 * u)


def test_speed_limit_keeps_direction():
    u = limit_speed(np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]]), 1.0)
    np.testing.assert_allclose(u, [[0.6, 0.8], [0.3, 0.4], [0.0, 0.0]])


def test_inactive_robots_stay():
    p = np.array([[5.0, 5.0], [6.0, 5.0]])
    new = step_positions(p, np.ones((2, 2)), 1.0, GRID, active=np.array([True, False]))
    np.testing.assert_allclose(new, [[6.0, 6.0], [6.0, 5.0]])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(vec, vec), min_size=1, max_size=6), st.floats(0.01, 5.0))
def test_robots_never_leave_omega_and_respect_speed(rows, max_speed):
    p = GRID.clip(np.array([r[0] for r in rows]))
    u = np.array([r[1] for r in rows])
    new = FirstOrderDynamics(max_speed).step(p, u, 1.0, GRID)
    assert GRID.contains(new).all()
    assert np.all(np.linalg.norm(new - p, axis=1) <= max_speed * (1 + 1e-12))


def test_nonpositive_speed_rejected():
    with pytest.raises(ValueError):
        FirstOrderDynamics(0.0)
