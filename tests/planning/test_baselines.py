import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fieldseek as fs
from fieldseek.field.grid import Grid
from fieldseek.planning.base import Observation, PlanningContext
from fieldseek.planning.baselines import (
    LawnmowerPlanner,
    RandomPlanner,
    lawnmower_waypoints,
    path_steps,
)
from fieldseek.planning.registry import available_strategies, build_planner, register_strategy
from fieldseek.planning.visited import VisitedMap


def square(centre, half):
    return centre + half * np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def drive(planner, ctx, steps, half, seed=0):
    """Exact-tracking loop with an axis-aligned square formation of half-side ``half``."""
    rng = np.random.default_rng(seed)
    vm = VisitedMap(ctx.grid)
    state = planner.init(ctx, rng)
    c = np.array(ctx.start, dtype=float)
    centres, cmds = [c], []
    for k in range(steps):
        vm.mark_polygon(square(c, half))
        obs = Observation(k, c, 0.0, np.zeros(2), np.eye(2), vm)
        state, cmd = planner.step(state, obs, ctx, rng)
        cmds.append(cmd)
        assert np.linalg.norm(cmd.velocity) <= ctx.speed * (1 + 1e-12)
        c = c + cmd.velocity * ctx.dt
        assert ctx.grid.contains(c, ctx.margin - 1e-9)
        centres.append(c)
        if cmd.done:
            break
    return np.array(centres), cmds, vm


@settings(max_examples=25, deadline=None)
@given(st.integers(12, 60), st.integers(12, 60), st.floats(0.5, 2.0), st.floats(1.0, 3.0),
       st.floats(0.5, 2.5), st.sampled_from(["x", "y"]), st.floats(0, 1), st.floats(0, 1))
def test_lawnmower_covers_in_predicted_steps(nx, ny, spacing, half, speed, direction, fx, fy):
    grid = Grid(nx, ny, spacing)
    lx, ly = grid.extent
    margin = half
    if lx < 2 * margin or ly < 2 * margin:
        return
    start = np.array([margin + fx * (lx - 2 * margin), margin + fy * (ly - 2 * margin)])
    ctx = PlanningContext(grid, speed, 1.0, margin, start, 2 * half, None)
    planner = LawnmowerPlanner(direction=direction)
    predicted = path_steps(lawnmower_waypoints(ctx, direction), ctx.step_length)
    centres, cmds, vm = drive(planner, ctx, predicted + 5, half)
    assert cmds[-1].done
    assert len(cmds) == predicted + 1  # `predicted` moves, then the done step
    assert all(c.mode == "lawnmower" for c in cmds)
    if speed <= 2 * half:  # consecutive squares overlap: the swept band is closed
        assert vm.fraction == 1.0


def test_lawnmower_geometry():
    grid = Grid(21, 11, 1.0)
    ctx = PlanningContext(grid, 1.0, 1.0, 1.0, np.array([18.0, 2.0]), 4.0, None)
    wp = lawnmower_waypoints(ctx, "x")
    np.testing.assert_allclose(wp, [[18, 2], [19, 1], [1, 1], [1, 5], [19, 5], [19, 9], [1, 9]])
    assert path_steps(wp, 1.0) == 2 + 18 + 4 + 18 + 4 + 18


def test_lawnmower_repeat_never_ends():
    grid = Grid(11, 11, 1.0)
    ctx = PlanningContext(grid, 1.0, 1.0, 1.0, np.array([1.0, 1.0]), 2.0, None)
    steps = path_steps(lawnmower_waypoints(ctx, "y"), 1.0)
    centres, cmds, _ = drive(LawnmowerPlanner("y", repeat=True), ctx, 3 * steps, 1.0)
    assert not any(c.done for c in cmds) and len(cmds) == 3 * steps
    np.testing.assert_allclose(centres[2 * steps], [1.0, 1.0])  # back at the start


def test_random_waypoints_are_reproducible_and_inside():
    grid = Grid(30, 20, 1.0)
    ctx = PlanningContext(grid, 1.0, 1.0, 2.0, np.array([5.0, 5.0]), 4.0, None)
    a, cmds, _ = drive(RandomPlanner(), ctx, 400, 2.0, seed=5)
    b, _, _ = drive(RandomPlanner(), ctx, 400, 2.0, seed=5)
    c, _, _ = drive(RandomPlanner(), ctx, 400, 2.0, seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert all(cmd.mode == "random" and not cmd.done for cmd in cmds)
    steps = np.linalg.norm(np.diff(a, axis=0), axis=1)
    assert np.all(steps <= 1.0 + 1e-12) and np.mean(steps) > 0.9


def test_registry():
    assert {"proposed", "gradient", "lawnmower", "random"} <= set(available_strategies())
    sc = fs.load_scenario("paper").with_overrides({
        "planner.destination_distance": 20, "planner.candidates": 12,
        "planner.temperature": 0.5, "planner.similarity": "printed",
        "planner.stop_at_declared": False, "planner.lawnmower.direction": "y"})
    p = sc.planner.planner
    assert p.name == "proposed"
    assert p.destination.distance == 20.0 and p.destination.candidates == 12  # type: ignore
    assert p.seek.stop_at_declared is False  # type: ignore[attr-defined]
    # the shared keys reach every seeking strategy; a strategy's own table only its own
    lm = sc.with_overrides({"planner.strategy": "lawnmower"}).planner.planner
    assert lm.direction == "y"  # type: ignore[attr-defined]
    assert build_planner("lawnmower", {"direction": "y"}) == lm
    known = "gradient, informative, lawnmower, proposed, random"
    with pytest.raises(ValueError, match=rf"'spiral'.*{known}"):
        build_planner("spiral", {})
    with pytest.raises(fs.ScenarioError, match=r"planner\.candidates = 2\.5: must be an int"):
        sc.with_overrides({"planner.candidates": 2.5})
    with pytest.raises(fs.ScenarioError, match=r"planner\.stop_at_declared = 'yes'"):
        sc.with_overrides({"planner.stop_at_declared": "yes"})
    with pytest.raises(fs.ScenarioError, match=r"planner\.lawnmower\.direction = 'z'"):
        build_planner("lawnmower", {"direction": "z"})
    with pytest.raises(fs.ScenarioError, match=r"planner\.lawnmower\.candidates: unknown key "
                                               r"\(known: direction, repeat\)"):
        build_planner("lawnmower", {"candidates": 3})
    with pytest.raises(fs.ScenarioError, match=r"moved to \[planner\.lawnmower\] direction"):
        sc.with_overrides({"planner.lawnmower_direction": "y"})
    register_strategy("test-hold", lambda options: RandomPlanner())
    assert "test-hold" in available_strategies()
