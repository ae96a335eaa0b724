"""Run-level costs of issue 22: start-up, σ on demand, BLAS threads, compare, memory.

Run: ``.venv/bin/python benchmarks/cost.py --out /tmp/cost [--quick] [--skip-rss]``.

Each figure is a ratio of two measurements taken in this one process's session (each side in
fresh subprocesses where the measure is about a process: imports, peak memory, threads), the
two sides interleaved, best of a few rounds. Printed with its target:

* ``import fieldseek`` / ``import numpy, numba`` (target ≤ 1.5), best of 5 fresh
  interpreters; also ``import fieldseek`` plus its episode core (``fs.run_episode``) and
  ``fieldseek --help``, for information.
* σ share of a ``plume`` step: the episode with the σ / expected error computed every step
  (``run.expected_error_every = 1``, what the runner did before) against the default (σ at
  snapshots and the end); at 100² and 400².
* The 8-source plume episode with OpenBLAS's default threads against one thread (the
  runner's pin disabled in the first: ``single_threaded_blas`` replaced by a null context),
  interleaved episode by episode in one subprocess.
* ``fieldseek compare paper --seeds 4 --workers 1`` with the defaults / ``--methods paper``
  (target ≤ 2), wall time of the two commands.
* Peak RSS of a 400-step 1000² episode with the default mapper (target ≤ 600 MiB), in a
  subprocess (``resource.getrusage``), for ``run.precision`` float32 (default) and float64.

``--out`` receives ``cost.json`` with every measurement; nothing is written elsewhere.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Fresh interpreters per import measurement (the best is the figure).
IMPORT_ROUNDS = 5
#: Interleaved rounds of the in-process episode timings.
ROUNDS = 3
#: Targets of issue 22.
IMPORT_TARGET = 1.5
COMPARE_TARGET = 2.0
RSS_TARGET_MIB = 600.0
#: The 8 true sources of the thread measurement, on the paper's 100² domain.
EIGHT_SOURCES = [{"position": [x, y], "amplitude": 8.0, "width": 5.0}
                 for x, y in ((20, 20), (50, 20), (80, 20), (20, 50), (80, 50), (20, 80),
                              (50, 80), (80, 80))]
MIB = 1024.0


def _python(code: str, env: dict[str, str] | None = None) -> str:
    """Run ``code`` in a fresh interpreter with this tree's sources first; its stdout."""
    src = str(Path(__file__).resolve().parent.parent / "src")
    full = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", ""),
            **(env or {})}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env=full).stdout


def import_seconds(statement: str) -> float:
    """Best of :data:`IMPORT_ROUNDS` fresh interpreters: seconds ``statement`` takes."""
    code = (f"import time\nt = time.perf_counter()\n{statement}\n"
            "print(time.perf_counter() - t)")
    return min(float(_python(code)) for _ in range(IMPORT_ROUNDS))


def help_seconds() -> float:
    """Best wall time of ``python -m fieldseek --help`` (a whole interpreter)."""
    best = float("inf")
    for _ in range(IMPORT_ROUNDS):
        start = time.perf_counter()
        _python("import sys; sys.argv = ['fieldseek', '--help']\n"
                "from fieldseek.cli import entry_point\n"
                "try:\n    entry_point()\nexcept SystemExit:\n    pass")
        best = min(best, time.perf_counter() - start)
    return best


def bare_interpreter_seconds(statement: str) -> float:
    """Best wall time of an interpreter that runs ``statement``."""
    best = float("inf")
    for _ in range(IMPORT_ROUNDS):
        start = time.perf_counter()
        _python(statement)
        best = min(best, time.perf_counter() - start)
    return best


def sigma_share(size: int, steps: int) -> dict[str, float]:
    """Seconds per plume step with the σ every step and on demand; the σ's share."""
    import fieldseek as fs

    base = fs.load_scenario("paper").with_overrides({"domain.size": [size, size]})
    cases = {"every step": base.with_overrides({"run.expected_error_every": 1}),
             "on demand": base}
    best = dict.fromkeys(cases, float("inf"))
    fs.run_episode(base, seed=0, steps=5)  # load the kernels
    for seed in range(ROUNDS):
        for name, sc in cases.items():
            res = fs.run_episode(sc, seed=seed, steps=steps)
            best[name] = min(best[name], res.wall_seconds / res.steps)
    return {**best, "sigma_share_before": 1.0 - best["on demand"] / best["every step"]}


_THREAD_PROBE = """
import contextlib, json
import fieldseek as fs
from fieldseek.experiment import runner
cases = {"unpinned": contextlib.nullcontext, "pinned": runner.single_threaded_blas}
sc = fs.load_scenario("paper").with_overrides({"field.sources": %s,
                                               "estimation.plume.max_sources": 8})
fs.run_episode(sc, seed=0, steps=5)
best = dict.fromkeys(cases, float("inf"))
for seed in range(%d):  # interleaved: a slow spell of the machine hits both alike
    for name, pin in cases.items():
        runner.single_threaded_blas = pin
        best[name] = min(best[name], fs.run_episode(sc, seed=seed, steps=%d).wall_seconds)
print(json.dumps(best))
"""


def thread_ratio(steps: int) -> dict[str, float]:
    """Seconds of the 8-source plume episode with the default BLAS threads and with one.

    One subprocess runs both, interleaved episode by episode: "unpinned" replaces the
    runner's ``single_threaded_blas`` by a null context (OpenBLAS's default threads).
    """
    out: dict[str, float] = json.loads(
        _python(_THREAD_PROBE % (json.dumps(EIGHT_SOURCES), ROUNDS, steps)))
    import numpy  # noqa: F401  (its BLAS, to read the default thread count)
    from threadpoolctl import threadpool_info

    out["openblas_default_threads"] = max(lib["num_threads"] for lib in threadpool_info())
    out["ratio"] = out["unpinned"] / out["pinned"]
    return out


def compare_seconds(extra: list[str], seeds: int) -> float:
    """Wall time of ``fieldseek compare paper --seeds N --workers 1`` (+ ``extra``)."""
    with tempfile.TemporaryDirectory() as tmp:
        args = ["compare", "paper", "--seeds", str(seeds), "--workers", "1", "--out",
                str(Path(tmp) / "c"), *extra]
        start = time.perf_counter()
        _python(f"import sys\nfrom fieldseek.cli import main\nsys.exit(main({args!r}))")
        return time.perf_counter() - start


_RSS_PROBE = """
import resource
import fieldseek as fs
sc = fs.load_scenario("paper").with_overrides({"domain.size": [%d, %d],
                                               "run.precision": %r})
res = fs.run_episode(sc, seed=0, steps=%d)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, res.estimation_method)
"""


def peak_rss_mib(size: int, steps: int, precision: str) -> float:
    """Peak RSS (MiB) of a subprocess running one episode with the default mapper."""
    kib, _ = _python(_RSS_PROBE % (size, size, precision, steps)).split()
    return float(kib) / MIB


def main() -> None:
    """Measure, print the ratios with their targets, write ``cost.json`` into ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for cost.json")
    ap.add_argument("--quick", action="store_true", help="fewer steps and seeds")
    ap.add_argument("--skip-rss", action="store_true", help="skip the 1000² episode")
    ap.add_argument("--skip-compare", action="store_true", help="skip the compare timing")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    quick = args.quick
    found: dict[str, object] = {}

    bare = import_seconds("import numpy, numba")
    lazy = import_seconds("import fieldseek")
    core = import_seconds("import fieldseek; fieldseek.run_episode")
    found["import"] = {"numpy_numba": bare, "fieldseek": lazy, "fieldseek_core": core,
                       "ratio": lazy / bare}
    print(f"import fieldseek / import numpy, numba: {lazy / bare:.2f} (target <= "
          f"{IMPORT_TARGET}); {lazy * 1e3:.0f} ms against {bare * 1e3:.0f} ms")
    print(f"  with the episode core (fs.run_episode): {core / bare:.2f}x ({core:.2f} s)")
    helped, interp = help_seconds(), bare_interpreter_seconds("import numpy, numba")
    found["help"] = {"fieldseek_help": helped, "python_numpy_numba": interp}
    print(f"  fieldseek --help / python -c 'import numpy, numba': {helped / interp:.2f} "
          f"({helped:.2f} s against {interp:.2f} s)")

    for size, steps in ((100, 100 if quick else 300), (400, 30 if quick else 80)):
        share = sigma_share(size, steps)
        found[f"sigma_{size}"] = share
        print(f"plume step at {size}²: {share['every step'] * 1e3:.2f} ms with σ every step, "
              f"{share['on demand'] * 1e3:.2f} ms on demand: the per-step σ was "
              f"{100 * share['sigma_share_before']:.0f}% of the step")

    threads = thread_ratio(60 if quick else 200)
    found["threads"] = threads
    print(f"8-source plume episode, {threads['openblas_default_threads']:.0f} OpenBLAS threads / "
          f"1: {threads['ratio']:.2f} ({threads['unpinned']:.2f} s against "
          f"{threads['pinned']:.2f} s)")

    if not args.skip_compare:
        seeds = 2 if quick else 4
        full, paper = compare_seconds([], seeds), compare_seconds(["--methods", "paper"], seeds)
        found["compare"] = {"defaults": full, "methods_paper": paper, "ratio": full / paper}
        print(f"compare paper --seeds {seeds} --workers 1, defaults / --methods paper: "
              f"{full / paper:.2f} (target <= {COMPARE_TARGET}); {full:.1f} s against "
              f"{paper:.1f} s")

    if not args.skip_rss:
        size, steps = (1000, 40) if quick else (1000, 400)
        rss = {p: peak_rss_mib(size, steps, p) for p in ("float32", "float64")}
        found["rss_mib"] = rss
        print(f"peak RSS, {size}², {steps} steps, default mapper: {rss['float32']:.0f} MiB "
              f"(float32 snapshots; target <= {RSS_TARGET_MIB:.0f}), {rss['float64']:.0f} MiB "
              "with run.precision = float64")

    (args.out / "cost.json").write_text(json.dumps(found, indent=2) + "\n")
    print(f"wrote {args.out / 'cost.json'}")


if __name__ == "__main__":
    main()
