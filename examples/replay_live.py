"""Replay a logged run through the live (hardware-in-the-loop) API, at the run's own pace.

A robot bridge calls :meth:`fieldseek.experiment.live.LiveSession.feed` once per step with
where the robots are and what they read, and sends the returned waypoints to the robots.
Here the "robots" are a ``result.nc``: each step's logged positions and readings are fed in
turn (a missing reading as NaN), one step every ``dt / --speedup`` seconds (``--speedup 0``:
no waiting), and the map's error against the run's truth is printed at each snapshot.
Fed the run's own readings on the run's scenario and seed, the live session commands exactly
the moves the run made; the printed ``waypoint gap`` says so (0 when it does)::

    fieldseek run paper --steps 120 --no-animation --out runs/demo
    python examples/replay_live.py runs/demo/result.nc --speedup 0    # as fast as it can
    python examples/replay_live.py runs/demo/result.nc --speedup 20   # 20x real time

The session needs point or footprint sensing (one reading per robot and step) and a team
that loses no robot (``robots.failure_step = 0``).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import fieldseek as fs
from fieldseek.experiment.live import LiveSession
from fieldseek.experiment.readings import READING_MISSING
from fieldseek.scenario.schema import scenario_from_dict


def main(argv: list[str] | None = None) -> int:
    """Replay ``RESULT`` step by step; print e_M at the snapshots; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", help="a result.nc written by `fieldseek run`")
    parser.add_argument("--speedup", type=float, default=0.0,
                        help="replay this many times faster than real time (0: no waiting)")
    args = parser.parse_args(argv)
    try:
        res = fs.EpisodeResult.load(args.result)
    except fs.ScenarioError as err:
        print(f"replay_live: {err}", file=sys.stderr)
        return 2
    sc = scenario_from_dict(res.scenario_tree)
    n, log = sc.robots.count, res.readings
    if len(log) != (res.steps + 1) * n:
        print("replay_live: the run lost a robot or used a camera; a live session takes one "
              "reading per robot and step", file=sys.stderr)
        return 2
    live = LiveSession(sc, steps=res.steps, method=res.estimation_method)
    live.reset(seed=res.seed)
    pace = 0.0 if args.speedup <= 0 else res.dt / args.speedup
    frames = {int(k): t for t, k in enumerate(res.snapshot_steps)}
    gap = 0.0
    for k in range(res.steps + 1):
        began = time.perf_counter()
        rows = slice(k * n, (k + 1) * n)
        values = np.where(log.status[rows] == READING_MISSING, np.nan, log.value[rows])
        cmd = live.feed(log.positions[rows], values, noise_std=float(log.std[rows][0]))
        if k < res.steps:
            gap = max(gap, float(np.abs(cmd.waypoints - res.robots[k + 1]).max()))
        if k in frames:
            truth = res.truth_snapshots[frames[k]]
            err = float(np.abs(truth - live.map).sum())
            print(f"step {k:4d}  t = {k * res.dt:7.1f}  mode {cmd.mode:8s}  e_M = {err:10.2f}"
                  f"  normalised {err / max(float(np.abs(truth).sum()), 1e-300):.4f}"
                  f"  waypoint gap {gap:.2e}")
        if cmd.done:
            break
        time.sleep(max(0.0, pace - (time.perf_counter() - began)))
    print(f"replayed {k + 1} steps of {args.result}: the live map differs from the run's by "
          f"{float(np.abs(live.map - res.estimate_final).max()):.2e} at most")
    return 0


if __name__ == "__main__":
    sys.exit(main())
