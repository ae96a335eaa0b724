"""The learning envs' contracts with every reward term on (issue 26): the multi-agent and
batched envs against the single env and against the error's drop plus the source bonus (paid
once per source), and every observation entry against its definition."""

import numpy as np
import pytest

from fieldseek.envs import FieldSeekEnv, FieldSeekVectorEnv, parallel_env

from .conftest import small_overrides

BONUS = 5.0
SOURCES = (np.array([12.0, 14.0]), np.array([30.0, 28.0]))  # small_overrides' sources


def _towards_sources(centre, found):
    """A unit action towards the first source not yet found (both are met within 25 steps)."""
    d = SOURCES[min(found, 1)] - centre
    return d / max(float(np.hypot(*d)), 1e-9)


def test_single_env_rewards_are_the_errors_drop_plus_the_bonus_once_per_source():
    env = FieldSeekEnv("paper", overrides=small_overrides(30), source_bonus=BONUS)
    _, info = env.reset(seed=0)
    errors, found, rewards = [info["normalized_error"]], [info["sources_found"]], []
    for _ in range(30):
        _, r, term, trunc, info = env.step(_towards_sources(env.session.row[3:5], found[-1]))
        errors.append(info["normalized_error"])
        found.append(info["sources_found"])
        rewards.append(r)
        if term or trunc:
            break
    assert found[-1] == 2  # both bonuses paid in this episode
    drops = -np.diff(errors) + BONUS * np.diff(found)
    np.testing.assert_allclose(rewards, drops, rtol=0, atol=1e-12)


def test_multi_agent_rewards_sum_to_the_errors_drop_and_the_bonuses():
    env = parallel_env(scenario="paper", overrides=small_overrides(30), source_bonus=BONUS)
    _, infos = env.reset(seed=0)
    first = infos["robot_0"]["normalized_error"]
    total = {a: 0.0 for a in env.possible_agents}
    last = infos["robot_0"]
    prev_error, prev_found = first, last["sources_found"]
    while env.agents:
        a = _towards_sources(env.session.row[3:5], last["sources_found"])
        _, rew, _, _, infos = env.step({name: a for name in env.agents})
        last = next(iter(infos.values()))
        step_drop = prev_error - last["normalized_error"] + BONUS * (
            last["sources_found"] - prev_found)
        for name, r in rew.items():
            assert r == pytest.approx(step_drop, abs=1e-12)  # the team's reward, every agent
            total[name] += r
        prev_error, prev_found = last["normalized_error"], last["sources_found"]
    assert last["sources_found"] == 2
    expect = first - last["normalized_error"] + BONUS * 2
    for name in env.possible_agents:
        assert total[name] == pytest.approx(expect, abs=1e-10)


@pytest.mark.slow
def test_the_batch_pays_each_source_once_and_equals_single_envs_with_the_bonus_on():
    over = small_overrides(30)
    b = 2
    vec = FieldSeekVectorEnv(b, "paper", overrides=over, source_bonus=BONUS,
                             autoreset_mode="disabled")
    assert vec.compiled
    envs = [FieldSeekEnv("paper", overrides=over, source_bonus=BONUS) for _ in range(b)]
    vec.reset(seed=[5, 6])
    infos = [env.reset(seed=5 + i)[1] for i, env in enumerate(envs)]
    first = [inf["normalized_error"] for inf in infos]
    totals = np.zeros(b)
    for _ in range(30):
        acts = np.array([_towards_sources(env.session.row[3:5], infos[i]["sources_found"])
                         for i, env in enumerate(envs)], dtype=np.float32)
        obs, rew, term, trunc, _ = vec.step(acts)
        for i, env in enumerate(envs):
            o, r, te, tr, infos[i] = env.step(acts[i])
            assert rew[i] == pytest.approx(r, abs=1e-12), i
            assert (bool(term[i]), bool(trunc[i])) == (te, tr)
            for key in o:
                np.testing.assert_array_equal(obs[key][i], o[key])
        totals += rew
        if (term | trunc).all():
            break
    assert [inf["sources_found"] for inf in infos] == [2, 2]
    for i in range(b):
        expect = first[i] - infos[i]["normalized_error"] + BONUS * 2
        assert totals[i] == pytest.approx(expect, abs=1e-10)


@pytest.mark.parametrize("batched", [False, True])
def test_every_filter_entry_is_its_definition(batched):
    over = small_overrides(12)
    env = FieldSeekEnv("paper", overrides=over, crop=5)
    env.reset(seed=2)
    if batched:
        vec = FieldSeekVectorEnv(1, "paper", overrides=over, crop=5)
        vec.reset(seed=2)
    for k in range(7):
        a = np.array([0.8, 0.6 if k % 2 else -0.3], dtype=np.float32)
        obs, *_ = env.step(a)
        if batched:
            got, *_ = vec.step(a[None])
            got = {key: v[0] for key, v in got.items()}
        else:
            got = obs
    loop, spec = env.session.loop, env.agent_spec
    s, length, c = spec.value_scale, spec.gradient_length, spec.clip
    cov = loop.kf_cov
    expect = np.clip([loop.kf_mean[0] / s, loop.kf_mean[1] * length / s,
                      loop.kf_mean[2] * length / s, np.sqrt(cov[0, 0]) / s,
                      np.sqrt(cov[1, 1]) * length / s, np.sqrt(cov[2, 2]) * length / s],
                     [-c, -c, -c, 0, 0, 0], c)
    # the two gradient σ differ at this point (else an axis swap would not show)
    assert abs(expect[4] - expect[5]) > 1e-3 * max(expect[4], expect[5])
    np.testing.assert_allclose(got["filter"], expect, rtol=2e-6, atol=1e-7)
    row = env.session.row
    lx, ly = env.scenario.grid.extent
    np.testing.assert_allclose(got["position"], [row[3] / lx, row[4] / ly], rtol=1e-6)
    i, j = round(row[3]), round(row[4])
    np.testing.assert_allclose(got["map"], np.clip(loop.map_state.mean[i - 2:i + 3, j - 2:j + 3]
                                                   / s, -c, c), rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(got["visited"], loop.visited.mask[i - 2:i + 3, j - 2:j + 3])
