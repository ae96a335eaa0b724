import importlib.util
from pathlib import Path

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.agent.policy import PolicyPlanner, register_policy
from fieldseek.envs import FieldSeekEnv
from fieldseek.studies.compare import compare_strategies

from .conftest import small_overrides

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def steering(obs):
    """A deterministic policy that uses every observation entry (so a wrong one shows)."""
    f, p = obs["filter"], obs["position"]
    unseen = (obs["visited"] == 0).mean() - obs["map"].mean()
    return np.array([np.tanh(f[1] + 0.5 - p[0] + unseen), np.tanh(f[2] + 0.3 - p[1] + f[3])],
                    dtype=np.float32)


@pytest.mark.parametrize("extra", [{}, {"robots.failure_step": 6, "robots.dropout": 0.2}])
def test_policy_planner_runs_the_envs_episode(extra):
    over = {**small_overrides(25), **extra}
    env = FieldSeekEnv("paper", overrides=over, crop=7)
    obs, _ = env.reset(seed=4)
    rewards = []
    while True:
        obs, r, term, trunc, _ = env.step(steering(obs))
        rewards.append(r)
        if term or trunc:
            break
    sc = env.scenario
    res = fs.run_episode(sc, planner=PolicyPlanner(steering, env.agent_spec),
                         seed=4)  # env.scenario names the env's mapper
    ref = env.session.result()
    np.testing.assert_array_equal(res.center, ref.center)
    np.testing.assert_array_equal(res.mapping_error, ref.mapping_error)
    e = res.normalized_error
    np.testing.assert_allclose(rewards, e[:-1] - e[1:], rtol=0, atol=1e-15)
    assert res.strategy == "policy" and set(res.mode) == {"policy"}


def test_policy_planner_ends_where_the_env_terminates():
    over = {"domain.size": [12, 12], "field.sources": [{"position": [6.0, 6.0]}],
            "robots.start": [6.0, 6.0], "run.steps": 200}
    env = FieldSeekEnv("paper", overrides=over, action="discrete")
    moves = iter([1, 1, 3, 3, 5, 5, 5, 5, 7, 7, 7, 7, 1, 1, 1, 1] * 3)
    planner = PolicyPlanner(lambda obs: next(moves), env.agent_spec)
    res = fs.run_episode(env.scenario, planner=planner, seed=0)
    assert res.steps < 200 and "unvisited" in res.end_reason


def test_a_registered_policy_is_judged_by_compare(monkeypatch):
    from fieldseek.planning import registry

    # register in a copy of the table, so no other test sees the name
    monkeypatch.setattr(registry.STRATEGIES, "_methods", dict(registry.STRATEGIES._table()))
    sc = fs.load_scenario("paper").with_overrides(small_overrides(15))
    register_policy("east", lambda obs: np.array([1.0, 0.0]), sc)
    doc = compare_strategies(sc, ["east", "random"], [0, 1])
    assert set(doc["strategies"]) == {"east", "random"}
    assert "east - random" in doc["paired"]
    with pytest.raises(ValueError):
        register_policy("nothing", lambda obs: None)


def test_a_registered_policy_runs_in_a_sweep(monkeypatch, tmp_path):
    from fieldseek.planning import registry
    from fieldseek.studies.sweep import sweep_from_dict
    from fieldseek.studies.sweep_runs import iter_records, run_sweep

    monkeypatch.setattr(registry.STRATEGIES, "_methods", dict(registry.STRATEGIES._table()))
    sc = fs.load_scenario("paper").with_overrides(small_overrides(10))
    register_policy("north", lambda obs: np.array([0.0, 1.0]), sc)
    sweep = sweep_from_dict({"scenario": "paper", "seeds": 2,
                             "overrides": small_overrides(10),
                             "axes": {"planner.strategy": ["north", "lawnmower"]}})
    outcome = run_sweep(sweep, tmp_path, progress=False)
    records = [r for _, r in iter_records(tmp_path, sweep)]
    assert len(records) == 4 and all(r is not None for r in records)
    assert outcome.failed == 0 and {r["status"] for r in records} == {"ok"}, records[0]
    assert {r["strategy"] for r in records} == {"north", "lawnmower"}


def test_the_cem_example_learns():
    spec = importlib.util.spec_from_file_location("cem_example", EXAMPLES / "cem_linear_policy.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main(["--steps", "40", "--iterations", "4", "--population", "10",
                       "--seeds", "1", "--held-out", "3", "--quiet"])
    assert out["trained_error"] < out["initial_error"] - 0.02
    assert out["history"][-1] > out["history"][0]
    assert out["seconds"] > 0  # reported; its speed is a benchmark's business, not a test's
