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


def test_euler_kernel_equals_an_independent_formula():
    from fieldseek.robots.dynamics import euler_kernel

    rng = np.random.default_rng(5)
    n, lx, ly, dt, vmax = 50, 12.6, 7.7, 0.8, 1.5
    pos = np.c_[rng.uniform(0, lx, n), rng.uniform(0, ly, n)]
    u = rng.normal(scale=2.0, size=(n, 2))
    active = rng.random(n) > 0.2
    out = np.empty_like(pos)
    euler_kernel(pos, u, dt, vmax, active, lx, ly, out)
    speed = np.linalg.norm(u, axis=1, keepdims=True)
    limited = u * np.minimum(1.0, vmax / speed)
    moved = np.clip(pos + dt * limited, 0.0, [lx, ly])
    expected = np.where(active[:, None], moved, pos)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    assert (speed > vmax).any() and (moved != pos + dt * limited).any()  # both limits bite
