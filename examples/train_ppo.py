"""Train Stable-Baselines3 PPO on ``fieldseek/FieldSeek-v0`` and judge it beside ``proposed``.

Needs the ``rl`` extra (``pip install -e ".[envs,rl]"``: Stable-Baselines3 and PyTorch),
which ``make test`` does not install. The native batched environment feeds PPO through
SB3's ``VecEnv`` adapter below; the trained policy goes back into a study as a planner::

    python examples/train_ppo.py --timesteps 200000 --envs 16 --out runs/ppo
    fieldseek compare ...  # after register_policy (see the end of main)
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.agent.policy import register_policy
from fieldseek.envs import FieldSeekVectorEnv
from fieldseek.studies.compare import compare_strategies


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


def main(argv: list[str] | None = None) -> None:
    """Train PPO, save it, and compare it with proposed and random on 10 seeds."""
    from stable_baselines3 import PPO

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--out", type=Path, default=Path("runs/ppo"))
    args = p.parse_args(argv)
    scenario = fs.load_scenario(args.scenario)
    vec = FieldSeekVectorEnv(args.envs, scenario, observation="flat",
                             autoreset_mode="same_step")
    model = PPO("MlpPolicy", sb3_vec_env(vec), n_steps=256, batch_size=1024, verbose=1)
    model.learn(total_timesteps=args.timesteps)
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "ppo_fieldseek")

    def policy(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    register_policy("ppo", policy, scenario, layout="flat")
    doc = compare_strategies(scenario, ["ppo", "proposed", "random"], list(range(10)))
    for name, entry in doc["strategies"].items():
        print(f"{name}: final e_M {entry['final_mapping_error']['mean']:.1f}")


if __name__ == "__main__":
    main()
