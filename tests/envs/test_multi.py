import numpy as np
from pettingzoo.test import parallel_api_test

from fieldseek.envs import parallel_env

from .conftest import small_overrides


def test_parallel_api_test_passes():
    parallel_api_test(parallel_env(scenario="paper", overrides=small_overrides(20)),
                      num_cycles=40)


def test_parallel_api_test_passes_with_a_robot_lost_and_formation():
    over = {**small_overrides(20), "robots.failure_step": 5}
    parallel_api_test(parallel_env(scenario="paper", overrides=over, formation=True),
                      num_cycles=40)


def test_the_lost_robot_leaves_the_agents():
    env = parallel_env(scenario="paper", overrides={**small_overrides(12),
                                                    "robots.failure_step": 4})
    obs, _ = env.reset(seed=0)
    assert env.agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    for k in range(1, 13):
        actions = {a: np.array([0.5, 0.5], dtype=np.float32) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(actions)
        if k == 4:
            assert term["robot_3"] and not term["robot_0"]
            assert "robot_3" not in env.agents and len(env.agents) == 3
        if k > 4:
            assert "robot_3" not in obs
            # its neighbours see it as lost: the last neighbour slot's alive flag is 0
            assert obs["robot_0"][-1] == 0.0
    assert all(trunc.values()) and env.agents == []


def test_each_robot_moves_on_its_own_and_sees_its_neighbours():
    env = parallel_env(scenario="paper", overrides=small_overrides(5))
    obs, _ = env.reset(seed=3)
    before = env.session.loop.positions.copy()
    speed = env.max_speed
    obs, *_ = env.step({"robot_0": np.array([1.0, 0.0]), "robot_1": np.array([0.0, 0.0]),
                        "robot_2": np.array([0.0, -0.5]), "robot_3": np.array([0.0, 0.0])})
    moved = env.session.loop.positions - before
    np.testing.assert_allclose(moved, [[speed, 0], [0, 0], [0, -0.5 * speed], [0, 0]],
                               atol=1e-12)
    lx = env.scenario.grid.extent[0]
    pos = env.session.loop.positions
    o = obs["robot_1"]
    np.testing.assert_allclose(o[2:4], pos[1] / lx, rtol=1e-6)
    # first neighbour of robot_1 is robot_0: relative position, alive flag
    np.testing.assert_allclose(o[6:8], (pos[0] - pos[1]) / lx, rtol=1e-5, atol=1e-7)
    assert o[8] == 1.0 and o[1] == 1.0


def test_same_seed_same_actions_same_run():
    def run(seed):
        env = parallel_env(scenario="paper", overrides={**small_overrides(8),
                                                        "robots.dropout": 0.3})
        obs, _ = env.reset(seed=seed)
        seq = [obs]
        rng = np.random.default_rng(0)
        while env.agents:
            obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
            seq.append(obs)
        return seq

    a, b, c = run(1), run(1), run(2)
    assert all(np.array_equal(x[k], y[k]) for x, y in zip(a, b, strict=True) for k in x)
    assert not all(np.array_equal(x[k], y[k]) for x, y in zip(a, c, strict=True) for k in x)
