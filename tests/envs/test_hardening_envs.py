"""The learning environments refuse bad arguments and actions with messages naming them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fieldseek as fs
from fieldseek.envs import FieldSeekEnv, parallel_env

from .conftest import small_overrides


@pytest.fixture(scope="module")
def env():
    e = FieldSeekEnv("paper", overrides=small_overrides(6))
    e.reset(seed=1)
    return e


@pytest.fixture(scope="module")
def discrete():
    e = FieldSeekEnv("paper", overrides=small_overrides(6), action="discrete")
    e.reset(seed=1)
    return e


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"source_bonus": float("nan")}, ValueError, r"^source_bonus=nan: must be a finite"),
    ({"source_bonus": "1"}, TypeError, r"^source_bonus='1': must be a real number"),
    ({"value_scale": float("inf")}, ValueError, r"^value_scale = inf: must be a finite"),
    ({"crop": 99999}, ValueError, r"^crop = 99999: must be an odd number of nodes >= 1 and "
                                  r"<= 81"),
    ({"crop": 5.0}, TypeError, r"^crop = 5\.0: must be an integer"),
    ({"steps": 2.5}, fs.ScenarioError, r"^run\.steps = 2\.5: must be an integer"),
    ({"render_mode": "human"}, ValueError, r"^render_mode='human': expected None or "
                                           r"'rgb_array'"),
])
def test_bad_constructor_arguments_are_refused_naming_them(kwargs, error, match):
    with pytest.raises(error, match=match):
        FieldSeekEnv("paper", overrides=small_overrides(6), **kwargs)


@pytest.mark.parametrize("kwargs", [{"source_bonus": float("inf")}, {"render_mode": "human"},
                                    {"steps": 1.5}])
def test_the_parallel_env_refuses_them_too(kwargs):
    with pytest.raises((ValueError, TypeError)):
        parallel_env(scenario="paper", overrides=small_overrides(6), **kwargs)


@pytest.mark.parametrize("seed", [2**64, 2**63, -1, 1.5])
def test_a_reset_seed_outside_what_a_run_stores_is_refused(env, seed):
    with pytest.raises(fs.ScenarioError, match=r"^run\.seed = "):
        env.reset(seed=seed)
    with pytest.raises(fs.ScenarioError, match=r"^run\.seed = "):
        parallel_env(scenario="paper", overrides=small_overrides(6)).reset(seed=seed)


@settings(max_examples=40, deadline=None)
@given(st.one_of(st.floats(allow_nan=True), st.complex_numbers(), st.text(max_size=3),
                 st.integers(min_value=-5, max_value=20)))
def test_a_discrete_action_is_one_integer_index(discrete, action):
    discrete.reset(seed=1)
    if isinstance(action, int) and 0 <= action <= 8:
        discrete.step(action)
        discrete.step(np.int64(action))
        return
    error = ValueError if isinstance(action, int) else TypeError
    with pytest.raises(error, match="discrete action"):
        discrete.step(action)


@pytest.mark.parametrize("action", [np.array([1 + 1j, 0]), ["a", "b"],
                                    np.array(["2020-01-01", "2020-01-02"],
                                             dtype="datetime64[D]")])
def test_a_continuous_action_holds_real_numbers(env, action):
    env.reset(seed=1)
    with pytest.raises(TypeError, match="must hold real numbers"):
        env.step(action)


def test_parallel_actions_must_be_a_dict_of_real_pairs():
    env = parallel_env(scenario="paper", overrides=small_overrides(6))
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"^actions: expected a dict of agent name -> action, "
                                        r"got list"):
        env.step([[0.1, 0.0]] * len(env.agents))
    with pytest.raises(TypeError, match=r"action of robot_0 .* must hold real numbers"):
        env.step({"robot_0": np.array([1j, 0])})
    obs, *_ = env.step({"robot_0": [0.5, 0.0]})
    assert set(obs) == set(env.possible_agents)
