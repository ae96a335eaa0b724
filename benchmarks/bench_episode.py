"""Cost of one whole episode step on ``paper`` (100², 4 robots), and of a compare.

Run: ``NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_episode.py [--compare]``.

Prints the µs per step of whole episodes (truth step, sensing, filter, planner,
reconstruction step and fill, metrics) for each strategy, measured after a warm-up episode in
the same process (so numba compilation is excluded), then the parts of a step timed alone: one
PDE step (an episode step takes two), the observe step (the compiled observe kernel and the
planner's Observation), the compiled move kernel, and each planner replaying one episode's
observations. The paper group's public Python code (SAM-RL, Python loops over cells) takes
0.05–0.065 s per step on this machine for the same grid (measured there, quoted here): the
ratio to 0.05 s is printed. ``--compare`` also times ``fieldseek compare`` with 3 strategies ×
20 seeds on 2 worker processes (target: under 30 s). ``--camera`` times only camera sensing
(half-width 3 cells) against point sensing, interleaved (target: at most 2x).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import fieldseek as fs
from fieldseek.estimation.paper.mapper import PaperMapper
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.runner import _EpisodeLoop
from fieldseek.planning.base import Command, Observation, PlanningContext

#: Per-step time of the SAM-RL reference code on this machine, seconds (quoted, see above).
SAM_RL_SECONDS_PER_STEP = 0.05
#: Target per whole episode step, seconds.
TARGET_SECONDS_PER_STEP = 50e-6
#: Episodes timed per strategy, in interleaved rounds (the best is the figure; the median
#: shows the spread).
EPISODES = 7


def episode_step_seconds(sc: fs.Scenario, strategies: tuple[str, ...],
                         rounds: int = EPISODES) -> dict[str, list[float]]:
    """Seconds per step of ``rounds`` episodes of each strategy, timed in interleaved rounds.

    Round r runs seed r of every strategy in turn, so a slow spell of the machine hits all of
    them alike rather than one strategy's whole sample.
    """
    for strategy in strategies:
        fs.run_episode(sc, strategy=strategy, seed=0)  # warm-up: compile and load caches
    times: dict[str, list[float]] = {s: [] for s in strategies}
    for seed in range(rounds):
        for strategy in strategies:
            res = fs.run_episode(sc, strategy=strategy, seed=seed)
            times[strategy].append(res.wall_seconds / res.steps)
    return times


#: The camera compared with point sensing (issue 14): a half-width of 3 cells.
CAMERA = {"robots.sensing": "camera", "robots.camera_half_width": 3.0}
#: Target: a camera step costs at most this many point-sensor steps.
CAMERA_TARGET_RATIO = 2.0


def camera_step_seconds(sc: fs.Scenario, rounds: int = EPISODES) -> dict[str, list[float]]:
    """Seconds per step of ``proposed`` with point sensors and with cameras, interleaved."""
    cases = {"point": sc, "camera h=3": sc.with_overrides(CAMERA)}
    for case in cases.values():
        fs.run_episode(case, strategy="proposed", seed=0)  # warm-up
    times: dict[str, list[float]] = {name: [] for name in cases}
    for seed in range(rounds):
        for name, case in cases.items():
            res = fs.run_episode(case, strategy="proposed", seed=seed)
            times[name].append(res.wall_seconds / res.steps)
    return times


def _per_call(fn: Callable[[], object], n: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n


def part_seconds(sc: fs.Scenario, n: int = 3000) -> dict[str, float]:
    """Each part of one step alone, on the state of a fresh ``proposed`` episode."""
    loop = _EpisodeLoop(sc, fs.build_planner("proposed"), PaperMapper(), 0,
                        sc.run.steps)
    truth, spare = loop.truth, loop.spare_truth

    def pde() -> None:
        nonlocal truth, spare
        truth, spare = loop.truth_stepper.advance_into(truth, spare)

    move = (np.zeros(2), 0, *loop.move_fields)
    return {"one PDE step": _per_call(pde, n),
            "observe (sense, filter update, fill, metrics, Observation)":
                _per_call(lambda: loop._observe(1), n),  # step 1: no snapshot
            "move kernel (formation, dynamics, filter predict)":
                _per_call(lambda: sk.move_entry(*move), n)}


def planner_step_seconds(sc: fs.Scenario, strategy: str, repeats: int = 5) -> float:
    """The planner alone: replay one episode's observations through a fresh planner state."""
    planner = sc.with_overrides({"planner.strategy": strategy}).planner.planner
    seen: list[Observation] = []

    @dataclass(frozen=True)
    class Recording:
        name: str = planner.name

        def init(self, ctx: PlanningContext, rng: np.random.Generator) -> object:
            return planner.init(ctx, rng)

        def step(self, state: object, obs: Observation, ctx: PlanningContext,
                 rng: np.random.Generator) -> tuple[object, Command]:
            seen.append(obs)
            return planner.step(state, obs, ctx, rng)

    loop = _EpisodeLoop(sc, Recording(), PaperMapper(), 0, sc.run.steps)
    loop.run(None)

    def replay() -> None:
        rng = np.random.default_rng(0)
        state = planner.init(loop.ctx, rng)
        for obs in seen:
            state, _ = planner.step(state, obs, loop.ctx, rng)

    return _per_call(replay, repeats) / len(seen)


def compare_seconds() -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "fieldseek", "compare", "paper", "--workers", "2",
                        "--out", out], check=True, capture_output=True)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="also time fieldseek compare")
    parser.add_argument("--camera", action="store_true",
                        help="only the camera against point sensing (interleaved)")
    args = parser.parse_args()
    sc = fs.load_scenario("paper").with_overrides({"estimation.method": "paper"})
    if args.camera:
        times = camera_step_seconds(sc)
        point = float(np.min(times["point"]))
        print(f"proposed on paper, µs per step, best and median of {EPISODES} episodes:")
        for name, t in times.items():
            best = float(np.min(t))
            print(f"  {name:11s} {best * 1e6:6.1f} µs (median {np.median(t) * 1e6:5.1f})  "
                  f"{best / point:.2f}x point (target <= {CAMERA_TARGET_RATIO:g}x)")
        return
    print(f"paper scenario, 100x100, 4 robots; µs per step, best and median of {EPISODES} "
          "episodes after a warm-up")
    strategies = ("proposed", "lawnmower", "random")
    for strategy, times in episode_step_seconds(sc, strategies).items():
        best, median = float(np.min(times)), float(np.median(times))
        print(f"  whole step, {strategy:9s} {best * 1e6:6.1f} µs (median {median * 1e6:5.1f})  "
              f"({best / TARGET_SECONDS_PER_STEP:.2f}x the 50 µs target; "
              f"{SAM_RL_SECONDS_PER_STEP / best:.0f}x faster than SAM-RL's 0.05 s)")
    print("parts, each timed alone (µs):")
    for name, t in part_seconds(sc).items():
        print(f"  {name:58s} {t * 1e6:6.1f}")
    for strategy in strategies:
        t = planner_step_seconds(sc, strategy)
        print(f"  {'planner step, ' + strategy + ' (replayed observations)':58s} {t * 1e6:6.1f}")
    if args.compare:
        t = compare_seconds()
        print(f"fieldseek compare paper (3 strategies x 20 seeds, 2 workers): {t:.1f} s "
              f"(target < 30 s)")


if __name__ == "__main__":
    main()
