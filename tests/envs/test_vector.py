import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import fieldseek as fs
from fieldseek.envs import ENV_ID, FieldSeekEnv, FieldSeekVectorEnv
from fieldseek.envs._common import MapperChoiceWarning
from fieldseek.estimation.paper.mapper import PaperMapper

from .conftest import small_overrides


def singles_step(envs, done, actions, mode):
    """What SyncVectorEnv does with the single envs, for one step."""
    out = []
    for i, env in enumerate(envs):
        if done[i] and mode == AutoresetMode.NEXT_STEP:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info, None))
            continue
        obs, r, term, trunc, info = env.step(actions[i])
        final = None
        if (term or trunc) and mode == AutoresetMode.SAME_STEP:
            final = obs
            obs, info = env.reset()
        out.append((obs, r, term, trunc, info, final))
    return out


def assert_batch_equals(obs, rew, term, trunc, info, expected):
    for i, (o, r, te, tr, inf, _) in enumerate(expected):
        for key in o:
            assert np.array_equal(obs[key][i], o[key]), (i, key)
        assert rew[i] == r and term[i] == te and trunc[i] == tr, i
        for key in ("mapping_error", "coverage", "sources_found", "step"):
            assert info[key][i] == inf[key], (i, key)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("extra", [{}, {"robots.failure_step": 5, "robots.dropout": 0.2,
                                        "robots.count": 5}])
def test_batch_equals_single_envs_with_the_same_seeds_and_actions(mode, extra):
    over = {**small_overrides(9), **extra}
    b = 3
    vec = FieldSeekVectorEnv(b, "paper", overrides=over, autoreset_mode=mode)
    assert vec.compiled
    envs = [FieldSeekEnv("paper", overrides=over) for _ in range(b)]
    obs, info = vec.reset(seed=11)
    for i, env in enumerate(envs):
        o, inf = env.reset(seed=11 + i)
        for key in o:
            assert np.array_equal(obs[key][i], o[key])
    rng = np.random.default_rng(0)
    done = np.zeros(b, dtype=bool)
    ended = 0
    for _ in range(25):  # two episodes and a half: autoresets on the way
        actions = rng.uniform(-1, 1, (b, 2)).astype(np.float32)
        got = vec.step(actions)
        expected = singles_step(envs, done, actions, mode)
        assert_batch_equals(*got, expected)
        if mode == AutoresetMode.SAME_STEP and (got[2] | got[3]).any():
            ended += 1
            for i, e in enumerate(expected):
                if e[5] is not None:
                    for key in e[5]:
                        assert np.array_equal(got[4]["final_obs"][i][key], e[5][key])
        done = np.array([e[2] or e[3] for e in expected])
    assert mode != AutoresetMode.SAME_STEP or ended == 2


def test_disabled_autoreset_resets_the_masked_slots():
    over = small_overrides(4)
    vec = FieldSeekVectorEnv(2, "paper", overrides=over, autoreset_mode="disabled")
    env = FieldSeekEnv("paper", overrides=over)
    vec.reset(seed=[3, 9])
    for _ in range(4):
        _, _, _, trunc, _ = vec.step(np.zeros((2, 2)))
    assert trunc.all()
    with pytest.raises(RuntimeError):
        vec.step(np.zeros((2, 2)))
    obs, info = vec.reset(seed=[None, 9], options={"reset_mask": np.array([False, True])})
    expected, _ = env.reset(seed=9)
    np.testing.assert_array_equal(obs["map"][1], expected["map"])
    assert info["step"][1] == 0 and info["_step"].tolist() == [False, True]


def test_make_vec_builds_the_native_batched_env():
    vec = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point",
                       scenario="paper", overrides=small_overrides(5), action="discrete",
                       observation="flat")
    assert isinstance(vec.unwrapped, FieldSeekVectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 8 + 2 * 15 * 15) and obs.dtype == np.float32
    assert vec.observation_space.contains(obs)
    for _ in range(5):
        obs, r, term, trunc, _ = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs)
    assert trunc.all()


def test_a_mapper_without_the_compiled_path_falls_back_to_single_envs(monkeypatch):
    class OtherPaper(PaperMapper):  # its own update: the compiled fill is not its numerics
        def update(self, state, readings, ctx):
            return super().update(state, readings, ctx)

    class SamePaper(PaperMapper):  # the paper's update and forecast: the fast path holds
        pass

    assert OtherPaper().fused_fill() is None and SamePaper().fused_fill() is not None
    fs.register_mapper("other-paper", lambda options: OtherPaper())
    over = small_overrides(6)
    fast = FieldSeekVectorEnv(2, "paper", overrides=over)
    with pytest.warns(MapperChoiceWarning, match="other-paper"):
        slow = FieldSeekVectorEnv(2, "paper", overrides=over, method="other-paper")
    assert slow.mapper_name == "other-paper" and "mapper='other-paper'" in repr(slow)
    assert fast.compiled and not slow.compiled
    a, _ = fast.reset(seed=1)
    b, _ = slow.reset(seed=1)
    rng = np.random.default_rng(3)
    for _ in range(8):
        act = rng.uniform(-1, 1, (2, 2))
        a, ra, ta, tra, _ = fast.step(act)
        b, rb, tb, trb, _ = slow.step(act)
        np.testing.assert_allclose(ra, rb, atol=1e-12)
        np.testing.assert_array_equal(tra, trb)
        np.testing.assert_allclose(a["map"], b["map"], atol=1e-6)


def test_the_batch_shares_one_truth_and_renders():
    vec = FieldSeekVectorEnv(3, "paper", overrides=small_overrides(5), render_mode="rgb_array")
    vec.reset(seed=0)
    for _ in range(3):
        vec.step(np.ones((3, 2)))
    assert vec._truth.computed == 4  # steps 0..3, once for all three episodes
    frames = vec.render()
    assert len(frames) == 3 and frames[0].ndim == 3
    vec.close()


def test_a_non_finite_truth_stops_the_batch_with_the_runners_error():
    vec = FieldSeekVectorEnv(2, "paper", overrides=small_overrides(5))
    vec.reset(seed=0)
    vec._truth.at(1)[20, 20] = np.inf  # corrupt the shared step 1
    with pytest.raises(fs.EpisodeError, match="true field became non-finite at step 1"):
        vec.step(np.zeros((2, 2)))


def test_two_threads_give_the_same_batch():
    over = small_overrides(6)
    one = FieldSeekVectorEnv(4, "paper", overrides=over)
    two = FieldSeekVectorEnv(4, "paper", overrides=over, threads=2)
    a, _ = one.reset(seed=2)
    b, _ = two.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(8):
        act = rng.uniform(-1, 1, (4, 2))
        a, ra, *_ = one.step(act)
        b, rb, *_ = two.step(act)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(a["map"], b["map"])


@pytest.mark.parametrize("extra", [{"robots.sensing": "camera", "robots.camera_half_width": 2.0},
                                   {"robots.outlier_rate": 0.1, "robots.burst_dropout": 0.2}])
def test_cameras_and_faults_step_single_envs_with_the_same_results(extra):
    # Their state is per episode: the batched env steps B single envs instead of one kernel.
    over = {**small_overrides(6), **extra}
    vec = FieldSeekVectorEnv(2, "paper", overrides=over)
    assert not vec.compiled
    envs = [FieldSeekEnv("paper", overrides=over) for _ in range(2)]
    vec.reset(seed=3)
    for i, env in enumerate(envs):
        env.reset(seed=3 + i)
    rng = np.random.default_rng(1)
    done = np.zeros(2, dtype=bool)
    for _ in range(8):
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        got = vec.step(actions)
        expected = singles_step(envs, done, actions, AutoresetMode.NEXT_STEP)
        assert_batch_equals(*got, expected)
        done = np.array([e[2] or e[3] for e in expected])


def test_the_batched_kernel_keeps_each_slots_frozen_sensor_memory():
    over = small_overrides(6)
    vec = FieldSeekVectorEnv(2, "paper", overrides=over)
    assert vec.compiled
    vec.reset(seed=0)
    vec.step(np.zeros((2, 2), dtype=np.float32))
    for b in range(2):  # the loops read the slot's memory, which the kernel writes
        health = vec._sessions[b].loop.health
        assert np.shares_memory(health.previous, vec._health.previous[b])
    assert np.isfinite(vec._health.previous).all()
