import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fieldseek as fs
import fieldseek.envs  # noqa: F401  (registers the id)
from fieldseek.agent.features import COMPASS, AgentSpec, SourceTracker
from fieldseek.envs import ENV_ID, FieldSeekEnv
from fieldseek.envs._common import MapperChoiceWarning
from fieldseek.experiment.metrics import classify_sources
from fieldseek.planning.base import PlanningContext, clamp_velocity

from .conftest import small_overrides


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return out, rewards


@pytest.mark.parametrize("kwargs", [{}, {"action": "discrete", "observation": "flat"}])
def test_check_env_passes_without_warnings(kwargs):
    env = gym.make(ENV_ID, overrides=small_overrides(), render_mode="rgb_array",
                   **kwargs).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_make_builds_builtins_toml_paths_and_overrides(tmp_path):
    env = gym.make(ENV_ID, scenario="paper", overrides={"robots.count": 6, "run.steps": 5})
    assert env.unwrapped.scenario.robots.count == 6
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) == {"mapping_error", "normalized_error", "coverage", "sources_found",
                         "step", "mapper"}
    toml = tmp_path / "mine.toml"
    toml.write_text('[domain]\nsize = [30, 30]\n[run]\nsteps = 4\n[robots]\nstart = [8, 8]\n'
                    '[[field.sources]]\nposition = [15, 15]\n')
    env2 = gym.make(ENV_ID, scenario=str(toml))
    assert env2.unwrapped.scenario.grid.shape == (30, 30)
    env2.reset(seed=1)
    for _ in range(4):
        *_, trunc, _ = env2.step(env2.action_space.sample())
    assert trunc


def test_same_seed_and_actions_give_identical_observations_and_rewards():
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 2)).astype(np.float32)
    a = FieldSeekEnv("paper", overrides=small_overrides())
    b = FieldSeekEnv("paper", overrides=small_overrides())
    oa, ra = rollout(a, 7, actions)
    ob, rb = rollout(b, 7, actions)
    oc, rc = rollout(a, 7, actions)  # the same env again, truth now from its cache
    assert ra == rb == rc
    for x, y, z in zip(oa, ob, oc, strict=True):
        for key in x:
            assert np.array_equal(x[key], y[key]) and np.array_equal(x[key], z[key])
    od, rd = rollout(b, 8, actions)
    assert rd != ra  # another seed, other sensor noise


def test_episode_is_the_runners_episode_and_rewards_telescope():
    env = FieldSeekEnv("paper", overrides=small_overrides())
    _, rewards = rollout(env, 3, [np.array([0.8, 0.6])] * 40)
    res = env.session.result()
    assert res.steps == 30
    e = res.normalized_error
    assert math.isclose(sum(rewards), e[0] - e[-1], rel_tol=1e-9, abs_tol=1e-12)
    np.testing.assert_allclose(rewards, e[:-1] - e[1:], rtol=0, atol=1e-15)


def test_observation_is_the_documented_features():
    env = FieldSeekEnv("paper", overrides=small_overrides(), crop=5)
    env.reset(seed=0)
    for _ in range(6):
        obs, *_ = env.step(np.array([1.0, 1.0]))
    loop, spec = env.session.loop, env.agent_spec
    row = env.session.row
    cx, cy = row[3], row[4]
    s, length = spec.value_scale, spec.gradient_length
    np.testing.assert_allclose(obs["position"], [cx / 39.0, cy / 39.0], rtol=1e-6)
    np.testing.assert_allclose(obs["filter"][:3], [loop.kf_mean[0] / s,
                                                   loop.kf_mean[1] * length / s,
                                                   loop.kf_mean[2] * length / s], rtol=1e-5)
    np.testing.assert_allclose(obs["filter"][4], np.sqrt(loop.kf_cov[1, 1]) * length / s,
                               rtol=1e-5)
    i, j = round(cx), round(cy)
    np.testing.assert_allclose(obs["map"], loop.map_state.mean[i - 2 : i + 3, j - 2 : j + 3] / s,
                               rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(obs["visited"], loop.visited.mask[i - 2 : i + 3, j - 2 : j + 3])
    assert obs["visited"][2, 2] == 1.0  # the centre is inside the view-scope


def test_crop_outside_the_domain_is_marked():
    env = FieldSeekEnv("paper", overrides=small_overrides(), crop=21)
    obs, _ = env.reset(seed=0)  # centre at (8, 8): ten nodes of the crop lie left of x = 0
    assert (obs["visited"][:2] == -1.0).all() and (obs["map"][:2] == 0.0).all()
    assert (obs["visited"][2:, 2:] >= 0.0).all()


def test_action_velocity_follows_clamp_velocity():
    sc = fs.load_scenario("paper")
    spec = AgentSpec.from_scenario(sc)
    ctx = PlanningContext(grid=sc.grid, speed=sc.robots.speed, dt=sc.field.dt,
                          margin=sc.robots.formation_radius, start=np.zeros(2),
                          scope_width=6.0, source_limit=None)
    rng = np.random.default_rng(1)
    for _ in range(300):
        a = rng.uniform(-1.5, 1.5, 2)
        centre = rng.uniform(0.0, 99.0, 2)
        unit = a / max(1.0, np.hypot(*a))
        np.testing.assert_allclose(spec.velocity(a, centre),
                                   clamp_velocity(unit * sc.robots.speed, centre, ctx),
                                   atol=1e-12)
    disc = AgentSpec.from_scenario(sc, action="discrete")
    np.testing.assert_allclose(disc.velocity(3, np.array([50.0, 50.0])), [0.0, 1.0])
    np.testing.assert_allclose(np.hypot(*COMPASS[1:].T), 1.0)
    with pytest.raises(ValueError):
        disc.velocity(9, np.array([50.0, 50.0]))
    with pytest.raises(ValueError):
        spec.velocity(np.array([np.nan, 0.0]), np.array([50.0, 50.0]))


def test_source_visits_match_the_runners_found_rule():
    sc = fs.load_scenario("advection").with_overrides(
        {"field.sources": [{"position": [30.0, 40.0], "amplitude": 5.0, "width": 5.0},
                           {"position": [60.0, 50.0], "amplitude": 0.0, "width": 5.0,
                            "emission": 0.2}]})
    tracker = SourceTracker(sc)
    rng = np.random.default_rng(2)
    wind = np.asarray(sc.field.advection)
    for _ in range(200):
        p = rng.uniform(20.0, 80.0, 2)
        step = int(rng.integers(0, 200))
        tracker.reset()
        new = tracker.visit(p, step)
        t = step * sc.field.dt
        where = tracker.starts + tracker.velocities * t
        wake = where + (wind - tracker.velocities) * t
        match = classify_sources(p[None], where, wake, tracker.radius)
        assert new == int(match.found[0])


def test_source_bonus_and_source_limit_end_the_episode():
    over = {**small_overrides(60), "planner.source_limit": 1}
    env = FieldSeekEnv("paper", overrides=over, source_bonus=5.0)
    _, info = env.reset(seed=0)
    assert info["sources_found"] == 0  # centre (8, 8), 7.2 from the source at (12, 14)
    heading = np.array([4.0, 6.0]) / np.hypot(4.0, 6.0)
    rewards = []
    for _ in range(60):  # straight at it; found within one scope width (6)
        _, r, term, trunc, info = env.step(heading)
        rewards.append(r)
        if term:
            break
    assert term and not trunc and info["sources_found"] == 1 and len(rewards) == 2
    assert 4.9 < rewards[-1] < 5.1 and abs(rewards[0]) < 0.1
    plain = FieldSeekEnv("paper", overrides=small_overrides(60))
    plain.reset(seed=0)
    for _ in range(2):
        _, r, term, *_ = plain.step(heading)
    assert not term and r == pytest.approx(rewards[-1] - 5.0, abs=1e-12)


def test_terminates_when_the_domain_is_visited():
    over = {"domain.size": [12, 12], "field.sources": [{"position": [6.0, 6.0]}],
            "robots.start": [6.0, 6.0], "robots.formation_radius": 3.0, "run.steps": 200}
    env = FieldSeekEnv("paper", overrides=over, action="discrete")
    env.reset(seed=0)
    term = False
    moves = [1, 1, 3, 3, 5, 5, 5, 5, 7, 7, 7, 7, 1, 1, 1, 1]  # a lap of the shrunk box
    for a in moves * 3:
        _, _, term, trunc, info = env.step(a)
        if term:
            break
    assert term and info["step"] < 200
    visited = env.session.loop.visited.mask
    assert visited[3:9, 3:9].all()  # the extent is 11: the shrunk box is nodes 3..8


def test_render_draws_truth_and_map():
    env = FieldSeekEnv("paper", overrides=small_overrides(), render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(np.array([1.0, 0.0]))
    frame = env.render()
    env.close()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert not np.array_equal(first, frame)
    assert FieldSeekEnv("paper", overrides=small_overrides()).render() is None


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_sync_and_async(mode):
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, scenario="paper",
                       overrides=small_overrides(6))
    obs, _ = vec.reset(seed=4)
    assert obs["map"].shape == (2, 15, 15)
    for _ in range(6):
        obs, r, term, trunc, info = vec.step(vec.action_space.sample())
    assert trunc.all() and r.shape == (2,)
    vec.close()
    single = FieldSeekEnv("paper", overrides=small_overrides(6))
    first, _ = single.reset(seed=5)
    obs, _ = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, scenario="paper",
                          overrides=small_overrides(6)).reset(seed=4)
    np.testing.assert_array_equal(obs["filter"][1], first["filter"])


def test_step_before_reset_or_after_the_end_is_refused():
    env = FieldSeekEnv("paper", overrides=small_overrides(2))
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2))
    env.reset(seed=0)
    env.step(np.zeros(2))
    env.step(np.zeros(2))
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2))


def test_the_env_reconstructs_with_the_scenarios_mapper_by_default():
    # The reward is that map's error: by default the map `fieldseek run` draws (issue 23).
    over = {**small_overrides(3), "estimation.method": "plume"}
    with warnings.catch_warnings():
        warnings.simplefilter("error", MapperChoiceWarning)
        env = FieldSeekEnv("paper", overrides=over)
    assert env.mapper_name == "plume" and env.session.mapper.name == "plume"
    _, info = env.reset(seed=0)
    assert info["mapper"] == "plume"
    assert "mapper='plume'" in repr(env)


def test_another_mapper_is_one_argument_away_and_announced():
    over = {**small_overrides(3), "estimation.method": "plume"}
    with pytest.warns(MapperChoiceWarning, match=r"method='paper'.*estimation\.method = 'plume'"):
        env = FieldSeekEnv("paper", overrides=over, method="paper")
    assert env.session.mapper.name == "paper"
    assert env.scenario.estimation.method == "paper"  # run_episode(env.scenario) matches it
    _, info = env.reset(seed=0)
    assert info["mapper"] == "paper"
