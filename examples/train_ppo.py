"""Train Stable-Baselines3 PPO on ``fieldseek/FieldSeek-v0`` and judge it beside ``proposed``.

Needs the ``rl`` extra, which ``make test`` does not install. Install PyTorch's CPU wheel
first (the default wheel pulls ~6 GB of CUDA libraries; Stable-Baselines3 then keeps the
torch it finds)::

    pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
    pip install -e ".[envs,rl]"

PPO trains and is judged on one map: the env's reward is the drop of the normalised e_M of
the mapper it reconstructs with, by default the scenario's ``estimation.method`` (the map
``fieldseek run`` draws and scores); ``--method paper`` trains ~100 times faster per step on
the paper's reconstruction, and the judging runs then use ``paper`` too. The judge prints,
for PPO and ``proposed`` on held-out seeds, the final normalised e_M and the true sources
found (the centre within one view-scope width, as the env counts them)::

    python examples/train_ppo.py --timesteps 200000 --envs 16 --out runs/ppo
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.agent.policy import register_policy
from fieldseek.envs import FieldSeekVectorEnv


def sb3_vec_env(vec: FieldSeekVectorEnv) -> Any:
    """Stable-Baselines3's ``VecEnv`` view of a Gymnasium vector env (same-step autoreset)."""
    from stable_baselines3.common.vec_env import VecEnv

    class Adapter(VecEnv):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__(vec.num_envs, vec.single_observation_space,
                             vec.single_action_space)
            self._actions: np.ndarray | None = None

        def reset(self) -> Any:
            obs, _ = vec.reset(seed=int(np.random.default_rng().integers(2**31)))
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self) -> Any:
            obs, rew, term, trunc, info = vec.step(self._actions)
            done = term | trunc
            infos = [{"TimeLimit.truncated": bool(trunc[i] and not term[i])}
                     for i in range(vec.num_envs)]
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = info["final_obs"][i]
            return obs, rew.astype(np.float32), done, infos

        def close(self) -> None:
            vec.close()

        def get_attr(self, name: str, indices: Any = None) -> list[Any]:
            return [getattr(vec, name)] * self.num_envs

        def set_attr(self, name: str, value: Any, indices: Any = None) -> None:
            setattr(vec, name, value)

        def env_method(self, name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
            return [getattr(vec, name)(*args, **kw)]

        def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
            return [False] * self.num_envs

    return Adapter()


def judge(scenario: fs.Scenario, strategy: str, seeds: list[int]) -> tuple[float, float]:
    """Mean final normalised e_M and true sources found (as the env counts them)."""
    from fieldseek.agent.features import SourceTracker

    errors, found = [], []
    for seed in seeds:
        res = fs.run_episode(scenario, strategy=strategy, seed=seed)
        tracker = SourceTracker(scenario)
        for k, centre in enumerate(res.center):
            tracker.visit(centre, k)
        errors.append(float(res.normalized_error[-1]))
        found.append(tracker.count)
    return float(np.mean(errors)), float(np.mean(found))


def main(argv: list[str] | None = None) -> dict[str, tuple[float, float]]:
    """Train PPO, save it, and judge it and ``proposed`` on held-out seeds, on one map."""
    from stable_baselines3 import PPO

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--method", default=None,
                   help="mapper to train and judge on (default: the scenario's)")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--held-out", type=int, default=10, help="seeds to judge on")
    p.add_argument("--out", type=Path, default=Path("runs/ppo"))
    args = p.parse_args(argv)
    scenario = fs.load_scenario(args.scenario)
    if args.method is not None:  # in the scenario: the env and the judging runs both use it
        scenario = scenario.with_overrides({"estimation.method": args.method})
    vec = FieldSeekVectorEnv(args.envs, scenario, observation="flat",
                             autoreset_mode="same_step")
    print(f"training on {vec!r}")
    model = PPO("MlpPolicy", sb3_vec_env(vec), n_steps=256, batch_size=1024, verbose=1)
    model.learn(total_timesteps=args.timesteps)
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "ppo_fieldseek")

    def policy(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    register_policy("ppo", policy, scenario, layout="flat")
    held_out = list(range(10_000, 10_000 + args.held_out))
    out = {name: judge(scenario, name, held_out) for name in ("ppo", "proposed")}
    for name, (err, found) in out.items():
        print(f"{name}: final normalised e_M {err:.4f}, true sources found {found:.2f} of "
              f"{len(scenario.field.sources)} (mapper {scenario.estimation.method}, "
              f"{len(held_out)} held-out seeds)")
    return out


if __name__ == "__main__":
    main()
