"""Issue 23's reward check: in the default env, loitering at one source must score badly.

Run: ``.venv/bin/python benchmarks/env_reward.py --out D [--seeds 5] [--scenario paper]
[--methods default,paper]``.

For each mapper (``default``: the env's default, the scenario's ``estimation.method``) and
seed it runs two policies through ``FieldSeekEnv``:

* **loiter**: a scripted policy that drives at v_c to the true source nearest the start
  (where the wind has carried it, for a drifting plume) and then stays on it;
* **proposed**: the paper's planner, its commands fed to the env as actions (its
  observation is the env's session's, the runner's loop step for step).

It prints each policy's final normalised e_M (``info["normalized_error"]``, the quantity the
reward is the drop of), its summed reward and the true sources found (``info``), and the
ratio loiter / proposed of the mean final error, which issue 23 asks to be >= 5 in the
default env. The table goes to ``D/env_reward.md``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from fieldseek.envs import FieldSeekEnv
from fieldseek.experiment import step_kernels as sk

#: Within this many step lengths of its target the loiterer stands still.
HOLD_STEPS = 1.0


def nearest_source(env: FieldSeekEnv, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position at step 0 and drift velocity of the true source nearest ``start``."""
    sc = env.scenario
    pos = np.array([s.position for s in sc.field.sources], dtype=np.float64)
    emits = np.array([s.emission > 0.0 for s in sc.field.sources])
    wind = np.asarray(sc.field.advection, dtype=np.float64)
    i = int(np.argmin(np.hypot(*(pos - start).T)))
    return pos[i], np.zeros(2) if emits[i] else wind


def loiter(env: FieldSeekEnv, seed: int) -> tuple[float, float, int]:
    """Final normalised e_M, summed reward and true sources found of the loiterer."""
    _, info = env.reset(seed=seed)
    s = env.session
    speed, dt = env.scenario.robots.speed, env.scenario.field.dt
    centre = s.row[sk.CENTRE_X : sk.CENTRE_Y + 1].copy()
    target0, drift = nearest_source(env, centre)
    total, done = 0.0, False
    while not done:
        centre = s.row[sk.CENTRE_X : sk.CENTRE_Y + 1]
        offset = target0 + drift * (s.k * dt) - centre
        dist = math.hypot(*offset)
        action = (np.zeros(2) if dist <= HOLD_STEPS * speed * dt
                  else offset / dist * min(1.0, dist / (speed * dt)))
        _, r, term, trunc, info = env.step(action.astype(np.float32))
        total += r
        done = term or trunc
    return float(info["normalized_error"]), total, int(info["sources_found"])


def proposed(env: FieldSeekEnv, seed: int) -> tuple[float, float, int]:
    """The same figures for ``proposed`` driving the env's session (its map, its metrics).

    The env's ``step`` returns the agent's features, not the planner's observation, so the
    planner drives ``env.session`` (the loop ``env.step`` steps); the summed reward is then
    the first step's normalised error minus the last one's, as the env's rewards sum to
    (no source bonus in this benchmark), and the sources found are counted as the env does.
    """
    s = env.session
    obs = s.reset(seed)
    env.sources.reset()
    env.sources.visit(obs.centre, s.k)
    first = float(s.row[sk.NORMALIZED_ERROR])
    planner = env.scenario.planner.planner
    rng = np.random.default_rng(seed)
    ctx = s.context
    state = planner.init(ctx, rng)
    while not s.at_budget:
        state, cmd = planner.step(state, obs, ctx, rng)
        if cmd.done:
            break
        obs = s.step(np.asarray(cmd.velocity, dtype=np.float64))
        env.sources.visit(obs.centre, s.k)
    last = float(s.row[sk.NORMALIZED_ERROR])
    return last, first - last, int(env.sources.count)


def main() -> None:
    """Run both policies per mapper and seed; print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the table")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--methods", default="default,paper",
                        help="mappers, 'default' being the env's default")
    args = parser.parse_args()
    lines = ["| mapper | policy | final normalised e_M mean | summed reward mean "
             "| true sources found mean |", "|---|---|---|---|---|"]
    ratios = []
    for method in args.methods.split(","):
        env = FieldSeekEnv(args.scenario, method=None if method == "default" else method)
        rows = {"loiter": [loiter(env, s) for s in range(args.seeds)],
                "proposed": [proposed(env, s) for s in range(args.seeds)]}
        for name, got in rows.items():
            err, rew, found = (np.mean(col) for col in zip(*got, strict=True))
            lines.append(f"| {env.mapper_name} | {name} | {err:.4f} | {rew:.4f} | {found:.2f} |")
        ratio = np.mean([r[0] for r in rows["loiter"]]) / np.mean([r[0] for r in rows["proposed"]])
        ratios.append(f"{env.mapper_name}: loiter / proposed final normalised e_M = {ratio:.1f}")
    table = "\n".join(lines + [""] + ratios)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "env_reward.md").write_text(table + "\n")


if __name__ == "__main__":
    main()
