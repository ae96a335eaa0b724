"""The field suite: every mapper on fields it was not built around (issue 21, item 2).

Run: ``python benchmarks/field_suite.py --out DIR [--seeds 10] [--steps 300] [--workers 2]
[--fields a,b] [--mappers paper,plume,enkf] [--strategies proposed,random]``.

The fields are the built-in scenarios and the TOMLs of ``benchmarks/fields/`` (:data:`FIELDS`):
walls near a plume, a source switched on late, a rate change, a strong wind with an emitter
and a puff, four weak sources, a tilted streak, the non-Gaussian example field, θ(x, y) with
a turning wind from our own simulator, and a truth from another solver (py-pde, written into
``--out`` by ``benchmarks/fields/make_pypde_truth.py`` when missing; skipped with a line when
py-pde is not installed).

For each field × strategy × seed the mappers run one after the other on the same episode:
the planners read the robots' filter, not the map, so with the same seed every mapper sees
the same readings (checked: the centre's path and the filter's values must be identical, and
a row says ``paired = False`` otherwise). Per field × mapper × strategy it prints the median
and worst (largest) normalised final e_M over the seeds, the median and worst per-seed ratio
to the ``paper`` mapper's final e_M, the median final calibration on signal nodes
(``final_calibration``) and on all nodes, and the median cost per step of the episode in ms
(planner, truth and mapper together, as run here). ``suite.csv`` and ``suite.json`` in
``--out`` hold the table, ``runs.csv`` every run.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs

HERE = Path(__file__).resolve().parent
SUITE = HERE / "fields"
#: Built-in scenarios, then the suite's own fields (files in benchmarks/fields/).
BUILT_INS = ("paper", "advection", "three-sources")
FIELDS: dict[str, str | Path] = {
    **{name: name for name in BUILT_INS},
    **{name: SUITE / f"{name}.toml" for name in (
        "dirichlet-wall", "neumann-wall", "switch-on", "rate-change", "strong-wind",
        "weak-sources", "streak", "non-gaussian", "theta-wind", "pypde-truth")},
}
#: The field replayed from another solver, and the file its truth is written to in --out.
PYPDE_FIELD = "pypde-truth"
PYPDE_FILE = "pypde-truth.nc"
MAPPERS = ("paper", "plume", "enkf")
STRATEGIES = ("proposed", "random")
#: The mapper the ratios are taken to.
REFERENCE = "paper"


def _pypde_truth(out: Path) -> Path | None:
    """The py-pde truth in ``out``, written when missing; None when py-pde is absent."""
    path = out / PYPDE_FILE
    if path.exists():
        return path
    if importlib.util.find_spec("pde") is None:
        print(f"skipped {PYPDE_FIELD}: py-pde is not installed (pip install '.[bench]')")
        return None
    sys.path.insert(0, str(SUITE))
    from make_pypde_truth import write

    print(f"writing {path} with py-pde (a few minutes the first time: numba compiles)")
    return write(path)


def load_field(name: str, out: Path, steps: int) -> fs.Scenario | None:
    """The scenario of one field with ``run.steps = steps`` (None: skipped, said why).

    Parameters
    ----------
    name : str
        A key of :data:`FIELDS`.
    out : Path
        The output folder (where the py-pde truth is kept).
    steps : int
        Step budget.

    Returns
    -------
    Scenario or None
        The field's scenario.
    """
    overrides: dict[str, Any] = {"run.steps": steps}
    if name == PYPDE_FIELD:
        truth = _pypde_truth(out)
        if truth is None:
            return None
        overrides["field.truth"] = str(truth.resolve())
    return fs.load_scenario(FIELDS[name], overrides)


def run_seed(scenario: fs.Scenario, strategy: str, seed: int,
             mappers: Sequence[str]) -> list[dict[str, Any]]:
    """Every mapper on one episode (same seed, same readings); one row per mapper.

    Parameters
    ----------
    scenario : Scenario
        The field.
    strategy : str
        The planner.
    seed : int
        The episode's seed.
    mappers : sequence of str
        Mapper names.

    Returns
    -------
    list of dict
        ``field, strategy, seed, mapper, e_m, calibration, calibration_all, ms_per_step,
        paired``.
    """
    rows, first = [], None
    for mapper in mappers:
        start = time.perf_counter()
        res = fs.run_episode(scenario, strategy=strategy, seed=seed, method=mapper)
        wall = time.perf_counter() - start
        path = (res.center, res.value_estimate)
        first = path if first is None else first
        summary = res.summary()
        rows.append({
            "field": scenario.name, "strategy": strategy, "seed": seed, "mapper": mapper,
            "e_m": float(res.normalized_error[-1]),
            "calibration": summary["final_calibration"],
            "calibration_all": summary["final_calibration_all"],
            "ms_per_step": 1e3 * wall / res.steps,
            "paired": bool(all(np.array_equal(a, b) for a, b in zip(path, first, strict=True))),
        })
    return rows


def _median(values: Sequence[float | None]) -> float:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(finite)) if finite else float("nan")


def aggregate(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The table: one row per field × strategy × mapper (see the module docstring).

    Parameters
    ----------
    runs : sequence of dict
        The rows of :func:`run_seed`.

    Returns
    -------
    list of dict
        ``field, strategy, mapper, seeds, e_m_median, e_m_worst, ratio_median, ratio_worst,
        calibration_median, calibration_all_median, ms_per_step, paired``.
    """
    reference = {(r["field"], r["strategy"], r["seed"]): r["e_m"] for r in runs
                 if r["mapper"] == REFERENCE}
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((r["field"], r["strategy"], r["mapper"]), []).append(r)
    table = []
    for (name, strategy, mapper), rows in groups.items():
        e = np.array([r["e_m"] for r in rows])
        ratios = [r["e_m"] / reference[name, strategy, r["seed"]] for r in rows
                  if reference.get((name, strategy, r["seed"]), 0.0) > 0.0]
        table.append({
            "field": name, "strategy": strategy, "mapper": mapper, "seeds": len(rows),
            "e_m_median": float(np.median(e)), "e_m_worst": float(np.max(e)),
            "ratio_median": _median(ratios),
            "ratio_worst": float(np.max(ratios)) if ratios else float("nan"),
            "calibration_median": _median([r["calibration"] for r in rows]),
            "calibration_all_median": _median([r["calibration_all"] for r in rows]),
            "ms_per_step": _median([r["ms_per_step"] for r in rows]),
            "paired": all(r["paired"] for r in rows),
        })
    order = {n: i for i, n in enumerate(FIELDS)}
    table.sort(key=lambda t: (order.get(t["field"], len(order)), t["strategy"], t["mapper"]))
    return table


def _cell(x: Any) -> str:
    if isinstance(x, float):
        return "—" if not np.isfinite(x) else f"{x:.3f}" if abs(x) < 100 else f"{x:.0f}"
    return str(x)


def markdown(table: Sequence[dict[str, Any]]) -> str:
    """The table as Markdown, one row per field × strategy × mapper."""
    head = ("| field | strategy | mapper | e_M median | e_M worst | ratio to paper median | "
            "worst | calibration (signal) | calibration (all) | ms/step |")
    lines = [head, "|" + "---|" * 10]
    for t in table:
        flag = "" if t["paired"] else " (unpaired!)"
        lines.append("| " + " | ".join([
            t["field"], t["strategy"], t["mapper"] + flag, _cell(t["e_m_median"]),
            _cell(t["e_m_worst"]), _cell(t["ratio_median"]), _cell(t["ratio_worst"]),
            _cell(t["calibration_median"]), _cell(t["calibration_all_median"]),
            _cell(t["ms_per_step"])]) + " |")
    return "\n".join(lines) + "\n"


def _finite(table: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows with NaN (no value: a mapper without σ, no ratio) as None (JSON null)."""
    return [{k: None if isinstance(v, float) and not np.isfinite(v) else v
             for k, v in row.items()} for row in table]


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _jobs(fields: dict[str, fs.Scenario], strategies: Sequence[str],
          seeds: Sequence[int]) -> Iterator[tuple[fs.Scenario, str, int]]:
    for sc in fields.values():
        for strategy in strategies:
            for seed in seeds:
                yield sc, strategy, seed


def warm_up(mappers: Sequence[str]) -> None:
    """Compile every mapper's kernels in this process (a few steps of ``paper``).

    So that the first episode's cost per step is not its compile time.
    """
    sc = fs.load_scenario("paper", {"run.steps": 3})
    for mapper in mappers:
        fs.run_episode(sc, method=mapper)


def run_suite(fields: dict[str, fs.Scenario], strategies: Sequence[str], seeds: Sequence[int],
              mappers: Sequence[str], workers: int) -> list[dict[str, Any]]:
    """Every field × strategy × seed, the mappers paired within each; the rows of all runs."""
    jobs = list(_jobs(fields, strategies, seeds))
    runs: list[dict[str, Any]] = []
    if workers <= 1:
        warm_up(mappers)
        for n, (sc, strategy, seed) in enumerate(jobs, 1):
            runs += run_seed(sc, strategy, seed, mappers)
            print(f"  {n}/{len(jobs)} {sc.name} {strategy} seed {seed}", flush=True)
        return runs
    with ProcessPoolExecutor(max_workers=workers, initializer=warm_up,
                             initargs=(tuple(mappers),)) as pool:
        futures = [pool.submit(run_seed, sc, s, seed, mappers) for sc, s, seed in jobs]
        for n, fut in enumerate(futures, 1):
            runs += fut.result()
            if n % max(1, len(jobs) // 20) == 0:
                print(f"  {n}/{len(jobs)} episodes", flush=True)
    return runs


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..N-1 (>= 1)")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--fields", default=",".join(FIELDS))
    parser.add_argument("--mappers", default=",".join(MAPPERS))
    parser.add_argument("--strategies", default=",".join(STRATEGIES))
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    names = [n for n in args.fields.split(",") if n]
    unknown = [n for n in names if n not in FIELDS]
    if unknown or args.seeds < 1:
        print(f"unknown field(s) {', '.join(unknown)} (known: {', '.join(FIELDS)})" if unknown
              else "--seeds must be >= 1", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    loaded = {n: load_field(n, args.out, args.steps) for n in names}
    fields = {n: sc for n, sc in loaded.items() if sc is not None}
    mappers = [m for m in args.mappers.split(",") if m]
    strategies = [s for s in args.strategies.split(",") if s]
    start = time.perf_counter()
    runs = run_suite(fields, strategies, range(args.seeds), mappers, args.workers)
    table = aggregate(runs)
    text = markdown(table)
    print(text)
    print(f"{len(runs)} runs, {args.seeds} seeds x {args.steps} steps, "
          f"{time.perf_counter() - start:.0f} s on {args.workers} worker(s), "
          f"{os.cpu_count()} cores")
    _write(args.out / "suite.md", text)
    _write(args.out / "suite.csv", _csv(table))
    _write(args.out / "runs.csv", _csv(runs))
    _write(args.out / "suite.json", json.dumps(
        {"seeds": args.seeds, "steps": args.steps, "table": _finite(table)}, indent=1,
        allow_nan=False) + "\n")
    print(f"wrote {args.out / 'suite.csv'}, suite.json, suite.md and runs.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
