"""Issue 11's study: ``informative`` against ``proposed`` and the baselines, with one mapper.

Run: ``.venv/bin/python benchmarks/informative_study.py [--seeds 20] [--workers 1]
[--method plume] [--budgets 150,300,600] [--scenarios paper,three-sources,advection,
non-gaussian] [--first-seed 0] [--out DIR]``.

Each (scenario, strategy, seed) is run once, for the largest budget; a smaller budget's
numbers are read from that run's first steps. Nothing an episode does depends on its budget
(the planners do not see it; the mappers use it only to size their buffers), so this equals
running each budget on its own: the run of 150 steps is the first 150 steps of the run of
600 (checked by ``tests/planning/test_informative_study.py``). For every scenario and budget
it prints, per strategy, the final normalised e_M (mean [95% CI]), the median steps to a
normalised e_M of 0.05 (with its order-statistic 95% CI; "never" counts as +inf) and the
seeds in which every true source was found; then the paired difference informative −
proposed of the final e_M (mean [95% CI]) and the ratio of the median steps. For each
scenario it draws e_M(k) with 95% bands (every strategy, the largest budget) into
``DIR/informative_em_<scenario>.png`` when ``--out DIR`` is given (``make figures``
gives ``docs/figures``). Every number comes from episodes run here.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as sps

import fieldseek as fs
from fieldseek.studies.stats import median_with_interval, paired_comparison, summarize

HERE = Path(__file__).resolve().parent
#: The mapper of the study (its figures carry no suffix; another's are ``..._<method>.png``).
DEFAULT_METHOD = "plume"
STRATEGIES = ("informative", "proposed", "lawnmower", "random")
TARGET = 0.05
CONFIDENCE = 0.95


def scenario(name: str) -> fs.Scenario:
    if name == "non-gaussian":
        return fs.load_scenario(HERE.parent / "examples" / "non-gaussian.toml")
    return fs.load_scenario(name)


def steps_to_error(normalized: np.ndarray, target: float) -> float:
    """First step from which ``normalized`` stays at or below ``target`` (inf: never)."""
    above = np.flatnonzero(~(normalized <= target))
    if above.size == 0:
        return 0.0
    last = int(above[-1])
    return np.inf if last == len(normalized) - 1 else float(last + 1)


def prefix(res: fs.EpisodeResult, budget: int) -> dict[str, Any]:
    """The numbers of a run of ``budget`` steps, read from a longer run's first steps."""
    ne = res.normalized_error[: budget + 1]
    match = res.source_match
    by = np.asarray(res.source_steps) <= budget
    found = int(np.unique(match.nearest[match.found & by]).size)
    return {"err": float(ne[-1]), "steps": steps_to_error(ne, TARGET), "found": found}


def one(job: tuple[str, tuple[int, ...], str, str, int]) -> dict[str, Any]:
    name, budgets, strategy, method, seed = job
    sc = scenario(name).with_overrides({"run.steps": max(budgets)})
    res = fs.run_episode(sc, strategy=strategy, seed=seed, method=method)
    return {"budgets": {b: prefix(res, b) for b in budgets},
            "curve": np.asarray(res.mapping_error, dtype=np.float64)}


def band(curves: list[np.ndarray], length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-step mean and t 95% interval of the runs still going (a run may end early)."""
    table = np.full((len(curves), length), np.nan)
    for i, c in enumerate(curves):
        table[i, : len(c)] = c[:length]
    n = np.sum(np.isfinite(table), axis=0)
    mean = np.nanmean(table, axis=0)
    sd = np.nanstd(table, axis=0, ddof=1) if len(curves) > 1 else np.zeros(length)
    half = sps.t.ppf(0.5 + CONFIDENCE / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(np.maximum(n, 1))
    return mean, mean - half, mean + half


def fmt(x: float) -> str:
    return "never" if not np.isfinite(x) else f"{x:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--method", default=DEFAULT_METHOD)
    parser.add_argument("--budgets", default="150,300,600")
    parser.add_argument("--scenarios", default="paper,three-sources,advection,non-gaussian")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="folder for the e_M figures (default: none drawn)")
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    budgets = tuple(int(b) for b in args.budgets.split(","))
    print(f"seeds {seeds.start}-{seeds.stop - 1}, mapper {args.method}")
    print(f"| scenario | steps | strategy | final e_M / Σ|z| [95% CI] | median steps to {TARGET} "
          "[95% CI] | all sources found |")
    print("|---|---|---|---|---|---|")
    paired = []
    with ProcessPoolExecutor(args.workers) as pool:
        for name in args.scenarios.split(","):
            n_src = len(scenario(name).field.sources)
            jobs = [(name, budgets, st, args.method, s) for st in STRATEGIES for s in seeds]
            out = list(pool.map(one, jobs))
            runs = {st: out[i * len(seeds):(i + 1) * len(seeds)]
                    for i, st in enumerate(STRATEGIES)}
            for steps in budgets:
                by = {st: [r["budgets"][steps] for r in runs[st]] for st in STRATEGIES}
                for st in STRATEGIES:
                    e = summarize([r["err"] for r in by[st]])
                    m = median_with_interval([r["steps"] for r in by[st]])
                    all_found = sum(r["found"] >= n_src for r in by[st])
                    print(f"| {name} | {steps} | {st} | {e.mean:.4f} [{e.ci95[0]:.4f}, "
                          f"{e.ci95[1]:.4f}] | {fmt(m.median)} [{fmt(m.ci95[0])}, "
                          f"{fmt(m.ci95[1])}] | {all_found}/{len(seeds)} |", flush=True)
                pc = paired_comparison([r["err"] for r in by["informative"]],
                                       [r["err"] for r in by["proposed"]])
                mi = np.median([r["steps"] for r in by["informative"]])
                mp = np.median([r["steps"] for r in by["proposed"]])
                ratio = f"{mi / mp:.2f}" if np.isfinite(mi) and np.isfinite(mp) else "—"
                paired.append(f"| {name} | {steps} | {pc.mean_difference:+.4f} "
                              f"[{pc.ci95[0]:+.4f}, {pc.ci95[1]:+.4f}] | {ratio} |")
            if args.out is not None:
                _figure(name, runs, max(budgets), Path(args.out), args.method)
    print("\n| scenario | steps | informative − proposed, final e_M / Σ|z| [95% CI] | "
          "median steps ratio |")
    print("|---|---|---|---|")
    print("\n".join(paired))


def _figure(name: str, runs: dict[str, list[dict[str, Any]]], steps: int, folder: Path,
            method: str) -> None:
    from fieldseek.plotting import plot_mapping_error

    curves, bands = {}, {}
    for st, rs in runs.items():
        mean, lo, hi = band([r["curve"] for r in rs], steps + 1)
        curves[st], bands[st] = mean, (lo, hi)
    folder.mkdir(parents=True, exist_ok=True)
    suffix = "" if method == DEFAULT_METHOD else f"_{method}"
    path = plot_mapping_error(curves, folder / f"informative_em_{name}{suffix}.png", bands=bands,
                              title=f"{name} / {', '.join(curves)} / mapper {method}:\n"
                                    f"mean e_M(k), 95% band ({len(rs)} seeds)")
    print(f"figure: {path}", flush=True)


if __name__ == "__main__":
    main()
