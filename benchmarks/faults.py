"""Sensor faults against the clean case: ``paper``, ``proposed``, 20 seeds (issue 14).

Run: ``NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/faults.py [--seeds N] [--workers W]``.

For each case it runs the same seeds and prints, against the clean case:

* the filter's gradient-angle error: per episode the median over steps of the angle between
  ``res.gradient_estimate`` and ``res.gradient_true`` (degrees), then the median over seeds;
* the value error: the same with ``|value_estimate − value_true|``;
* ``both``: seeds in which both true sources were found (``true_sources_found == 2``);
* the final mapping error e_M (mean over seeds) and its ratio to the clean case's;
* rejected readings (total and as a fraction of the reading slots: N per step, N·S for a
  camera, whose slots past the grid or the square hold no node), robots excluded and the
  exclusion lag after ``stuck_step``, and whether any recorded array holds a NaN.

Steps before :data:`SETTLE_STEPS` are left out of the error medians (the prior of step 0).
Targets (issue 14): outliers 5 % × 50σ: angle ≤ 1.5 × clean, both ≥ 18/20, e_M within 5 %;
stuck from step 50: excluded within 15 steps in ≥ 18/20, both ≥ 18/20; bursts 20 % of steps in
runs of 10: no NaN, both ≥ 16/20; clean: the gate rejects ≤ 0.5 % of readings.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

import fieldseek as fs

#: Steps left out of the error medians at the start of an episode (the prior's).
SETTLE_STEPS = 10
#: The cases: name -> scenario overrides.
CASES: dict[str, dict[str, Any]] = {
    "clean": {},
    "outliers 5% x 50": {"robots.outlier_rate": 0.05, "robots.outlier_scale": 50.0},
    "stuck from 50": {"robots.stuck_step": 50},
    "bursts 20% x 10": {"robots.burst_dropout": 0.2, "robots.burst_length": 10.0},
    "camera h=3": {"robots.sensing": "camera", "robots.camera_half_width": 3.0},
    "camera h=3 + outliers": {"robots.sensing": "camera", "robots.camera_half_width": 3.0,
                              "robots.outlier_rate": 0.05},
}
#: Arrays checked for NaN.
_CHECKED = ("mapping_error", "center", "robots", "value_estimate", "gradient_estimate",
            "value_std", "gradient_std", "estimate_snapshots")


def one_run(case: str, seed: int) -> dict[str, Any]:
    """Run one episode of a case and reduce it to the benchmark's figures."""
    sc = fs.load_scenario("paper").with_overrides({"estimation.method": "paper"})
    overrides = CASES[case]
    if overrides:
        sc = sc.with_overrides(overrides)
    res = fs.run_episode(sc, strategy="proposed", seed=seed)
    g, gt = res.gradient_estimate[SETTLE_STEPS:], res.gradient_true[SETTLE_STEPS:]
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero gradient has no angle
        cos = np.sum(g * gt, axis=1) / (np.linalg.norm(g, axis=1) * np.linalg.norm(gt, axis=1))
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    value = np.abs(res.value_estimate - res.value_true)[SETTLE_STEPS:]
    per = 1
    if sc.robots.sensing == "camera":
        from fieldseek.robots.sensors import camera_patch_side

        per = camera_patch_side(sc.robots.camera_half_width, sc.grid.spacing) ** 2
    stuck = sc.robots.stuck_step
    excluded = res.excluded_robots
    return {
        "angle": float(np.nanmedian(angle)), "value": float(np.nanmedian(value)),
        "both": res.summary()["true_sources_found"] == 2,
        "final": float(res.mapping_error[-1]),
        "rejected": int(res.rejected_readings.sum()),
        "readings": (res.steps + 1) * sc.robots.count * per,
        "excluded": int((excluded >= 0).sum()),
        "lag": int(excluded[0] - stuck) if stuck > 0 and excluded[0] >= 0 else None,
        "nan": any(bool(np.isnan(getattr(res, name)).any()) for name in _CHECKED),
        "step_us": res.wall_seconds / res.steps * 1e6,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--cases", default=",".join(CASES))
    args = parser.parse_args()
    cases = args.cases.split(",")
    jobs = [(c, s) for c in cases for s in range(args.seeds)]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            runs = list(pool.map(one_run, *zip(*jobs, strict=True)))
    else:
        runs = [one_run(c, s) for c, s in jobs]
    by_case: dict[str, list[dict[str, Any]]] = {c: [] for c in cases}
    for (case, _), run in zip(jobs, runs, strict=True):
        by_case[case].append(run)
    clean = by_case.get("clean")
    base_angle = float(np.median([r["angle"] for r in clean])) if clean else np.nan
    base_final = float(np.mean([r["final"] for r in clean])) if clean else np.nan
    print(f"paper / proposed, {args.seeds} seeds; errors: medians over seeds of per-episode "
          f"medians (steps >= {SETTLE_STEPS})")
    print("| case | angle error ° (× clean) | value error | both found | final e_M (× clean) | "
          "rejected (of slots) | excluded, lag (steps) | NaN |")
    print("|---|---|---|---|---|---|---|---|")
    for case, rs in by_case.items():
        angle = float(np.median([r["angle"] for r in rs]))
        value = float(np.median([r["value"] for r in rs]))
        final = float(np.mean([r["final"] for r in rs]))
        both = sum(r["both"] for r in rs)
        rejected = sum(r["rejected"] for r in rs)
        readings = sum(r["readings"] for r in rs)
        lags = [r["lag"] for r in rs if r["lag"] is not None]
        lag_text = "-"
        if any(r["excluded"] for r in rs):
            within = sum(1 for lag in lags if lag <= 15)
            lag_text = (f"{sum(r['excluded'] for r in rs)} robots; lag median "
                        f"{np.median(lags) if lags else float('nan'):g}, <= 15 in {within}/"
                        f"{len(rs)}")
        print(f"| {case} | {angle:.2f} ({angle / base_angle:.2f}) | {value:.4f} | "
              f"{both}/{len(rs)} | {final:.0f} ({final / base_final:.3f}) | {rejected} "
              f"({rejected / readings:.2e}) | {lag_text} | "
              f"{'yes' if any(r['nan'] for r in rs) else 'no'} |")


if __name__ == "__main__":
    main()
