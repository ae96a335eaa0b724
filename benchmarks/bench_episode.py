"""Cost of one whole episode step on ``paper`` (100², 4 robots), and of a compare.

Run: ``NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_episode.py [--compare]``.

Prints the µs per step of a whole ``proposed`` episode (truth step, sensing, filter, planner,
reconstruction step and fill, metrics), measured after a warm-up episode in the same process
(so numba compilation is excluded), with its parts: the two PDE steps alone and one filter
predict+update. The paper group's public Python code (SAM-RL, Python loops over cells) takes
0.05–0.065 s per step on this machine for the same grid (measured there, quoted here): the
ratio to 0.05 s is printed. ``--compare`` also times ``fieldseek compare`` with 3 strategies ×
20 seeds on 2 worker processes (target: under 30 s).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

import numpy as np

import fieldseek as fs
from fieldseek.estimation.kalman import CooperativeKF
from fieldseek.estimation.kalman import init as kf_init
from fieldseek.estimation.kalman import predict as kf_predict
from fieldseek.estimation.kalman import update as kf_update
from fieldseek.field.simulation import initial_field, make_truth_stepper

#: Per-step time of the SAM-RL reference code on this machine, seconds (quoted, see above).
SAM_RL_SECONDS_PER_STEP = 0.05
#: Target per whole episode step, seconds.
TARGET_SECONDS_PER_STEP = 50e-6


def episode_step_seconds(sc: fs.Scenario, strategy: str, repeats: int = 3) -> float:
    fs.run_episode(sc, strategy=strategy, seed=0)  # warm-up: compile and load caches
    best = np.inf
    for seed in range(repeats):
        res = fs.run_episode(sc, strategy=strategy, seed=seed)
        best = min(best, res.wall_seconds / res.steps)
    return float(best)


def pde_step_seconds(sc: fs.Scenario, n: int = 2000) -> float:
    z = initial_field(sc)
    stepper = make_truth_stepper(sc)
    stepper.advance(z)
    start = time.perf_counter()
    for _ in range(n):
        stepper.advance(z)
    return (time.perf_counter() - start) / n


def filter_step_seconds(n: int = 5000) -> float:
    kf = CooperativeKF(measurement_std=0.05)
    pos = np.array([[13.0, 10.0], [10.0, 13.0], [7.0, 10.0], [10.0, 7.0]])
    centre = pos.mean(axis=0)
    readings = np.array([1.0, 1.1, 0.9, 1.0])
    move, wind = np.array([0.5, 0.5]), np.zeros(2)
    state = kf_init(kf, centre)
    state = kf_predict(kf_update(state, kf, centre, pos, readings), kf, move, 1.0, 0.1, wind)
    start = time.perf_counter()
    for _ in range(n):
        state = kf_update(state, kf, state.centre, pos + (state.centre - centre), readings)
        state = kf_predict(state, kf, np.zeros(2), 1.0, 0.1, wind)
    return (time.perf_counter() - start) / n


def compare_seconds() -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "fieldseek", "compare", "paper", "--workers", "2",
                        "--out", out], check=True, capture_output=True)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="also time fieldseek compare")
    args = parser.parse_args()
    sc = fs.load_scenario("paper")
    print("paper scenario, 100x100, 4 robots; µs per step (best of 3 episodes, after warm-up)")
    for strategy in ("proposed", "lawnmower", "random"):
        t = episode_step_seconds(sc, strategy)
        print(f"  whole step, {strategy:9s} {t * 1e6:8.1f} µs   "
              f"({t / TARGET_SECONDS_PER_STEP:.2f}x the 50 µs target; "
              f"{SAM_RL_SECONDS_PER_STEP / t:.0f}x faster than SAM-RL's 0.05 s)")
    pde = pde_step_seconds(sc)
    kf = filter_step_seconds()
    print(f"  parts: one PDE step {pde * 1e6:.1f} µs (two per episode step), "
          f"filter predict+update {kf * 1e6:.1f} µs")
    if args.compare:
        t = compare_seconds()
        print(f"fieldseek compare paper (3 strategies x 20 seeds, 2 workers): {t:.1f} s "
              f"(target < 30 s)")


if __name__ == "__main__":
    main()
