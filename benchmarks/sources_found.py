"""Issue 23's check: does each strategy find every true source, and in which seeds not.

Run: ``.venv/bin/python benchmarks/sources_found.py --out D [--seeds 40] [--first-seed 20]
[--workers 2] [--scenarios advection,four-weak,paper,three-sources]
[--strategies proposed,informative] [--method M] [--set KEY=VALUE ...]``.

Each (scenario, strategy, seed) is one episode of the scenario's own budget and mapper
(``--method`` overrides the mapper). For each scenario × strategy it prints the seeds in
which every true source was found, the mean number found, the seeds that missed a source
(with how many they found), the median final normalised e_M and the median steps to a
normalised e_M of 0.05. ``four-weak`` is ``examples/four-weak.toml`` (peaks 1.5, 1, 0.7,
0.5), for which it also prints the seeds finding at least 3 of the 4. The table is written to
``D/sources_found.md`` and the per-seed rows to ``D/sources_found.csv``.
"""

from __future__ import annotations

import argparse
import csv
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs

HERE = Path(__file__).resolve().parent
EXAMPLES = {"four-weak": HERE.parent / "examples" / "four-weak.toml",
            "non-gaussian": HERE.parent / "examples" / "non-gaussian.toml"}
#: The normalised e_M whose first lasting crossing is reported.
TARGET = 0.05


def scenario(name: str) -> fs.Scenario:
    """A built-in or one of the examples named in ``EXAMPLES``."""
    return fs.load_scenario(EXAMPLES.get(name, name))


def steps_to(normalized: np.ndarray, target: float) -> float:
    """First step from which ``normalized`` stays at or below ``target`` (inf: never)."""
    above = np.flatnonzero(~(normalized <= target))
    if above.size == 0:
        return 0.0
    last = int(above[-1])
    return np.inf if last == len(normalized) - 1 else float(last + 1)


def parse_setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as TOML (a bare word stays a string)."""
    key, value = text.split("=", 1)
    try:
        return key, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return key, value


def one(job: tuple[str, str, int, str | None, dict[str, str]]) -> dict[str, Any]:
    """One episode's row."""
    name, strategy, seed, method, overrides = job
    sc = scenario(name).with_overrides(overrides) if overrides else scenario(name)
    res = fs.run_episode(sc, strategy=strategy, seed=seed, method=method)
    match = res.source_match
    found = int(np.unique(match.nearest[match.found]).size)
    return {"scenario": name, "strategy": strategy, "seed": seed, "found": found,
            "true": len(res.true_sources), "declared": len(res.sources_found),
            "final_error": float(res.normalized_error[-1]),
            "steps_to_target": steps_to(res.normalized_error, TARGET),
            "end_reason": res.end_reason}


def summary(rows: list[dict[str, Any]]) -> str:
    """One markdown line per scenario × strategy."""
    lines = ["| scenario | strategy | all found | found mean | ≥ 3 found | misses (seed: found) "
             "| final e_M median | steps to 0.05 median |", "|---" * 8 + "|"]
    keys = sorted({(r["scenario"], r["strategy"]) for r in rows})
    for sc, st in keys:
        group = [r for r in rows if (r["scenario"], r["strategy"]) == (sc, st)]
        n = len(group)
        full = sum(r["found"] == r["true"] for r in group)
        three = sum(r["found"] >= 3 for r in group) if group[0]["true"] >= 4 else None
        misses = ", ".join(f"{r['seed']}: {r['found']}" for r in group
                           if r["found"] < r["true"]) or "none"
        err = float(np.median([r["final_error"] for r in group]))
        steps = float(np.median([r["steps_to_target"] for r in group]))
        three_s = "—" if three is None else f"{three}/{n}"
        lines.append(f"| {sc} | {st} | {full}/{n} | "
                     f"{np.mean([r['found'] for r in group]):.2f} | {three_s} | {misses} | "
                     f"{err:.4f} | {steps:g} |")
    return "\n".join(lines)


def main() -> None:
    """Run the episodes and print / write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the table")
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--first-seed", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scenarios", default="advection,four-weak")
    parser.add_argument("--strategies", default="proposed,informative")
    parser.add_argument("--method", default=None, help="mapper (default: the scenario's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario key to override in every run (repeatable)")
    args = parser.parse_args()
    overrides = dict(parse_setting(kv) for kv in args.set)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(sc, st, seed, args.method, overrides) for sc in args.scenarios.split(",")
            for st in args.strategies.split(",") for seed in seeds]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            rows = list(pool.map(one, jobs))
    else:
        rows = [one(j) for j in jobs]
    table = summary(rows)
    print(table)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sources_found.md").write_text(table + "\n")
    with (args.out / "sources_found.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
