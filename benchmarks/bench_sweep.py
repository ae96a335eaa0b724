"""Sweep back-ends: process-pool speed-up, Dask overhead per run, and the driver's memory.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--quick]``. Prints, all measured in this one
run:

1. the wall time of N ``paper`` episodes (N = 100; 20 with ``--quick``) on a process pool of
   1 and of 2 workers, and the speed-up (target >= 1.8x on 2 cores);
2. the Dask back-end's overhead per run relative to a paper episode's run time (target < 20%):
   the same N episodes on a 1-worker ``LocalCluster``, against the mean time of the run itself
   measured inside the worker, and against the in-process back-end;
3. the driver's peak traced memory (``tracemalloc``, median of 3) for 100 and 1,000 runs of a
   trivial run function on a 2-worker process pool (it should stay flat: results are streamed
   to disk). The median discards the occasional one-off ~4 MB resize of CPython's interned-string
   table (``pathlib`` interns every path component), which does not grow with the run count.

Pools and clusters are started and warmed (imports, numba caches) before the clock starts; their
start-up time is printed separately.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

from fieldseek.scenario import Scenario
from fieldseek.studies.backends import (
    Backend,
    DaskBackend,
    InProcessBackend,
    ProcessPoolBackend,
)
from fieldseek.studies.sweep import sweep_from_dict
from fieldseek.studies.sweep_runs import RUNS, read_record, run_sweep

SPEEDUP_TARGET = 1.8
OVERHEAD_TARGET = 0.20


def warm() -> None:
    """Import the runner and run one short episode (loads numba's cached kernels)."""
    from fieldseek.experiment.runner import run_episode
    from fieldseek.scenario import load_scenario

    run_episode(load_scenario("paper").with_overrides({"run.steps": 5,
                                                       "estimation.method": "paper"}))


def trivial_run(scenario: Scenario, strategy: str, seed: int) -> dict[str, Any]:
    """A run function that does no work: a fixed-size summary."""
    return {"scenario": scenario.name, "strategy": strategy, "seed": seed, "steps": 0,
            "final_mapping_error": float(seed), "final_normalized_error": 0.0, "coverage": 0.0,
            "sources_found": 0, "source_errors": [], "wall_seconds": 0.0,
            "steps_per_second": 0.0, "path_length": 0.0}


#: The paper's compiled reconstruction: the overhead is measured against its episodes.
PAPER_MAPPER = {"estimation.method": "paper"}


def paper_sweep(n: int, first_seed: int = 0) -> Any:
    return sweep_from_dict({"scenario": "paper", "overrides": PAPER_MAPPER,
                            "seeds": list(range(first_seed, first_seed + n))})


def timed_sweep(backend: Backend, n: int, run_fn: Any = None) -> tuple[float, list[float]]:
    """Wall time of an n-run paper sweep on ``backend``, and each run's in-worker time."""
    sweep = paper_sweep(n)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        outcome = run_sweep(sweep, out, backend, run_fn=run_fn, progress=False)
        wall = time.perf_counter() - start
        assert outcome.completed == n and outcome.failed == 0, outcome
        inner = []
        for spec in sweep.specs():
            record = read_record(Path(out) / RUNS / f"{spec.key}.json", spec.key)
            assert record is not None
            inner.append(float(record["task_seconds"]))
    return wall, inner


def warmed(backend: Backend, runs: int) -> Backend:
    """Push a few short runs through ``backend`` so every worker has imported and warmed."""
    sweep = sweep_from_dict({"scenario": "paper", "seeds": runs,
                             "overrides": {**PAPER_MAPPER, "run.steps": 5}})
    with tempfile.TemporaryDirectory() as out:
        run_sweep(sweep, out, backend, progress=False)
    return backend


def peak_driver_memory(n: int, backend: Backend) -> tuple[float, float]:
    """Peak traced memory of the driver, KiB: running n trivial runs, then building the table.

    The n runs are 10 cells x n / 10 seeds of :func:`trivial_run`.
    """
    from fieldseek.studies.report import build_table

    sweep = sweep_from_dict({"scenario": "paper", "overrides": PAPER_MAPPER, "seeds": n // 10,
                             "axes": {"robots.count": list(range(3, 13))}})
    with tempfile.TemporaryDirectory() as out:
        tracemalloc.start()
        try:
            run_sweep(sweep, out, backend, run_fn=trivial_run, progress=False)
            _, run_peak = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            build_table(out, sweep)
            _, table_peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    return run_peak / 1024.0, table_peak / 1024.0


def best(timings: list[tuple[float, list[float]]]) -> tuple[float, list[float]]:
    """The fastest repeat (the machine may be shared: the minimum is the least disturbed)."""
    return min(timings, key=lambda t: t[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="20 episodes and one repeat instead of 100 and two")
    args = parser.parse_args()
    n, repeats = (20, 1) if args.quick else (100, 2)
    cores = len(os.sched_getaffinity(0))
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"cores available: {cores}; load average {load}; {n} paper episodes per timing, "
          f"best of {repeats} interleaved repeats")

    start = time.perf_counter()
    pools = {1: ProcessPoolBackend(1, initializer=warm), 2: ProcessPoolBackend(2, initializer=warm)}
    dask = DaskBackend(local=1)
    try:
        inproc = warmed(InProcessBackend(), 1)
        for pool in pools.values():
            warmed(pool, 4)
        warmed(dask, 2)
        print(f"start-up and warm-up of the back-ends: {time.perf_counter() - start:.1f} s")
        results: dict[str, list[tuple[float, list[float]]]] = {
            "in-process": [], "pool x1": [], "pool x2": [], "dask x1": []}
        for _ in range(repeats):
            results["pool x1"].append(timed_sweep(pools[1], n))
            results["pool x2"].append(timed_sweep(pools[2], n))
            results["in-process"].append(timed_sweep(inproc, n))
            results["dask x1"].append(timed_sweep(dask, n))
    finally:
        for pool in pools.values():
            pool.close()
        dask.close()
    walls = {name: best(t)[0] for name, t in results.items()}
    for name, wall in walls.items():
        print(f"{name:>10}: {wall:6.2f} s  ({wall / n * 1e3:.0f} ms per run)")

    speedup = walls["pool x1"] / walls["pool x2"]
    print(f"speed-up, process pool 2 workers vs 1: {speedup:.2f}x (target >= {SPEEDUP_TARGET}x"
          f"{'' if cores >= 2 else '; fewer than 2 cores available'})")

    dask_wall, dask_inner = best(results["dask x1"])
    per_run, inner = dask_wall / n, statistics.fmean(dask_inner)
    print(f"dask overhead per run: {(per_run - inner) * 1e3:.1f} ms = "
          f"{(per_run - inner) / inner:.1%} of a paper episode's run time ({inner * 1e3:.0f} ms "
          f"timed in the worker; target < {OVERHEAD_TARGET:.0%}); dask x1 wall vs pool x1 "
          f"{walls['dask x1'] / walls['pool x1'] - 1:+.1%}, vs in-process "
          f"{walls['dask x1'] / walls['in-process'] - 1:+.1%}")

    with ProcessPoolBackend(2) as pool:
        warmed(pool, 4)
        peak_driver_memory(20, pool)  # first call: imports and caches, not counted
        small = [statistics.median(p) for p in zip(
            *(peak_driver_memory(100, pool) for _ in range(3)), strict=True)]
        large = [statistics.median(p) for p in zip(
            *(peak_driver_memory(1000, pool) for _ in range(3)), strict=True)]
    for phase, a, b in (("run", small[0], large[0]), ("table", small[1], large[1])):
        print(f"driver peak memory, {phase:>5} phase (tracemalloc, 2-worker pool, trivial run "
              f"function): 100 runs {a:.0f} KiB, 1000 runs {b:.0f} KiB; ratio {b / a:.2f}")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"load average at the end: {load} (timings are only meaningful when it stays below "
          f"the {cores} cores, i.e. when nothing else runs)")


if __name__ == "__main__":
    main()
