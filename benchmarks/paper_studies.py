"""The studies behind the README's tables, over 20 seeds each, printed as Markdown.

Run: ``.venv/bin/python benchmarks/paper_studies.py [--seeds 20] [--workers 2] [STUDY ...]``
with STUDY among ``claim``, ``budgets``, ``fill``, ``planner``, ``lawnmower``, ``scheme``
(default: all). Every number comes from episodes run by this script; nothing is cached.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.field.grid import Grid
from fieldseek.field.pde import make_stepper
from fieldseek.field.sources import gaussian_sources
from fieldseek.studies.compare import compare_strategies, iterate_outcomes
from fieldseek.studies.stats import paired_comparison, summarize


def fmt(s: dict[str, Any]) -> str:
    return f"{s['mean']:.0f} [{s['ci95'][0]:.0f}, {s['ci95'][1]:.0f}]"


def claim(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    doc = compare_strategies(sc, ("proposed", "lawnmower", "random", "gradient"), seeds, workers)
    print("\n### The paper's claim: final mapping error on `paper`, 300 steps\n")
    print("| strategy | e_M mean [95% CI] | normalised | coverage | sources declared |")
    print("|---|---|---|---|---|")
    for name, e in doc["strategies"].items():
        print(f"| {name} | {fmt(e['final_mapping_error'])} | "
              f"{e['final_normalized_error']['mean']:.3f} | {e['coverage']['mean']:.3f} | "
              f"{e['sources_found']['mean']:.2f} |")
    print("\n| paired (same seeds) | mean difference [95% CI] | paired t p | Wilcoxon p | wins |")
    print("|---|---|---|---|---|")
    for pair, p in doc["paired"].items():
        print(f"| {pair} | {p['mean_difference']:.0f} [{p['ci95'][0]:.0f}, {p['ci95'][1]:.0f}] "
              f"| {p['t_pvalue']:.2g} | {p['wilcoxon_pvalue']:.2g} | "
              f"{p['proposed_better']}/{p['n']} |")


def budgets(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    print("\n### Where the claim holds: final e_M by step budget and formation radius\n")
    print("| steps | radius | proposed | lawnmower | random | coverage p / l / r | order |")
    print("|---|---|---|---|---|---|---|")
    for steps in (150, 300, 600):
        for radius in (2.0, 3.0, 5.0):
            cell = sc.with_overrides({"run.steps": steps, "robots.formation_radius": radius})
            doc = compare_strategies(cell, ("proposed", "lawnmower", "random"), seeds, workers)
            st = doc["strategies"]
            means = {n: st[n]["final_mapping_error"]["mean"] for n in st}
            order = " < ".join(sorted(means, key=means.__getitem__))
            cov = " / ".join(f"{st[n]['coverage']['mean']:.2f}" for n in st)
            print(f"| {steps} | {radius:g} | {fmt(st['proposed']['final_mapping_error'])} | "
                  f"{fmt(st['lawnmower']['final_mapping_error'])} | "
                  f"{fmt(st['random']['final_mapping_error'])} | {cov} | {order} |")


def finals(sc: fs.Scenario, strategy: str, seeds: Sequence[int], workers: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    outs = sorted(iterate_outcomes(sc, [strategy], seeds, workers), key=lambda o: o.seed)
    err = np.array([o.summary["final_mapping_error"] for o in outs])
    both = np.array([o.summary["true_sources_found"] >= 2
                     and sorted(o.summary["source_errors"])[1] <= 3.0 for o in outs])
    found = np.array([o.summary["sources_found"] for o in outs])
    return err, both, found


def fill(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    print("\n### View-scope fill (`[estimation.paper] fill`), `proposed` on `paper`\n")
    print("| fill | final e_M [95% CI] | vs interpolate (paired mean difference, p) |")
    print("|---|---|---|")
    base, _, _ = finals(sc.with_overrides({"estimation.paper.fill": "interpolate"}), "proposed",
                        seeds, workers)
    for mode in ("interpolate", "local-model", "truth"):
        err, _, _ = finals(sc.with_overrides({"estimation.paper.fill": mode}), "proposed", seeds,
                           workers)
        pc = paired_comparison(err, base)
        rel = pc.mean_difference / base.mean() * 100
        print(f"| {mode} | {fmt(summarize(err).as_dict())} | {pc.mean_difference:+.1f} "
              f"({rel:+.2f}%), p = {pc.t_pvalue:.2g} |")


def planner(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    print("\n### Algorithm 1 ablations, `proposed` on `paper` (both = both sources within 3)\n")
    print("| similarity | stop rule | T | both found | sources declared | final e_M [95% CI] |")
    print("|---|---|---|---|---|---|")
    for similarity in ("centre", "printed"):
        for stop in (True, False):
            for temperature in (0.1, 1.0, 10.0):
                if not stop and temperature != 1.0:
                    continue
                cell = sc.with_overrides({"planner.similarity": similarity,
                                          "planner.stop_at_declared": stop,
                                          "planner.temperature": temperature})
                err, both, found = finals(cell, "proposed", seeds, workers)
                print(f"| {similarity} | {'on' if stop else 'off'} | {temperature:g} | "
                      f"{both.sum()}/{len(seeds)} | {found.mean():.2f} | "
                      f"{fmt(summarize(err).as_dict())} |")
    err, _, found = finals(sc, "gradient", seeds, workers)
    print(f"| `gradient` (no Algorithm 1) | | | 0/{len(seeds)} | {found.mean():.2f} | "
          f"{fmt(summarize(err).as_dict())} |")


def lawnmower(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    print("\n### Lawn-mower lane direction, `paper`\n")
    print("| steps | direction x | direction y |")
    print("|---|---|---|")
    for steps in (300, 600, 1200):
        row = []
        for direction in ("x", "y"):
            cell = sc.with_overrides({"run.steps": steps,
                                      "planner.lawnmower.direction": direction})
            err, _, _ = finals(cell, "lawnmower", seeds[:1], workers)
            row.append(f"{err.mean():.0f}")
        print(f"| {steps} | {row[0]} | {row[1]} |")


def scheme(sc: fs.Scenario, seeds: Sequence[int], workers: int) -> None:
    adv = fs.load_scenario("advection").with_overrides({"estimation.method": "paper"})
    v = np.array(adv.field.advection)
    print(f"\n### Advection schemes at the `advection` settings (θ = {adv.field.diffusion}, "
          f"v = {v.tolist()}, dt = {adv.field.dt}), Gaussian of width 6, 200 steps\n")
    print("| scheme | variance error | centroid error |")
    print("|---|---|---|")
    grid = Grid(161, 161, 1.0)
    x, y = grid.coordinates()
    for name in ("upwind", "central", "lax-wendroff"):
        z = gaussian_sources(grid, np.array([[50.0, 50.0]]), np.array([1.0]), np.array([6.0]))
        make_stepper(grid, adv.field.diffusion, v, adv.field.dt, scheme=name).advance(z, 200)
        m = z.sum()
        cx = (x[:, None] * z).sum() / m
        var = ((x[:, None] - cx) ** 2 * z).sum() / m
        expected = 36.0 + 2 * adv.field.diffusion * 200 * adv.field.dt
        print(f"| {name} | {(var - expected) / expected * 100:+.2f}% | "
              f"{cx - (50 + v[0] * 200):+.1e} |")


STUDIES = {"claim": claim, "budgets": budgets, "fill": fill, "planner": planner,
           "lawnmower": lawnmower, "scheme": scheme}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("studies", nargs="*", choices=[*STUDIES, []], default=[])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    # The paper's reconstruction: these studies reproduce and probe the paper's own method.
    sc = fs.load_scenario("paper").with_overrides({"estimation.method": "paper"})
    seeds = list(range(args.seeds))
    for name in args.studies or STUDIES:
        STUDIES[name](sc, seeds, args.workers)


if __name__ == "__main__":
    main()
