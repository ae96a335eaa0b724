import numpy as np
import pytest

import fieldseek as fs
from fieldseek.experiment.session import EpisodeSession, TruthTrajectory


def drive(session, planner, seed):
    """Drive a session with a planner, as the runner's loop does."""
    obs = session.reset(seed)
    loop = session.loop
    state = planner.init(session.context, loop.planner_rng)
    while True:
        state, cmd = planner.step(state, obs, session.context, loop.planner_rng)
        if cmd.done or session.at_budget:
            break
        obs = session.step(cmd.velocity)
    return session.result()


@pytest.mark.parametrize("strategy", ["proposed", "random"])
@pytest.mark.parametrize("extra", [{}, {"robots.failure_step": 9, "robots.dropout": 0.2}])
def test_a_session_driven_by_a_planner_is_the_runners_episode(small, strategy, extra):
    sc = small.with_overrides(extra) if extra else small
    planner = sc.with_overrides({"planner.strategy": strategy}).planner.planner
    ref = fs.run_episode(sc, strategy=strategy, seed=5)
    s = EpisodeSession(sc)
    for _ in range(2):  # the second episode reads the cached truth
        got = drive(s, planner, 5)
        assert got.steps == ref.steps
        np.testing.assert_array_equal(got.mapping_error, ref.mapping_error)
        np.testing.assert_array_equal(got.robots, ref.robots)
        np.testing.assert_array_equal(got.value_estimate, ref.value_estimate)
        np.testing.assert_array_equal(got.estimate_final, ref.estimate_final)


def test_truth_trajectory_equals_stepping_and_is_shared(small):
    t = TruthTrajectory(small, 12)
    z = fs.simulate_field(small, steps=12)
    np.testing.assert_array_equal(t.at(12), z)
    assert t.computed == 13
    a = EpisodeSession(small, steps=12, truth=t)
    assert a.truth is t
    a.reset(0)
    a.step(np.array([1.0, 0.0]))
    assert np.shares_memory(a.loop.truth, t.stack[1])


def test_uncached_truth_gives_the_same_episode(small, monkeypatch):
    import fieldseek.experiment.session as session_mod

    v = np.array([0.6, 0.8])
    cached = EpisodeSession(small)
    cached.reset(2)
    monkeypatch.setattr(session_mod, "TRUTH_CACHE_BYTES", 0)
    plain = EpisodeSession(small)
    assert not plain.truth.cacheable
    plain.reset(2)
    for _ in range(10):
        a, b = cached.step(v), plain.step(v)
        assert a.value == b.value
    np.testing.assert_array_equal(cached.loop.truth, plain.loop.truth)


def test_step_robots_with_the_formation_velocity_is_close_to_step(small):
    # every robot commanded the centre velocity plus the formation's correction is what
    # the formation controller does with that centre velocity
    v = np.array([0.7, 0.2])
    a, b = EpisodeSession(small), EpisodeSession(small)
    a.reset(1)
    b.reset(1)
    for _ in range(8):
        a.step(v)
        b.step_robots(np.tile(v, (small.robots.count, 1)), formation=True)
    np.testing.assert_allclose(a.loop.positions, b.loop.positions, atol=1e-12)
    np.testing.assert_allclose(a.row, b.row, atol=1e-9)


def test_step_robots_without_formation_moves_each_robot_on_its_own(small):
    s = EpisodeSession(small)
    s.reset(0)
    start = s.loop.positions.copy()
    u = np.zeros((small.robots.count, 2))
    u[0] = [1.0, 0.0]
    s.step_robots(u)
    moved = s.loop.positions - start
    np.testing.assert_allclose(moved[0], [1.0, 0.0])
    np.testing.assert_allclose(moved[1:], 0.0)


def test_session_refuses_to_step_before_reset_and_past_the_budget(small):
    s = EpisodeSession(small, steps=2)
    with pytest.raises(RuntimeError):
        s.step(np.zeros(2))
    s.reset(0)
    s.step(np.zeros(2))
    s.step(np.zeros(2))
    assert s.at_budget
    with pytest.raises(RuntimeError):
        s.step(np.zeros(2))


def test_result_closes_the_episode(small):
    s = EpisodeSession(small, steps=5)
    s.reset(0)
    s.step(np.zeros(2))
    res = s.result()
    assert res.steps == 1 and "stopped by the caller" in res.end_reason
    with pytest.raises(RuntimeError):
        s.step(np.zeros(2))
    with pytest.raises(RuntimeError):
        s.result()
    s.reset(0)
    s.step(np.zeros(2))
