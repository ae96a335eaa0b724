"""Issue 11's study: ``informative`` against ``proposed`` and the baselines, with one mapper.

Run: ``.venv/bin/python benchmarks/informative_study.py [--seeds 20] [--workers 2]
[--method plume] [--budgets 150,300,600]``. For every scenario (the three built-ins and the
non-Gaussian example) and budget it prints, per strategy, the final normalised e_M (mean
[95% CI]), the median steps to a normalised e_M of 0.05 (with its order-statistic 95% CI;
"never" counts as +inf) and the sources found; then the paired difference informative −
proposed of the final e_M (mean [95% CI]) and the ratio of the median steps. Every number comes
from episodes run by this script.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.experiment.stats import median_with_interval, paired_comparison, summarize

HERE = Path(__file__).resolve().parent
STRATEGIES = ("informative", "proposed", "lawnmower", "random")
TARGET = 0.05


def scenario(name: str) -> fs.Scenario:
    if name == "non-gaussian":
        return fs.load_scenario(HERE.parent / "examples" / "non-gaussian.toml")
    return fs.load_scenario(name)


def one(job: tuple[str, int, str, str, int]) -> dict[str, Any]:
    name, steps, strategy, method, seed = job
    sc = scenario(name).with_overrides({"run.steps": steps})
    res = fs.run_episode(sc, strategy=strategy, seed=seed, method=method)
    k = res.steps_to_error(TARGET)
    return {"err": float(res.normalized_error[-1]), "steps": np.inf if k is None else k,
            "found": res.summary()["true_sources_found"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--method", default="plume")
    parser.add_argument("--budgets", default="150,300,600")
    parser.add_argument("--scenarios", default="paper,three-sources,advection,non-gaussian")
    args = parser.parse_args()
    seeds = range(args.seeds)
    print(f"| scenario | steps | strategy | final e_M / Σ|z| [95% CI] | median steps to {TARGET} "
          "[95% CI] | sources found (mean) |")
    print("|---|---|---|---|---|---|")
    paired = []
    with ProcessPoolExecutor(args.workers) as pool:
        for name in args.scenarios.split(","):
            for steps in (int(b) for b in args.budgets.split(",")):
                jobs = [(name, steps, st, args.method, s) for st in STRATEGIES for s in seeds]
                out = list(pool.map(one, jobs, chunksize=2))
                by = {st: out[i * len(seeds):(i + 1) * len(seeds)]
                      for i, st in enumerate(STRATEGIES)}
                for st in STRATEGIES:
                    e = summarize([r["err"] for r in by[st]])
                    m = median_with_interval([r["steps"] for r in by[st]])
                    med = "never" if not np.isfinite(m.median) else f"{m.median:.0f}"
                    hi = "never" if not np.isfinite(m.ci95[1]) else f"{m.ci95[1]:.0f}"
                    lo = "never" if not np.isfinite(m.ci95[0]) else f"{m.ci95[0]:.0f}"
                    found = np.mean([r["found"] for r in by[st]])
                    print(f"| {name} | {steps} | {st} | {e.mean:.4f} [{e.ci95[0]:.4f}, "
                          f"{e.ci95[1]:.4f}] | {med} [{lo}, {hi}] | {found:.2f} |", flush=True)
                pc = paired_comparison([r["err"] for r in by["informative"]],
                                       [r["err"] for r in by["proposed"]])
                mi = np.median([r["steps"] for r in by["informative"]])
                mp = np.median([r["steps"] for r in by["proposed"]])
                ratio = mi / mp if np.isfinite(mi) and np.isfinite(mp) else float("nan")
                all_found = sum(r["found"] >= len(scenario(name).field.sources)
                                for r in by["informative"])
                paired.append(f"| {name} | {steps} | {pc.mean_difference:.4f} [{pc.ci95[0]:.4f}, "
                              f"{pc.ci95[1]:.4f}] | {ratio:.2f} | {all_found}/{len(seeds)} |")
    print("\n| scenario | steps | informative − proposed, final e_M / Σ|z| [95% CI] | "
          "median steps ratio | all sources found (informative) |")
    print("|---|---|---|---|---|")
    print("\n".join(paired))


if __name__ == "__main__":
    main()
