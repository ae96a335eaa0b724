"""Throughput of the Gymnasium environments on ``paper`` (ratios measured in one run).

Run: ``.venv/bin/python benchmarks/bench_envs.py [--rounds 5] [--batch 64]``.

Candidates are timed in interleaved rounds (each round runs every candidate once), so that a
busy machine slows them alike; the best and the median round are printed, and the ratios are
of the best rounds. Targets: the single env at >= 20,000 steps/s; the native batched env at
B = 64 >= 2x ``make_vec(..., "sync")`` with the same B and >= 50,000 env steps/s in all (two
numba threads allowed); ``reset`` <= 1 ms after the first. Random actions, drawn beforehand.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import fieldseek.envs  # noqa: F401  (registers the id)
from fieldseek.envs import ENV_ID, FieldSeekEnv, FieldSeekVectorEnv


def single_env(env: gym.Env, steps: int, actions: np.ndarray) -> Callable[[], int]:
    def run() -> int:
        env.reset(seed=0)
        for k in range(steps):
            _, _, term, trunc, _ = env.step(actions[k % len(actions)])
            if term or trunc:
                env.reset()
        return steps

    return run


def vector_env(vec: gym.vector.VectorEnv, steps: int, actions: np.ndarray,
               threads: int | None = None) -> Callable[[], int]:
    def run() -> int:
        if threads is not None:
            vec.unwrapped.threads = threads
        vec.reset(seed=0)
        for k in range(steps):
            vec.step(actions[k % len(actions)])
        return steps * vec.num_envs

    return run


def resets(env: FieldSeekEnv, count: int) -> Callable[[], int]:
    def run() -> int:
        for s in range(count):
            env.reset(seed=s)
        return count

    return run


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--steps", type=int, default=900, help="single-env steps per round")
    p.add_argument("--batch-steps", type=int, default=100, help="batched steps per round")
    args = p.parse_args()
    b = args.batch
    rng = np.random.default_rng(0)
    one = rng.uniform(-1, 1, (64, 2)).astype(np.float32)
    many = rng.uniform(-1, 1, (16, b, 2)).astype(np.float32)
    raw = FieldSeekEnv("paper")
    made = gym.make(ENV_ID, scenario="paper")
    sync = gym.make_vec(ENV_ID, num_envs=b, vectorization_mode="sync", scenario="paper")
    native = FieldSeekVectorEnv(b, "paper")
    candidates: dict[str, tuple[Callable[[], int], str]] = {
        "single env (raw)": (single_env(raw, args.steps, one), "steps/s"),
        "single env (gym.make)": (single_env(made, args.steps, one), "steps/s"),
        f"make_vec sync, B={b}": (vector_env(sync, args.batch_steps, many), "env steps/s"),
        f"native batched, B={b}, 1 thread": (vector_env(native, args.batch_steps, many, 1),
                                             "env steps/s"),
    }
    candidates[f"native batched, B={b}, 2 threads"] = (
        vector_env(native, args.batch_steps, many, 2), "env steps/s")
    candidates["reset (paper)"] = (resets(raw, 50), "resets/s")
    for fn, _ in candidates.values():  # warm up: compilation, the truth trajectory
        fn()
    rates: dict[str, list[float]] = {name: [] for name in candidates}
    for _ in range(args.rounds):
        for name, (fn, _) in candidates.items():
            start = time.perf_counter()
            n = fn()
            rates[name].append(n / (time.perf_counter() - start))
    best = {name: max(r) for name, r in rates.items()}
    print(f"{args.rounds} interleaved rounds")
    for name, (_, unit) in candidates.items():
        med = statistics.median(rates[name])
        if unit == "resets/s":
            print(f"  {name:38s} best {1e3 / best[name]:7.3f} ms   median {1e3 / med:7.3f} ms"
                  "   (target <= 1 ms)")
        else:
            print(f"  {name:38s} best {best[name]:9.0f} {unit}   median {med:9.0f}")
    s1 = best[f"native batched, B={b}, 1 thread"] / best[f"make_vec sync, B={b}"]
    print(f"native (1 thread) / sync: {s1:.2f}x (target >= 2x)")
    two = f"native batched, B={b}, 2 threads"
    if two:
        print(f"native (2 threads) / sync: {best[two] / best[f'make_vec sync, B={b}']:.2f}x; "
              f"2 threads / 1 thread: {best[two] / best[f'native batched, B={b}, 1 thread']:.2f}x")
    print(f"single env: {best['single env (raw)']:.0f} steps/s (target >= 20,000)")
    sync.close()
    native.close()


if __name__ == "__main__":
    main()
