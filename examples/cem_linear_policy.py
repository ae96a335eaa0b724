"""Cross-entropy search over a small linear policy on ``fieldseek/FieldSeek-v0`` (numpy only).

The policy maps the observation's ``"filter"`` and ``"position"`` entries (8 numbers) and a
bias to the action through one 2 × 9 matrix: ``a = tanh(W [f; 1])``, the centre velocity
as a fraction of v_c. Each iteration draws a population of matrices from a Gaussian, runs
every one on a few seeds at once in the native batched environment (one slot per candidate
and seed), keeps the elite fraction by return (the drop of the normalised mapping error over
the episode) and refits the Gaussian to them. The starting mean is W = 0 (stay put).

The trained policy is then judged as a planner (``PolicyPlanner``) by ``run_episode`` on
held-out seeds against the starting one, and can be registered for ``fieldseek compare``::

    python examples/cem_linear_policy.py --iterations 12 --population 24
    python examples/cem_linear_policy.py --steps 60 --compare   # + proposed and random

A run of the defaults takes well under two minutes on one core.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

import fieldseek as fs
from fieldseek.agent.features import AgentSpec
from fieldseek.agent.policy import PolicyPlanner, register_policy
from fieldseek.envs import FieldSeekVectorEnv

#: Inputs of the policy: the six filter features, the two position features and a bias.
INPUTS = 9


@dataclass(frozen=True)
class LinearPolicy:
    """``a = tanh(W [filter; position; 1])``; ``W`` of shape (2, 9)."""

    weights: np.ndarray

    def __call__(self, obs: dict) -> np.ndarray:
        """The action of one observation (a dict of the env's layout)."""
        x = np.concatenate([obs["filter"], obs["position"], [1.0]])
        return np.tanh(self.weights @ x)


def batch_actions(weights: np.ndarray, obs: dict) -> np.ndarray:
    """Actions of B policies (weights (B, 2, 9)) on a batch of observations."""
    x = np.concatenate([obs["filter"], obs["position"], np.ones((len(weights), 1))], axis=1)
    return np.tanh(np.einsum("bij,bj->bi", weights, x))


def evaluate(vec: FieldSeekVectorEnv, weights: np.ndarray, seed: int) -> np.ndarray:
    """Return of each slot's policy over its first episode from ``reset(seed=seed)``."""
    obs, _ = vec.reset(seed=seed)
    total = np.zeros(vec.num_envs)
    running = np.ones(vec.num_envs, dtype=bool)
    while running.any():
        obs, reward, term, trunc, _ = vec.step(batch_actions(weights, obs))
        total += np.where(running, reward, 0.0)  # a slot that ended has started another
        running &= ~(term | trunc)
    return total


def train(scenario: fs.Scenario, *, iterations: int = 10, population: int = 24,
          seeds: int = 2, elite: float = 0.25, sigma: float = 1.0,
          rng_seed: int = 0, verbose: bool = True) -> tuple[LinearPolicy, list[float]]:
    """Cross-entropy search; return the final mean policy and the elite mean per iteration."""
    rng = np.random.default_rng(rng_seed)
    mean = np.zeros((2, INPUTS))
    std = np.full((2, INPUTS), sigma)
    n_elite = max(2, int(round(elite * population)))
    vec = FieldSeekVectorEnv(population * seeds, scenario)
    history = []
    for it in range(iterations):
        cand = mean + std * rng.standard_normal((population, 2, INPUTS))
        weights = np.repeat(cand, seeds, axis=0)  # slot = candidate x seed
        returns = evaluate(vec, weights, seed=1000 * it).reshape(population, seeds).mean(1)
        best = np.argsort(returns)[::-1][:n_elite]
        mean = cand[best].mean(axis=0)
        std = cand[best].std(axis=0) + 0.05
        history.append(float(returns[best].mean()))
        if verbose:
            print(f"iteration {it}: elite return {history[-1]:.4f}, best {returns.max():.4f}")
    return LinearPolicy(mean), history


def judge(scenario: fs.Scenario, policy: LinearPolicy, seeds: list[int]) -> float:
    """Mean final normalised mapping error of the policy as a planner on ``seeds``."""
    planner = PolicyPlanner(policy, AgentSpec.from_scenario(scenario), name="cem")
    errs = [fs.run_episode(scenario, planner=planner, seed=s).normalized_error[-1]
            for s in seeds]
    return float(np.mean(errs))


def main(argv: list[str] | None = None) -> dict:
    """Train, judge on held-out seeds, optionally compare; return the figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--steps", type=int, default=80, help="episode budget")
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--population", type=int, default=24)
    p.add_argument("--seeds", type=int, default=2, help="training seeds per candidate")
    p.add_argument("--held-out", type=int, default=4, help="seeds to judge on")
    p.add_argument("--compare", action="store_true", help="also run fieldseek compare")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    # The paper's (compiled) reconstruction, named in the scenario: the batched env
    # reconstructs with the scenario's mapper, so the policy is judged with the map it was
    # trained on.
    scenario = fs.load_scenario(args.scenario).with_overrides({"run.steps": args.steps,
                                                              "estimation.method": "paper"})
    start = time.perf_counter()
    policy, history = train(scenario, iterations=args.iterations, population=args.population,
                            seeds=args.seeds, verbose=not args.quiet)
    held_out = list(range(10_000, 10_000 + args.held_out))
    initial = judge(scenario, LinearPolicy(np.zeros((2, INPUTS))), held_out)
    trained = judge(scenario, policy, held_out)
    proposed = float(np.mean([fs.run_episode(scenario, strategy="proposed", seed=s)
                              .normalized_error[-1] for s in held_out]))
    out = {"initial_error": initial, "trained_error": trained, "proposed_error": proposed,
           "history": history, "seconds": time.perf_counter() - start,
           "weights": policy.weights.tolist()}
    if not args.quiet:
        print(f"held-out final normalised e_M: initial {initial:.4f}, trained {trained:.4f}, "
              f"proposed {proposed:.4f} ({out['seconds']:.1f} s)")
    if args.compare:
        from fieldseek.studies.compare import compare_strategies

        register_policy("cem", policy, scenario)
        doc = compare_strategies(scenario, ["cem", "proposed", "random"], held_out)
        for name, entry in doc["strategies"].items():
            print(f"{name}: final e_M {entry['final_mapping_error']['mean']:.1f}")
    return out


if __name__ == "__main__":
    main()
