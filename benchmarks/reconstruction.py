"""The reconstruction study behind the README's "Reconstruction" section (issue 10's targets).

Run: ``.venv/bin/python benchmarks/reconstruction.py [--seeds 20] [--workers 2] [STUDY ...]``
with STUDY among

``table``
    normalised final e_M (mean [95% CI]) of every mapper × built-in scenario (and the
    non-Gaussian example field) × strategy, its calibration, and the worst per-seed ratio of
    each mapper's final e_M to the ``paper`` mapper's on the same seed ("never worse": ≤ 1.02);
``identify``
    θ and v learned from a prior 50 % off (θ) and zero wind, against the known-parameter run;
``perseed``
    per scenario (the built-ins, the non-Gaussian field and the ``examples/misfit-*.toml``
    fields) × strategy × mapper: the worst per-seed ratio to ``paper`` and how many seeds are
    over 1.02, the mean normalised e_M, and the per-run calibration (runs within
    [0.85, 0.99], min, max);
``cost``
    milliseconds per step (amortised and the worst single step) on 100², and the 256² / 100²
    ratio for grid mappers;
``curves``
    the mean e_M(k) per mapper with 95 % bands on ``paper`` (``proposed``), drawn to
    ``DIR/reconstruction_error.png`` (``--out DIR``; without it the study is skipped).

Default: all. Every number comes from episodes run by this script; nothing is cached.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.estimation.mapper import has_std
from fieldseek.studies.stats import summarize

HERE = Path(__file__).resolve().parent
#: The non-Gaussian example field (an elongated and a flat-topped plume).
NON_GAUSSIAN = HERE.parent / "examples" / "non-gaussian.toml"
#: The fields the plume model cannot express, beyond the non-Gaussian one.
MISFIT = sorted((HERE.parent / "examples").glob("misfit-*.toml"))
STRATEGIES = ("proposed", "lawnmower", "random", "gradient")
#: Calibration band of issue 10 (fraction of nodes with |z - ẑ| ≤ 2σ over a run).
CALIBRATION_BAND = (0.85, 0.99)
#: "Never worse than the paper": a mapper's final e_M over the paper mapper's, per seed.
NEVER_WORSE = 1.02


def scenarios() -> dict[str, fs.Scenario]:
    found = {name: fs.load_scenario(name) for name in ("paper", "three-sources", "advection")}
    if NON_GAUSSIAN.exists():
        found["non-gaussian"] = fs.load_scenario(NON_GAUSSIAN)
    return found


@dataclass
class TimedMapper:
    """Delegates to a mapper and keeps the worst single step's seconds (update + forecast)."""

    inner: Any
    worst: list[float] = field(default_factory=lambda: [0.0])

    @property
    def name(self) -> str:
        """The inner mapper's name."""
        return str(self.inner.name)

    @property
    def has_std(self) -> bool:
        """Whether the inner mapper has a σ (``paper`` has none: the runner then asks none)."""
        return has_std(self.inner)

    def init(self, ctx: Any, rng: np.random.Generator) -> Any:
        """The inner mapper's initial state."""
        return self.inner.init(ctx, rng)

    def update(self, state: Any, readings: Any, ctx: Any) -> Any:
        """The inner update, timed."""
        start = time.perf_counter()
        out = self.inner.update(state, readings, ctx)
        self.worst.append(time.perf_counter() - start)
        return out

    def forecast(self, state: Any, ctx: Any) -> Any:
        """The inner forecast, timed with the step's update."""
        start = time.perf_counter()
        out = self.inner.forecast(state, ctx)
        self.worst[-1] += time.perf_counter() - start
        return out


def one(args: tuple[fs.Scenario, str, str, int, bool]) -> dict[str, Any]:
    sc, strategy, method, seed, timed = args
    mapper = sc.with_overrides({"estimation.method": method}).estimation.mapper
    timer = TimedMapper(mapper) if timed and method != "paper" else None
    res = fs.run_episode(sc, strategy=strategy, seed=seed,
                         mapper=timer if timer is not None else mapper)
    s = res.summary()
    return {"err": s["final_normalized_error"], "e_M": s["final_mapping_error"],
            "cal": s["final_calibration"], "theta": s["diffusion_estimate"],
            "v": s["advection_estimate"], "ms": 1e3 * res.wall_seconds / max(res.steps, 1),
            "worst_ms": 1e3 * max(timer.worst) if timer is not None else float("nan"),
            "curve": res.mapping_error.tolist()}


def run_many(jobs: list[tuple[fs.Scenario, str, str, int, bool]],
             workers: int) -> list[dict[str, Any]]:
    if workers <= 1:
        return [one(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, jobs, chunksize=2))


def fmt(values: Sequence[float], digits: int = 3) -> str:
    s = summarize(values)
    return f"{s.mean:.{digits}f} [{s.ci95[0]:.{digits}f}, {s.ci95[1]:.{digits}f}]"


def _runs_in_band(runs: list[dict[str, Any]]) -> str:
    """How many runs' calibration lies in :data:`CALIBRATION_BAND`, as ``"k/n"``."""
    lo, hi = CALIBRATION_BAND
    cal = np.array([np.nan if r["cal"] is None else r["cal"] for r in runs])
    return f"{int(np.sum((cal >= lo) & (cal <= hi)))}/{len(runs)}"


def _mean_calibration(runs: list[dict[str, Any]]) -> float:
    return float(np.nanmean([np.nan if r["cal"] is None else r["cal"] for r in runs]))


def table(seeds: Sequence[int], workers: int, methods: Sequence[str]) -> None:
    print("\n### Normalised final e_M, mean [95% CI] over seeds; calibration; worst ratio to "
          "`paper`\n")
    print("| scenario | strategy | " + " | ".join(methods) + " | calibration "
          + " / ".join(m for m in methods if m != "paper")
          + " (mean, runs in band) | worst per-seed ratio to paper |")
    print("|---|---|" + "---|" * len(methods) + "---|---|")
    for name, sc in scenarios().items():
        for strategy in STRATEGIES:
            jobs = [(sc, strategy, m, seed, False) for m in methods for seed in seeds]
            out = run_many(jobs, workers)
            by = {m: out[i * len(seeds):(i + 1) * len(seeds)] for i, m in enumerate(methods)}
            cells = [fmt([r["err"] for r in by[m]]) for m in methods]
            cal = " / ".join(f"{_mean_calibration(by[m]):.3f} ({_runs_in_band(by[m])})"
                             for m in methods if m != "paper")
            ratios = []
            for m in methods:
                if m == "paper":
                    continue
                worst = max(a["e_M"] / b["e_M"] for a, b in zip(by[m], by["paper"], strict=True))
                ratios.append(f"{m} {worst:.3f}" + (" **over**" if worst > NEVER_WORSE else ""))
            print(f"| {name} | {strategy} | " + " | ".join(cells) + f" | {cal} | "
                  + ", ".join(ratios) + " |", flush=True)


def perseed(seeds: Sequence[int], workers: int, methods: Sequence[str],
            only: Sequence[str] = ()) -> None:
    print("\n### Per seed: worst ratio to `paper` (seeds over 1.02), mean normalised e_M, "
          "calibration per run (in [0.85, 0.99] / runs, min, max)\n")
    print("| scenario | strategy | mapper | worst ratio (over) | mean e_M | calibration |")
    print("|---|---|---|---|---|---|")
    found = scenarios()
    found.update({p.stem: fs.load_scenario(p) for p in MISFIT})
    lo, hi = CALIBRATION_BAND
    for name, sc in found.items():
        if only and name not in only:
            continue
        for strategy in STRATEGIES:
            jobs = [(sc, strategy, m, seed, False) for m in methods for seed in seeds]
            out = run_many(jobs, workers)
            by = {m: out[i * len(seeds):(i + 1) * len(seeds)] for i, m in enumerate(methods)}
            for m in methods:
                if m == "paper":
                    continue
                ratio = np.array([a["e_M"] / b["e_M"]
                                  for a, b in zip(by[m], by["paper"], strict=True)])
                cal = np.array([np.nan if r["cal"] is None else r["cal"] for r in by[m]])
                inside = int(np.sum((cal >= lo) & (cal <= hi)))
                err = np.mean([r["err"] for r in by[m]])
                print(f"| {name} | {strategy} | {m} | {ratio.max():.3f} "
                      f"({int(np.sum(ratio > NEVER_WORSE))}) | {err:.4f} | {inside}/{len(seeds)}, "
                      f"{np.nanmin(cal):.3f}, {np.nanmax(cal):.3f} |", flush=True)


def identify(seeds: Sequence[int], workers: int, methods: Sequence[str]) -> None:
    print("\n### Identification: θ from a prior of 0.05 (true 0.1), v from zero\n")
    print("| scenario | method | final θ mean [range] | final v mean | |θ-θ*|/θ* ≤ 10% | "
          "max |v-v*| ≤ 0.02 | e_M learned / known per seed (mean, median, worst) | "
          "mean e_M learned / mean e_M known |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("paper", "three-sources", "advection"):
        sc = fs.load_scenario(name)
        learn = sc.with_overrides({"estimation.identify": ["diffusion", "advection"],
                                   "estimation.prior_diffusion": 0.5 * sc.field.diffusion,
                                   "estimation.prior_advection": [0.0, 0.0]})
        truth_v = np.asarray(sc.field.advection)
        for m in methods:
            if m == "paper":
                continue
            known = run_many([(sc, "proposed", m, s, False) for s in seeds], workers)
            learned = run_many([(learn, "proposed", m, s, False) for s in seeds], workers)
            theta = np.array([r["theta"] for r in learned])
            v = np.array([r["v"] for r in learned])
            rel = np.abs(theta - sc.field.diffusion) / sc.field.diffusion
            dv = np.abs(v - truth_v).max(axis=1)
            ratio = [a["e_M"] / b["e_M"] for a, b in zip(learned, known, strict=True)]
            of_means = (np.mean([r["e_M"] for r in learned])
                        / np.mean([r["e_M"] for r in known]))
            print(f"| {name} | {m} | {theta.mean():.4f} [{theta.min():.4f}, {theta.max():.4f}] "
                  f"| [{v[:, 0].mean():.3f}, {v[:, 1].mean():.3f}] | "
                  f"{int((rel <= 0.1).sum())}/{len(seeds)} | {int((dv <= 0.02).sum())}/"
                  f"{len(seeds)} | {np.mean(ratio):.2f}, {np.median(ratio):.2f}, "
                  f"{np.max(ratio):.2f} | {of_means:.2f} |", flush=True)


def cost(seeds: Sequence[int], methods: Sequence[str]) -> None:
    print("\n### Cost per step (one process, `proposed` on `paper`)\n")
    print("| method | 100²: ms per step (amortised) | worst single step, ms | "
          "256²: ms per step | 256² / 100² |")
    print("|---|---|---|---|---|")
    sc = fs.load_scenario("paper")
    big = sc.with_overrides({"domain.size": [256, 256]})
    few = seeds[: min(3, len(seeds))]
    for m in methods:
        small = [one((sc, "proposed", m, s, True)) for s in few]
        large = [one((big, "proposed", m, s, True)) for s in few[:1]]
        a = min(r["ms"] for r in small)
        b = min(r["ms"] for r in large)
        worst = max(r["worst_ms"] for r in small)
        print(f"| {m} | {a:.3f} | {worst:.1f} | {b:.3f} | {b / a:.1f} |", flush=True)


def curves(seeds: Sequence[int], workers: int, methods: Sequence[str], folder: Path) -> None:
    from fieldseek.plotting import plot_mapping_error

    sc = fs.load_scenario("paper")
    mean, bands = {}, {}
    for m in methods:
        out = run_many([(sc, "proposed", m, s, False) for s in seeds], workers)
        table_ = np.array([r["curve"] for r in out])
        mean[m] = table_.mean(axis=0)
        stats = [summarize(table_[:, k]) for k in range(table_.shape[1])]
        bands[m] = (np.array([s.ci95[0] for s in stats]), np.array([s.ci95[1] for s in stats]))
    path = folder / "reconstruction_error.png"
    plot_mapping_error(mean, path, sc.field.dt, bands,
                       title=f"paper / proposed: mean e_M per mapper over {len(seeds)} seeds "
                             "(95% band)")
    print(f"\nwrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("studies", nargs="*", default=["table", "identify", "cost", "curves"])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", default="",
                        help="perseed: comma-separated scenario names (default: all)")
    parser.add_argument("--methods", default=",".join(fs.available_mappers()))
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="curves: the folder for reconstruction_error.png (needed by it)")
    args = parser.parse_args()
    if "curves" in args.studies and args.out is None:
        args.studies = [st for st in args.studies if st != "curves"]
        print("note: the curves study draws a figure; give --out DIR to run it")
    seeds = list(range(args.seeds))
    methods = [m for m in args.methods.split(",") if m]
    if "paper" not in methods:
        methods.insert(0, "paper")
    for study in args.studies:
        if study == "table":
            table(seeds, args.workers, methods)
        elif study == "perseed":
            perseed(seeds, args.workers, methods, [n for n in args.only.split(",") if n])
        elif study == "identify":
            identify(seeds, args.workers, methods)
        elif study == "cost":
            cost(seeds, methods)
        elif study == "curves":
            curves(seeds, args.workers, methods, Path(args.out))
        else:
            raise SystemExit(f"unknown study {study!r}")


if __name__ == "__main__":
    main()
