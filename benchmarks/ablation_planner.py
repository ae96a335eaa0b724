"""Ablation of the proposed planner on the paper's field, over 20 seeds, without the filter.

Uses the closed-loop harness ``fieldseek.planning.analytic_loop`` (analytic diffusing Gaussians,
noisy gradient, exact tracking; 100×100, sources [20, 30] and [80, 70], amplitude 10,
σ0 = 8, θ = 0.1, start [10, 10], radius 3, speed 1, d = 30, K = 36, 400 steps, episode ends
at the second declared source). For each variant (similarity printed / centre, the
"stop when ∇ẑ points at a declared source" rule on / off, T in {0.1, 1, 10}) it prints:
seeds with both sources found within 3 cells and no false declaration, false declarations
over all seeds, and the mean step of the second declaration in successful runs.

Run: ``.venv/bin/python benchmarks/ablation_planner.py [--seeds 20] [--width 8] [--theta 0.1]``
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import numpy as np

from fieldseek.planning import analytic_loop as h
from fieldseek.planning.base import Planner
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.proposed import GradientPlanner, ProposedPlanner
from fieldseek.planning.seeking import SeekParams

TOLERANCE = 3.0


def evaluate(planner: Planner, cfg: h.HarnessConfig, seeds: int) -> tuple[int, int, float]:
    truth = cfg.plumes.positions
    ok, false, steps = 0, 0, []
    for seed in range(seeds):
        run = h.run(planner, cfg, seed)
        n_false = h.false_count(run.sources, truth, TOLERANCE)
        false += n_false
        if h.found_all(run.sources, truth, TOLERANCE) and n_false == 0:
            ok += 1
            steps.append(max(c.source.step for c in run.commands if c.source is not None))
    return ok, false, float(np.mean(steps)) if steps else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--width", type=float, default=8.0, help="σ0 of the plumes")
    ap.add_argument("--theta", type=float, default=0.1, help="diffusion θ")
    args = ap.parse_args()
    base = h.HarnessConfig(steps=args.steps)
    plumes = dataclasses.replace(base.plumes, width=args.width, diffusion=args.theta)
    cfg = dataclasses.replace(base, plumes=plumes)
    print(f"{'planner':<10}{'similarity':<11}{'stop':<6}{'T':>5}  {'both/' + str(args.seeds):>8}"
          f"  {'false':>5}  {'mean step of 2nd':>16}")
    for sim, stop, temp in itertools.product(("centre", "printed"), (True, False), (0.1, 1, 10)):
        planner = ProposedPlanner(seek=SeekParams(stop_at_declared=stop),
                                  destination=DestinationParams(similarity=sim, temperature=temp))
        ok, false, mean = evaluate(planner, cfg, args.seeds)
        print(f"{'proposed':<10}{sim:<11}{stop!s:<6}{temp:>5}  {ok:>8}  {false:>5}  {mean:>16.1f}")
    g_cfg = dataclasses.replace(cfg, source_limit=None)
    found = [len(h.run(GradientPlanner(), g_cfg, s).sources) for s in range(args.seeds)]
    print(f"gradient: sources declared per seed {sorted(set(found))}, "
          f"runs with exactly one: {found.count(1)}/{args.seeds}")


if __name__ == "__main__":
    main()
