"""``informative`` against ``proposed`` on source layouts nobody tuned on.

Run: ``.venv/bin/python benchmarks/informative_layouts.py [--layouts 20] [--seeds 3]
[--workers 1] [--method plume] [--steps 600] [--first-layout 0] [--set KEY=VALUE ...]``
(the defaults are the README's study).

The built-in scenarios are three layouts; a planner tuned on them may only be good there.
Here each layout ``i`` is drawn from its own generator (``default_rng(LAYOUT_SEED + i)``):
two sources for an even ``i``, three for an odd one, each at a uniform position in
[15, 85]² (the built-ins' sources lie 20–30 units inside their walls), amplitude uniform in
[3, 10] and width uniform in [6, 8] (the built-ins' range); everything else is
``three-sources``' (start (10, 10), 100 × 100, θ = 0.1, no wind). For each layout and strategy
it runs ``--seeds`` seeds and prints the median steps to a normalised e_M of 0.05 ("never":
not within ``--steps``), then over the layouts: how many ``informative`` is faster in, and the
median over layouts of the ratio informative / proposed (a layout where ``proposed`` never
gets there counts as ratio 0, one where ``informative`` never does as +inf); and the paired
difference informative − proposed of the normalised e_M at 150, 300 and ``--steps`` steps over
every layout and seed, with the layouts where ``informative`` is worse by more than 0.02.
``--set planner.KEY=VALUE`` applies to every layout (a sweep of one key).
"""

from __future__ import annotations

import argparse
import math
import tomllib
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

import fieldseek as fs
from fieldseek.studies.stats import paired_comparison
from informative_study import TARGET, steps_to_error

LAYOUT_SEED = 1000
STRATEGIES = ("informative", "proposed")


def layout(i: int) -> list[dict[str, Any]]:
    """The sources of layout ``i`` (see the module docstring)."""
    rng = np.random.default_rng(LAYOUT_SEED + i)
    return [{"position": [float(x) for x in rng.uniform(15.0, 85.0, 2)],
             "amplitude": float(rng.uniform(3.0, 10.0)),
             "width": float(rng.uniform(6.0, 8.0))} for _ in range(2 + i % 2)]


def one(job: tuple[int, str, str, int, int, dict[str, Any]]) -> tuple[float, ...]:
    """Steps to ``TARGET``, then the normalised e_M at each of ``BUDGETS`` (within the run)."""
    i, strategy, method, seed, steps, overrides = job
    sc = fs.load_scenario("three-sources").with_overrides(
        {"field.sources": layout(i), "run.steps": steps, **overrides})
    res = fs.run_episode(sc, strategy=strategy, seed=seed, method=method)
    ne = res.normalized_error
    return (steps_to_error(ne, TARGET),
            *(float(ne[min(b, len(ne) - 1)]) for b in budgets(steps)))


def budgets(steps: int) -> tuple[int, ...]:
    """The budgets whose e_M is compared: 150 and 300 where shorter than the run, and the run."""
    return (*(b for b in (150, 300) if b < steps), steps)


def parse_set(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs, the value read as TOML."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
    return out


def fmt(x: float) -> str:
    return "never" if not math.isfinite(x) else f"{x:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--layouts", type=int, default=20)
    parser.add_argument("--first-layout", type=int, default=0)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--method", default="plume")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    overrides = parse_set(args.set)
    ids = range(args.first_layout, args.first_layout + args.layouts)
    jobs = [(i, st, args.method, s, args.steps, overrides)
            for i in ids for st in STRATEGIES for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        table = np.array(list(pool.map(one, jobs)))
    table = table.reshape(len(ids), len(STRATEGIES), args.seeds, table.shape[-1])
    out = table[..., 0]
    med = np.median(out, axis=2)
    print(f"median steps to normalised e_M <= {TARGET} ({args.seeds} seeds per layout, "
          f"mapper {args.method}{', ' + str(overrides) if overrides else ''})")
    print("| layout | sources (x, y, amplitude) | informative | proposed |")
    print("|---|---|---|---|")
    for row, i in zip(med, ids, strict=True):
        where = "; ".join(f"({s['position'][0]:.0f}, {s['position'][1]:.0f}, "
                          f"{s['amplitude']:.1f})" for s in layout(i))
        print(f"| {i} | {where} | {fmt(row[0])} | {fmt(row[1])} |")
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isinf(med[:, 1]), 0.0, med[:, 0] / med[:, 1])
    faster = int(np.sum(med[:, 0] < med[:, 1]))
    print(f"informative faster in {faster} of {len(ids)} layouts; median ratio "
          f"informative / proposed {np.median(ratio):.2f}")
    print("final normalised e_M, informative - proposed over every layout and seed "
          "(paired mean [95% CI]; layouts whose mean difference is above +0.02):")
    for k, b in enumerate(budgets(args.steps), start=1):
        diff = table[:, 0, :, k] - table[:, 1, :, k]
        p = paired_comparison(table[:, 0, :, k].ravel(), table[:, 1, :, k].ravel())
        worse = [int(i) for i, d in zip(ids, diff.mean(axis=1), strict=True) if d > 0.02]
        print(f"  {b} steps: {p.mean_difference:+.4f} [{p.ci95[0]:+.4f}, {p.ci95[1]:+.4f}]; "
              f"worse in {worse or 'none'}")


if __name__ == "__main__":
    main()
