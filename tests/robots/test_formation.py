"""Tests of the formation geometry and controller."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldseek.field.grid import Grid
from fieldseek.robots import (
    FirstOrderDynamics,
    FormationController,
    formation_centre,
    formation_offsets,
    reform_offsets,
    shape_error,
)

GRID = Grid(100, 100, 1.0)
RADIUS = 3.0
GAIN, DT = 0.5, 1.0
CONTRACTION = 1.0 - GAIN * DT  # shape-error factor per unsaturated step


def test_four_robots_form_the_cross():
    np.testing.assert_array_equal(
        formation_offsets(4, RADIUS), [[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, -3.0]])


@given(st.integers(3, 16), st.floats(0.1, 50.0), st.floats(-np.pi, np.pi))
def test_offsets_regular_polygon(n, radius, rotation):
    q = formation_offsets(n, radius, rotation)
    np.testing.assert_allclose(q.sum(axis=0), 0.0, atol=1e-9 * radius)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), radius, atol=1e-9 * radius)
    side = np.linalg.norm(np.roll(q, -1, axis=0) - q, axis=1)
    np.testing.assert_allclose(side, 2 * radius * np.sin(np.pi / n), rtol=1e-9)


def test_too_few_robots_rejected():
    with pytest.raises(ValueError, match="at least 3"):
        formation_offsets(2, RADIUS)


@functools.cache
def rotated_and_shifted_slots(m: int) -> np.ndarray:
    """The brute force's candidates, shape (721, m, m, 2): ``[i, s]`` is
    ``np.roll(formation_offsets(m, RADIUS, phi_i), s, axis=0)`` for 721 rotations phi_i in
    [-pi, pi] (the same for every example of a team size, so built once per size)."""
    rolls = (np.arange(m)[None, :] - np.arange(m)[:, None]) % m
    return np.stack([formation_offsets(m, RADIUS, phi)[rolls]
                     for phi in np.linspace(-np.pi, np.pi, 721)])


@settings(max_examples=40, deadline=None)
@given(st.integers(4, 9), st.integers(0, 8), st.floats(-np.pi, np.pi))
def test_reform_after_loss_is_symmetric_and_minimal(n, lost, rotation):
    lost %= n
    q = formation_offsets(n, RADIUS, rotation)
    survivors = np.delete(q, lost, axis=0) + [50.0, 50.0]
    new = reform_offsets(survivors, RADIUS)
    m = n - 1
    np.testing.assert_allclose(new.sum(axis=0), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(new, axis=1), RADIUS, rtol=1e-9)
    rel = survivors - survivors.mean(axis=0)
    cost = np.sum((new - rel) ** 2)
    # brute force over rotations and cyclic assignments in angular order
    order = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]))
    best = np.sum((rotated_and_shifted_slots(m) - rel[order]) ** 2, axis=(2, 3)).min()
    assert cost <= best + 1e-6


def test_unsaturated_centre_follows_command_exactly():
    q = formation_offsets(4, RADIUS)
    p = q + [30.0, 40.0] + np.random.default_rng(0).uniform(-0.5, 0.5, (4, 2))
    v = np.array([0.6, -0.8])
    u = FormationController(GAIN, 2.0).control(p, q, v)
    np.testing.assert_allclose(u.mean(axis=0), v, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    headings=st.lists(st.floats(-np.pi, np.pi), min_size=5, max_size=40),
    seed=st.integers(0, 2**32 - 1),
)
def test_shape_error_contracts_while_centre_moves(headings, seed):
    """Stated bound: e_k <= e_0 (1 - K dt)^k when no robot saturates (max speed 2 v_c)."""
    q = formation_offsets(4, RADIUS)
    p = q + [50.0, 50.0] + np.random.default_rng(seed).uniform(-0.7, 0.7, (4, 2))
    ctl, dyn = FormationController(GAIN, 2.0), FirstOrderDynamics(2.0)
    e0 = shape_error(p, q)
    for k, h in enumerate(headings, start=1):
        v = np.array([np.cos(h), np.sin(h)])
        c = formation_centre(p)
        p = dyn.step(p, ctl.control(p, q, v), DT, GRID)
        np.testing.assert_allclose(formation_centre(p), c + v * DT, atol=1e-9)
        assert shape_error(p, q) <= e0 * CONTRACTION**k + 1e-9


def test_shape_error_bounded_under_saturation_and_reformation():
    """Robot loss mid-run: survivors reform; shape error never exceeds its value at the loss."""
    q = formation_offsets(4, RADIUS)
    p = q + [20.0, 20.0]
    ctl, dyn = FormationController(GAIN, 1.5), FirstOrderDynamics(1.5)
    keep = np.array([0, 2, 3])
    errors = []
    for k in range(60):
        if k == 10:
            p = p[keep]
            q = reform_offsets(p, RADIUS)
            at_loss = shape_error(p, q)
        v = np.array([np.cos(0.1 * k), np.sin(0.1 * k)])
        p = dyn.step(p, ctl.control(p, q, v), DT, GRID)
        errors.append(shape_error(p, q))
    assert max(errors[10:]) <= at_loss + 1e-9
    assert errors[-1] < 1e-3
    assert max(errors[:10]) < 1e-12  # started in shape, stays in shape


def test_slots_centre_reference_pulls_centre():
    q = formation_offsets(4, RADIUS)
    p = q + [10.0, 10.0]
    u = FormationController(GAIN, 10.0).control(p, q, np.zeros(2), slots_centre=[12.0, 10.0])
    np.testing.assert_allclose(u, np.tile([GAIN * 2.0, 0.0], (4, 1)))


@pytest.mark.parametrize("reference", [None, (4.0, -1.5)])
def test_control_kernel_equals_an_independent_formula(reference):
    from fieldseek.robots.formation import control_kernel

    rng = np.random.default_rng(9)
    n, gain, vmax = 7, 0.7, 3.0
    p = rng.normal(scale=3.0, size=(n, 2))
    q = rng.normal(scale=2.0, size=(n, 2))
    v_c = np.array([0.6, -0.4])
    ref = np.full(2, np.nan) if reference is None else np.array(reference)
    out = np.empty_like(p)
    control_kernel(p, q, v_c, ref, gain, vmax, out)
    centre = p.mean(axis=0) if reference is None else np.array(reference)
    u = v_c + gain * (centre + q - p)
    speed = np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(out, u * np.minimum(1.0, vmax / speed), rtol=0, atol=1e-12)
    assert (speed > vmax).any() and (speed < vmax).any()
