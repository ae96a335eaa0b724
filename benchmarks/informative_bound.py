"""How fast could *any* planner map the field? An oracle tour, run with the study's mapper.

Run: ``.venv/bin/python benchmarks/informative_bound.py [--seeds 20] [--workers 1]
[--method plume] [--scenarios paper,three-sources] [--reaches 4,8,12,16] [--steps 400]``.

Issue 11 asks ``informative`` to reach a normalised e_M of 0.05 in at most 0.7 × the steps
``proposed`` takes. This study measures how fast a planner that is *told where every source
is* gets there, with the same mapper, sensors, formation and speed: the oracle drives the
formation centre in a straight line, at full speed, to each true source in the order that
makes the tour shortest (every order is tried; a plume carried by the wind is aimed at where
it is now), and turns to the next one once within ``reach`` of it. Its steps to 0.05 are a
near-best case for a planner that has to *search*: it spends no step looking and none
climbing. A curved path could shave a few steps off, so this is an empirical reference, not
a proof; every ``reach`` is run and the best per seed is reported as well (an oracle that
also knows the best reach).

For each scenario it prints, per reach and for the best per seed, the median steps to 0.05
with its order-statistic 95% interval, ``proposed``'s and ``informative``'s medians over the
same seeds, and the oracle's median as a fraction of ``proposed``'s: if the oracle's ratio
is above 0.7, no planner in this sensing set-up meets the target on that scenario.
"""

from __future__ import annotations

import argparse
import itertools
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.planning.base import Command, Observation, PlanningContext, clamp_velocity
from fieldseek.studies.stats import median_with_interval
from informative_study import TARGET, fmt, scenario, steps_to_error


@dataclass(frozen=True)
class OraclePlanner:
    """Straight to each true source in the shortest order; the next once within ``reach``.

    Parameters
    ----------
    sources : ndarray, shape (Q, 2)
        True source positions at step 0, domain units.
    velocities : ndarray, shape (Q, 2)
        Their velocities (the wind for a plume), domain units per unit time.
    reach : float
        Distance at which a source counts as visited, domain units.
    name : str
        Recorded as the strategy.
    """

    sources: np.ndarray
    velocities: np.ndarray
    reach: float
    name: str = "oracle"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> dict[str, Any]:
        """Choose the visiting order with the shortest tour from the start."""
        best, order = math.inf, ()
        for perm in itertools.permutations(range(len(self.sources))):
            points = [ctx.start, *(self.sources[i] for i in perm)]
            length = sum(float(np.hypot(*(b - a))) for a, b in itertools.pairwise(points))
            if length < best:
                best, order = length, perm
        return {"order": list(order), "next": 0}

    def step(self, state: dict[str, Any], obs: Observation, ctx: PlanningContext,
             rng: np.random.Generator) -> tuple[dict[str, Any], Command]:
        """Head for the next source of the tour at full speed; hold once all are visited."""
        t = obs.step * ctx.dt
        while state["next"] < len(state["order"]):
            i = state["order"][state["next"]]
            aim = self.sources[i] + self.velocities[i] * t
            gap = aim - obs.centre
            if float(np.hypot(*gap)) > self.reach:
                velocity = gap / float(np.hypot(*gap)) * ctx.speed
                return state, Command(clamp_velocity(velocity, obs.centre, ctx), "explore")
            state = {**state, "next": state["next"] + 1}
        return state, Command(np.zeros(2), "explore")


def one(job: tuple[str, str, str, float, int, int]) -> dict[str, Any]:
    name, strategy, method, reach, seed, steps = job
    sc = scenario(name).with_overrides({"run.steps": steps})
    if strategy == "oracle":
        truth = fs.run_episode(sc, strategy="random", seed=seed, method="paper", steps=1)
        planner = OraclePlanner(np.asarray(truth.true_sources, dtype=np.float64),
                                np.asarray(truth.true_source_velocity, dtype=np.float64),
                                reach)
        res = fs.run_episode(sc, planner=planner, seed=seed, method=method)
    else:
        res = fs.run_episode(sc, strategy=strategy, seed=seed, method=method)
    return {"job": job, "steps": steps_to_error(res.normalized_error, TARGET)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--method", default="plume")
    parser.add_argument("--scenarios", default="paper,three-sources")
    parser.add_argument("--reaches", default="4,8,12,16")
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    reaches = [float(r) for r in args.reaches.split(",")]
    names = args.scenarios.split(",")
    jobs = [(n, "oracle", args.method, r, s, args.steps)
            for n in names for r in reaches for s in range(args.seeds)]
    jobs += [(n, st, args.method, 0.0, s, args.steps)
             for n in names for st in ("proposed", "informative") for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        out = list(pool.map(one, jobs))
    steps = {o["job"]: o["steps"] for o in out}
    print(f"steps to normalised e_M <= {TARGET}, {args.seeds} seeds, mapper {args.method}")
    print("| scenario | planner | median [95% CI] | / proposed |")
    print("|---|---|---|---|")
    for n in names:
        def per(st: str, r: float, n: str = n) -> np.ndarray:
            return np.array([steps[(n, st, args.method, r, s, args.steps)]
                             for s in range(args.seeds)])
        ref = median_with_interval(per("proposed", 0.0)).median
        rows = [(f"oracle, reach {r:g}", per("oracle", r)) for r in reaches]
        rows.append(("oracle, best reach per seed",
                     np.min([per("oracle", r) for r in reaches], axis=0)))
        rows += [(st, per(st, 0.0)) for st in ("informative", "proposed")]
        for label, values in rows:
            summary = median_with_interval(values)
            med, (lo, hi) = summary.median, summary.ci95
            print(f"| {n} | {label} | {fmt(med)} [{fmt(lo)}, {fmt(hi)}] | {med / ref:.2f} |")


if __name__ == "__main__":
    main()
