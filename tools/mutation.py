"""A mutation check of the test suite: does a small, plausible bug make the tests fail.

Each record of :data:`MUTATIONS` is one hand-made bug of the kind a reviewer fears (a dropped
factor, a flipped sign, a divisor off by one, an option read but not used): the file, a
snippet that occurs exactly once in it, the snippet it becomes, and the tests that should
catch it. For each record the script copies the tree (the files git knows, plus the untracked
ones it does not ignore) to a temporary folder, never touching the working tree, applies the
one change, and runs the selected tests there with a fresh numba cache (``NUMBA_CACHE_DIR``
in the copy: a compiled kernel must be recompiled from the mutated source). A mutation whose
tests fail (or time out) is *killed*; one whose tests pass *survived*: a bug the suite lets
through. The score is killed / total, printed per area and overall.

Not part of ``make test`` (it runs a test selection per mutation: minutes to an hour on two
cores). ``tests/test_mutation_records.py`` only checks that every record still applies: each
original snippet occurs exactly once in its file, and its mutation changes it.

Usage::

    python tools/mutation.py --list                 # the records, by area
    nice -n 10 python tools/mutation.py --jobs 2    # all of them
    python tools/mutation.py --only plume,enkf      # some areas
    python tools/mutation.py --only plume --baseline  # check the selections pass unmutated
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Seconds one mutation's tests may take before the run counts as killed (a hung kernel).
DEFAULT_TIMEOUT = 900.0

PLUME_PINS = "tests/estimation/plume/test_model_pins.py"
PLUME = "tests/estimation/plume"
ENKF_PINS = "tests/estimation/enkf/test_pins.py"
ENKF = "tests/estimation/enkf"
INFO_PINS = "tests/planning/test_informative_values.py"
PLANNING = "tests/planning"
FAULT_PINS = "tests/robots/test_fault_values.py"
ROBOTS = "tests/robots"
ENV_PINS = "tests/envs/test_reward_contracts.py"
ENVS = "tests/envs"
BOUNDS = "tests/scenario/test_bounds_property.py"
OVERRIDES = "tests/cli/test_overrides.py"
LIMITS = "tests/experiment/test_limits_formulas.py"


@dataclass(frozen=True)
class Mutation:
    """One hand-made bug.

    Parameters
    ----------
    area : str
        The part of the code it belongs to (for ``--only`` and the per-area score).
    file : str
        Path of the mutated file, relative to the repository.
    original : str
        A snippet occurring exactly once in the file.
    mutated : str
        What it becomes.
    tests : tuple of str
        pytest arguments selecting the tests that should catch it (paths or node ids).
    what : str
        The bug in words.
    """

    area: str
    file: str
    original: str
    mutated: str
    tests: tuple[str, ...]
    what: str


def _m(area: str, file: str, original: str, mutated: str, tests: str | tuple[str, ...],
       what: str) -> Mutation:
    return Mutation(area, f"src/fieldseek/{file}", original, mutated,
                    (tests,) if isinstance(tests, str) else tuple(tests), what)


MUTATIONS: tuple[Mutation, ...] = (
    # -- plume: the model, its release, the prior of a hidden source, the blend ----------
    _m("plume", "estimation/plume/mapper.py",
       "state.emission[:] = (gx * (src[:, 4] * h)[None, :]) @ gy.T",
       "state.emission[:] = (gx * (src[:, 4])[None, :]) @ gy.T",
       (PLUME_PINS, PLUME), "release per substep without its factor h"),
    _m("plume", "estimation/plume/mapper.py",
       "model, h = state.model, ctx.dt / state.stepper.substeps",
       "model, h = state.model, ctx.dt",
       (PLUME_PINS, PLUME), "the step's emission substep taken as the whole step"),
    _m("plume", "estimation/plume/mapper.py",
       "            if emitting:\n                b += state.emission",
       "            if emitting and _ == 0:\n                b += state.emission",
       (PLUME_PINS, PLUME), "release added once per step, not after every substep"),
    _m("plume", "estimation/plume/unseen.py",
       "i = np.rint((xs + state.model.v[0] * lag) / grid.spacing)",
       "i = np.rint((xs - state.model.v[0] * lag) / grid.spacing)",
       (PLUME_PINS, PLUME), "a reading's ruled-out disc drifts against the wind (x)"),
    _m("plume", "estimation/plume/unseen.py",
       "j = np.rint((ys + state.model.v[1] * lag) / grid.spacing)",
       "j = np.rint((ys - state.model.v[1] * lag) / grid.spacing)",
       (PLUME_PINS, PLUME), "a reading's ruled-out disc drifts against the wind (y)"),
    _m("plume", "estimation/plume/gate.py",
       "var = (1.0 - state.doubt) ** 2 * var + (state.doubt * (",
       "var = (1.0 - state.doubt) * var + (state.doubt * (",
       (PLUME_PINS, PLUME), "σ blend weight (1 − g) instead of (1 − g)²"),
    _m("plume", "estimation/plume/gate.py",
       "    var += state.unseen ** 2\n",
       "    var += state.unseen\n",
       (PLUME_PINS, PLUME), "the unseen σ added unsquared"),
    _m("plume", "estimation/plume/model.py",
       "tau, weight, amp = t, -0.5 * h, src[s, 4]",
       "tau, weight, amp = t, 0.5 * h, src[s, 4]",
       (PLUME_PINS, PLUME), "field kernel's end correction of the emitter with the wrong sign"),
    _m("plume", "estimation/plume/mapper.py",
       "if state.step % self.search_every == 0:",
       "if state.step % 5 == 0:",
       (PLUME_PINS, PLUME), "search_every read by the factory, the step searching every 5"),
    _m("plume", "estimation/plume/model.py",
       'half = 0.5 * spacing if boundary in ("neumann", "outflow") else 0.0',
       'half = 0.5 * spacing if boundary == "neumann" else 0.0',
       (PLUME_PINS, PLUME), "a windless outflow wall mirrored on its node (not half a cell out)"),
    # -- enkf: spread, sensitivities, the refreshed region -------------------------------
    _m("enkf", "estimation/enkf/kernels.py",
       "scale = 1.0 / (n_members - 1.0)",
       "scale = 1.0 / n_members",
       (ENKF_PINS, ENKF), "ensemble spread with divisor N instead of N − 1"),
    _m("enkf", "estimation/enkf/mapper.py",
       "fields[1:] = state.ensemble_mean + eps * state.sens",
       "fields[1:] = state.ensemble_mean",
       (ENKF_PINS, ENKF), "sensitivities not propagated through the step (recomputed fresh)"),
    _m("enkf", "estimation/enkf/mapper.py",
       "        state.sens /= eps\n",
       "        state.sens /= 2.0 * eps\n",
       (ENKF_PINS, ENKF), "sensitivities off by a factor"),
    _m("enkf", "estimation/enkf/mapper.py",
       "            box[:] = (0, nx - 1, 0, ny - 1)\n",
       "",
       (ENKF_PINS, ENKF), "map refreshed only near the readings after a global shift"),
    _m("enkf", "estimation/enkf/mapper.py",
       "share = np.einsum(\"qij,qr,rij->ij\", self.sens, self.param_cov, self.sens)",
       "share = np.einsum(\"qij,qq,qij->ij\", self.sens, self.param_cov, self.sens)",
       (ENKF_PINS, ENKF), "the parameters' share of σ without their covariances"),
    _m("enkf", "estimation/enkf/mapper.py",
       "x -= x.mean(axis=0)\n",
       "",
       (ENKF_PINS, ENKF), "prior members not centred"),
    _m("enkf", "estimation/enkf/kernels.py",
       "        flags[n, 2] = walls\n",
       "        flags[n, 2] = 1 if walls == 1 else 0\n",
       (ENKF_PINS, ENKF), "identified members step outflow walls as Dirichlet ones"),
    # -- informative planner: the scores ---------------------------------------------------
    _m("informative", "planning/informative.py",
       "            std = known_std(obs.map, std)\n",
       "            std = np.asarray(std)\n",
       (INFO_PINS, PLANNING), "the unseen-source σ counted twice (search term and σ)"),
    _m("informative", "planning/informative.py",
       "score[pool] = sigma[pool] + scale * rate",
       "score[pool] = scale * rate",
       (INFO_PINS, PLANNING), "the look-ahead drops the σ term"),
    _m("informative", "planning/search_cover.py",
       "best = max(best, (g1 + g2) / (t1 + t2))",
       "best = max(best, (g1 + g2) / t2)",
       (INFO_PINS, PLANNING), "two-leg rate over the second leg's time only"),
    _m("informative", "planning/search_cover.py",
       "t2 = max(math.hypot(turns[m, 0], turns[m, 1]) / step_length, 1.0)",
       "t2 = max(math.hypot(turns[m, 0], turns[m, 1]), 1.0)",
       (INFO_PINS, PLANNING), "second leg's travel time in length, not steps"),
    _m("informative", "planning/informative.py",
       "still = moved <= SETTLE_SPACINGS * ctx.grid.spacing",
       "still = moved < 0.0",
       (INFO_PINS, PLANNING), "a settled source never counts as steady"),
    _m("informative", "planning/informative.py",
       "now = np.asarray(reported, dtype=np.float64).reshape(-1, 2) + shift",
       "now = np.asarray(reported, dtype=np.float64).reshape(-1, 2) - shift",
       (INFO_PINS, PLANNING), "the settle test in the wrong frame (a drifting source moves)"),
    _m("informative", "planning/informative.py",
       "mass = float(np.abs(mean).sum()) * spacing * spacing / len(obs.map.sources)",
       "mass = float(np.abs(mean).sum()) * spacing / len(obs.map.sources)",
       (INFO_PINS, PLANNING), "a source's mass without one factor of the spacing"),
    # -- sensor faults ---------------------------------------------------------------------
    _m("sensors", "robots/sensors.py",
       "state.burst = burst = bool(u < f.burst_dropout) if step == 0 else bool(",
       "state.burst = burst = bool(u < f.burst_enter) if step == 0 else bool(",
       (FAULT_PINS, ROBOTS), "first burst step drawn with the entry probability"),
    _m("sensors", "experiment/step_kernels.py",
       "burst = u < floats[BURST_FRACTION] if k == 0 else burst_transition(",
       "burst = u < floats[BURST_ENTER] if k == 0 else burst_transition(",
       (FAULT_PINS, ROBOTS), "compiled path: first burst step with the entry probability"),
    _m("sensors", "robots/faults.py",
       "return self.burst_dropout / (self.burst_length * (1.0 - self.burst_dropout))",
       "return self.burst_dropout / self.burst_length",
       (FAULT_PINS, ROBOTS), "burst entry probability without 1 / (1 − f)"),
    _m("sensors", "robots/faults.py",
       "            elif not np.isnan(values[s]):\n                values[s] = frozen[slot]",
       "            else:\n                values[s] = frozen[slot]",
       (FAULT_PINS, ROBOTS), "a stuck sensor reports where it has no node"),
    _m("sensors", "robots/faults.py",
       "            if spike_uniforms[s] < 0.5 * outlier_rate:",
       "            if spike_uniforms[s] < outlier_rate:",
       (FAULT_PINS, ROBOTS), "every outlier spike positive"),
    # -- learning envs -----------------------------------------------------------------------
    _m("envs", "envs/batch.py",
       "out.rewards[b] = (drop if math.isfinite(drop) else 0.0) + agent.bonus * new",
       "out.rewards[b] = (drop if math.isfinite(drop) else 0.0) + agent.bonus * found_count[b]",
       (ENV_PINS, ENVS), "batched env pays the source bonus cumulatively"),
    _m("envs", "envs/multi.py",
       "        self._error = error\n",
       "",
       (ENV_PINS, ENVS), "multi-agent reward from the first error, not the last step's"),
    _m("envs", "envs/multi.py",
       "reward = step_reward(self._error, error, new, self.source_bonus)",
       "reward = step_reward(self._error, error, 0, self.source_bonus)",
       (ENV_PINS, ENVS), "multi-agent reward without the source bonus"),
    _m("envs", "agent/features.py",
       "cov[0, 0], cov[1, 1], obs.centre[0], obs.centre[1]])",
       "cov[0, 0], cov[0, 0], obs.centre[0], obs.centre[1]])",
       (ENV_PINS, ENVS), "single env: the y gradient's σ read from the x axis"),
    _m("envs", "envs/batch.py",
       "packed[3], packed[4], packed[5] = row[sk.VALUE_STD], cov[1, 1], cov[2, 2]",
       "packed[3], packed[4], packed[5] = row[sk.VALUE_STD], cov[1, 1], cov[1, 1]",
       (ENV_PINS, ENVS), "batched env: the y gradient's σ read from the x axis"),
    # -- scenario, CLI, limits --------------------------------------------------------------
    _m("cli", "cli/common.py",
       "pairs = dict(parse_override(text) for text in overrides)\n    pairs.update({key: value",
       "pairs = dict(parse_override(text) for text in reversed(overrides))\n"
       "    pairs.update({key: value",
       (OVERRIDES, "tests/cli"), "with two --set of one key the first wins"),
    _m("cli", "scenario/schema.py",
       "            if not isinstance(node.get(part, {}), dict):",
       "            if False:",
       (OVERRIDES, "tests/cli"), "a --set into a scalar as a table ends in exit 1"),
    _m("cli", "checks.py",
       "        if x < least or (strict and x == least) or x > most:",
       "        if x < least or (strict and x == least):",
       (BOUNDS, "tests/scenario"), "a real option's upper bound dropped"),
    _m("cli", "checks.py",
       "        if n < least or n > most:",
       "        if n < least:",
       (BOUNDS, "tests/scenario"), "an integer option's upper bound dropped"),
    _m("cli", "checks.py",
       "x = _number(v)\n        if x < least or (strict and x == least)",
       "x = _number(v)\n        if x < least or (False and x == least)",
       (BOUNDS, "tests/scenario"), "a strict lower bound accepts the bound itself"),
    _m("limits", "experiment/limits.py",
       "return workers * episode_bytes(scenario) + runs * steps * COMPARE_BYTES_PER_STEP",
       "return episode_bytes(scenario) + runs * steps * COMPARE_BYTES_PER_STEP",
       (LIMITS, "tests/experiment/test_limits.py"),
       "compare memory estimate ignores the worker count"),
    _m("limits", "experiment/limits.py",
       "return steps // record_every + 1 + (steps % record_every != 0)",
       "return steps // record_every + 1",
       (LIMITS, "tests/experiment/test_limits.py"), "snapshot count forgets the last step"),
    _m("limits", "experiment/limits.py",
       "members = ENSEMBLE_COPIES * int(getattr(mapper, \"ensemble\", 0))",
       "members = int(getattr(mapper, \"ensemble\", 0))",
       (LIMITS, "tests/experiment/test_limits.py"), "enkf members counted once"),
)


def selected(only: str | None) -> list[Mutation]:
    """The records of the areas named in ``only`` (comma-separated; None: all)."""
    if not only:
        return list(MUTATIONS)
    areas = {a.strip() for a in only.split(",") if a.strip()}
    unknown = areas - {m.area for m in MUTATIONS}
    if unknown:
        raise SystemExit(f"mutation.py: unknown area(s) {sorted(unknown)}; known: "
                         f"{sorted({m.area for m in MUTATIONS})}")
    return [m for m in MUTATIONS if m.area in areas]


def check_record(m: Mutation, root: Path = ROOT) -> str | None:
    """Why the record no longer applies to the tree at ``root`` (None when it does)."""
    path = root / m.file
    if not path.is_file():
        return f"{m.file}: no such file"
    count = path.read_text(encoding="utf-8").count(m.original)
    if count != 1:
        return f"{m.file}: the original snippet occurs {count} times (need exactly 1)"
    if m.original == m.mutated:
        return f"{m.file}: the mutation changes nothing"
    return None


def _tree_files(root: Path) -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root,
                         capture_output=True, check=True)
    return [f for f in out.stdout.decode().split("\0") if f]


def copy_tree(root: Path, dest: Path) -> None:
    """Copy the files git knows (and the untracked ones it does not ignore) to ``dest``."""
    for rel in _tree_files(root):
        src = root / rel
        if not src.is_file():
            continue  # deleted in the working tree
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, target)


def run_tests(tree: Path, tests: tuple[str, ...], python: str,
              timeout: float) -> tuple[str, float, str]:
    """Run ``tests`` in ``tree`` with a fresh numba cache: ("passed" | "failed" | "timeout").

    Each selection is its own pytest run, in the record's order, stopping at the first
    failure: the targeted tests first, then the package's (pytest would otherwise collect a
    file named before its folder in the folder's order). A file already run is ignored in a
    later folder.
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree / "src")
    env["NUMBA_CACHE_DIR"] = str(tree / ".numba-cache")
    env.pop("PYTEST_ADDOPTS", None)
    start = time.perf_counter()
    tail = ""
    for n, selection in enumerate(tests):
        done = [f"--ignore={t}" for t in tests[:n] if t.endswith(".py")]
        cmd = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *done, selection]
        left = timeout - (time.perf_counter() - start)
        try:
            proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True,
                                  timeout=max(left, 1.0))
        except subprocess.TimeoutExpired:
            return "timeout", time.perf_counter() - start, selection
        tail = (proc.stdout.strip().splitlines() or [""])[-1]
        if proc.returncode in (4, 5):  # usage error / nothing collected: the record is broken
            raise RuntimeError(f"pytest could not run {selection}: {tail}\n{proc.stderr}")
        if proc.returncode != 0:
            return "failed", time.perf_counter() - start, f"{selection}: {tail}"
    return "passed", time.perf_counter() - start, tail


def run_one(m: Mutation, python: str, timeout: float,
            mutate: bool = True) -> tuple[str, float, str]:
    """Apply ``m`` to a fresh copy of the tree and run its tests.

    Returns (outcome, seconds, the last line of the deciding pytest run).
    """
    with tempfile.TemporaryDirectory(prefix="fieldseek-mut-") as tmp:
        tree = Path(tmp)
        copy_tree(ROOT, tree)
        problem = check_record(m, tree)
        if problem:
            raise RuntimeError(problem)
        if mutate:
            path = tree / m.file
            path.write_text(path.read_text(encoding="utf-8").replace(m.original, m.mutated),
                            encoding="utf-8")
        outcome, seconds, tail = run_tests(tree, m.tests, python, timeout)
    return outcome, seconds, tail


def main(argv: list[str] | None = None) -> int:
    """Run the mutation check; return 0 (the score is printed, not judged)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--list", action="store_true", help="list the records and exit")
    ap.add_argument("--only", help="comma-separated areas (default: all)")
    ap.add_argument("--match", help="only the records whose description contains this text")
    ap.add_argument("--jobs", type=int, default=1, help="mutations run at once")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                    help="seconds per mutation before it counts as killed")
    ap.add_argument("--baseline", action="store_true",
                    help="run each selection on the unmutated tree instead (must all pass)")
    ap.add_argument("--python", default=sys.executable, help="interpreter with the deps")
    ap.add_argument("--verbose", action="store_true",
                    help="print the deciding pytest line of each mutation")
    args = ap.parse_args(argv)
    chosen = selected(args.only)
    if args.match:
        chosen = [m for m in chosen if args.match in m.what]
    if args.list:
        for i, m in enumerate(chosen):
            print(f"{i:2d} {m.area:12s} {m.file}: {m.what}")
        return 0
    broken = [(m, p) for m in chosen if (p := check_record(m))]
    for m, p in broken:
        print(f"record does not apply ({m.what}): {p}", file=sys.stderr)
    if broken:
        return 2
    tally: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    survivors: list[Mutation] = []
    start = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max(1, args.jobs)) as pool:
        futures = {pool.submit(run_one, m, args.python, args.timeout, not args.baseline): m
                   for m in chosen}
        for fut in concurrent.futures.as_completed(futures):
            m = futures[fut]
            try:
                outcome, seconds, tail = fut.result()
            except (RuntimeError, OSError, subprocess.SubprocessError) as err:
                print(f"{'ERROR':18s} {'':8s} {m.area:12s} {m.file}: {m.what}: {err}",
                      flush=True)
                continue
            if args.baseline:
                status = "ok" if outcome == "passed" else f"BASELINE {outcome.upper()}"
            else:
                killed = outcome != "passed"
                tally[m.area][0] += killed
                tally[m.area][1] += 1
                if not killed:
                    survivors.append(m)
                status = f"killed ({outcome})" if killed else "SURVIVED"
            print(f"{status:18s} {seconds:6.1f} s  {m.area:12s} {m.file}: {m.what}",
                  flush=True)
            if args.verbose:
                print(f"{'':27s}{tail}", flush=True)
    if args.baseline:
        return 0
    print(f"\nby area ({time.perf_counter() - start:.0f} s):")
    for area, (k, n) in tally.items():
        print(f"  {area:12s} {k}/{n} killed")
    k = sum(v[0] for v in tally.values())
    n = sum(v[1] for v in tally.values())
    print(f"score: {k}/{n} killed ({100.0 * k / max(n, 1):.0f}%)")
    for m in survivors:
        print(f"  survived: {m.area}: {m.file}: {m.what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
