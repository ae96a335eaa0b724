"""Running a sweep: tasks, atomic run records, resumption, and the driver loop.

The definition of a sweep (its file, grid and run keys) is in :mod:`fieldseek.studies.sweep`;
this module executes it on a back-end (:mod:`fieldseek.studies.backends`) and keeps one record
per run under ``DIR/runs/<key>.json``, written atomically, so a killed sweep resumes where it
stopped and a failing run is recorded without stopping the others.
"""

from __future__ import annotations

import contextlib
import fcntl
import gc
import json
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from fieldseek.experiment.io import read_small_text, write_json
from fieldseek.scenario import Scenario, ScenarioError
from fieldseek.studies.sweep import (
    MANIFEST,
    RunSpec,
    Sweep,
    SweepError,
    cell_scenario,
)

#: Sub-folder holding one ``<key>.json`` record (and optionally ``<key>.nc``) per run.
RUNS = "runs"
#: Full garbage collection every this many records: ``json.dumps(indent=2)`` (inside
#: ``io.write_json``) leaves reference cycles that otherwise pile up in the oldest generation,
#: so the driver's memory would grow with the number of runs. One collection costs ~60 ms.
GC_EVERY = 500
#: Lock file guarding an output folder against two concurrent sweeps.
LOCK = ".sweep.lock"

RunFunction = Callable[[Scenario, str, int], Any]
"""``run(scenario, strategy, seed)``: a summary dict, or an object with ``summary()`` (and
``save(path)`` for ``--save-results``) such as an ``EpisodeResult``."""


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable, a few kB).

    Attributes
    ----------
    spec : RunSpec
        The run.
    base : Scenario
        The base scenario.
    overrides : dict
        The run's dotted overrides (fixed + cell).
    run_fn : callable or None
        The run function; None for :func:`fieldseek.experiment.runner.run_episode`.
    save_path : str or None
        Where to write the run's netCDF result (``--save-results``), or None.
    plugins : tuple of str
        Modules the worker imports before the run (``--plugin``; they register strategies).
    """

    spec: RunSpec
    base: Scenario
    overrides: dict[str, Any]
    run_fn: RunFunction | None = None
    save_path: str | None = None
    plugins: tuple[str, ...] = ()


def _plain(value: Any) -> Any:
    """Numpy scalars and arrays, tuples -> plain JSON types."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return _plain(value.tolist())
    return value


def _default_run(scenario: Scenario, strategy: str, seed: int) -> Any:
    from fieldseek.experiment.runner import run_episode

    return run_episode(scenario, strategy=strategy, seed=seed)


def execute_run(task: RunTask) -> dict[str, Any]:
    """Run one task and return its record; an exception inside the run becomes the record.

    Parameters
    ----------
    task : RunTask
        The run.

    Returns
    -------
    dict
        ``{"status": "ok", "key", "params", "seed", **summary}`` or
        ``{"status": "error", "key", "params", "seed", "error", "traceback"}``; JSON-ready.
        With ``task.save_path`` the netCDF is written (atomically) before returning.
    """
    spec = task.spec
    head = {"key": spec.key, "params": _plain(spec.cell), "seed": spec.seed}
    start = time.perf_counter()
    try:
        if task.plugins:
            from fieldseek.plugins import load_plugins

            load_plugins(task.plugins)
        scenario = cell_scenario(task.base, task.overrides)
        fn = task.run_fn if task.run_fn is not None else _default_run
        out = fn(scenario, scenario.planner.strategy, spec.seed)
        if hasattr(out, "summary"):
            if task.save_path is not None:
                out.save(task.save_path)
            summary = out.summary()
        else:
            if task.save_path is not None:
                raise TypeError("saving results needs a run function returning an object "
                                "with summary() and save(path), such as an EpisodeResult")
            summary = out
        if not isinstance(summary, Mapping):
            raise TypeError(f"the run function returned {type(summary).__name__}, not a dict")
        body = {k: v for k, v in _plain(dict(summary)).items() if k not in head}
        return {"status": "ok", **head, **body,
                "task_seconds": time.perf_counter() - start}
    except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
        return {"status": "error", **head, "scenario": task.base.name,
                "error": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc(),
                "task_seconds": time.perf_counter() - start}


# ---------------------------------------------------------------------------------------------
# The driver


def record_path(out_dir: str | Path, key: str, suffix: str = ".json") -> Path:
    """Where a run's record lives: ``DIR/runs/<key><suffix>``.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder.
    key : str
        The run's stable hash.
    suffix : str, optional
        ``.json`` for the summary record, ``.nc`` for the saved result.

    Returns
    -------
    Path
        The record's path.
    """
    return Path(out_dir) / RUNS / f"{key}{suffix}"


def read_record(path: str | Path, key: str | None = None) -> dict[str, Any] | None:
    """A run record, or None when it is absent, unreadable, or not a complete record.

    Parameters
    ----------
    path : str or Path
        The ``<key>.json`` file.
    key : str, optional
        The key it must carry.

    Returns
    -------
    dict or None
        The record when it parses and has a ``status`` of ``"ok"`` or ``"error"``.
    """
    try:
        record = json.loads(read_small_text(path))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("status") not in ("ok", "error"):
        return None
    if key is not None and record.get("key") != key:
        return None
    return record


def _is_done(out_dir: Path, key: str, save_results: bool, retry_failed: bool) -> bool:
    # plain strings, not Path: pathlib interns every path component (sys.intern), and checking
    # thousands of runs would churn the interpreter's interned-string table
    stem = os.path.join(out_dir, RUNS, key)
    record = read_record(stem + ".json", key)
    if record is None:
        return False
    if record["status"] == "error":
        return not retry_failed
    return not save_results or os.path.isfile(stem + ".nc")


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did.

    Attributes
    ----------
    total : int
        Runs in the grid.
    skipped : int
        Runs already complete before this call.
    completed : int
        Runs finished by this call (ok or error).
    failed : int
        Of those, runs recorded with ``status = "error"``.
    seconds : float
        Wall time of the call, s.
    """

    total: int
    skipped: int
    completed: int
    failed: int
    seconds: float


@contextlib.contextmanager
def folder_lock(out_dir: str | Path) -> Iterator[None]:
    """Hold the lock of a sweep's output folder (created when missing) for the block.

    Take it before starting a back-end, so that a second sweep on the same folder is refused
    before it starts any worker; then call :func:`run_sweep` with ``lock=False``.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder.

    Yields
    ------
    None
        While the lock is held.

    Raises
    ------
    SweepError
        When another sweep holds the lock.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / LOCK, "a+") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise SweepError(f"{out_dir}: another sweep is running in this folder") from None
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


_locked = folder_lock  # the name the tests and older callers use


def _clean_temporaries(runs: Path) -> int:
    """Remove temporaries left by a killed sweep; return how many.

    :func:`fieldseek.experiment.io.atomic_path` names them ``.<stem>.<random>.tmp<suffix>``
    (``.<key>.k3j9x.tmp.json``, ``.<key>.k3j9x.tmp.nc``). Called with the folder's lock held,
    before any worker starts, so none of them is being written.
    """
    removed = 0
    for tmp in runs.glob(".*.tmp*"):
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed += 1
    return removed


def _progress(total: int, initial: int, enabled: bool | None, stream: IO[str]) -> Any:
    from tqdm import tqdm

    show = stream.isatty() if enabled is None else enabled
    return tqdm(total=total, initial=initial, disable=not show, file=stream, unit="run",
                dynamic_ncols=True, smoothing=0.1)


def run_sweep(sweep: Sweep, out_dir: str | Path, backend: Any = None, *,
              run_fn: RunFunction | None = None, save_results: bool = False,
              retry_failed: bool = False, progress: bool | None = None,
              on_record: Callable[[dict[str, Any]], None] | None = None,
              plugins: tuple[str, ...] = (), lock: bool = True) -> SweepOutcome:
    """Run every incomplete run of ``sweep``, writing each record as it arrives.

    Parameters
    ----------
    sweep : Sweep
        The validated sweep.
    out_dir : str or Path
        Output folder: ``sweep.json`` and ``runs/<key>.json`` (``runs/<key>.nc`` with
        ``save_results``) go there.
    backend : Backend, optional
        Where runs execute (:mod:`fieldseek.studies.backends`); default in-process.
    run_fn : callable, optional
        ``run(scenario, strategy, seed)``; default ``run_episode``. Must be importable by the
        workers (a module-level function) for process and Dask back-ends.
    save_results : bool, optional
        Also save each run's netCDF result (the run function must return an ``EpisodeResult``).
        The workers write it, so they must share the output folder's file system.
    retry_failed : bool, optional
        Run again the runs recorded as errors (default: keep their records).
    progress : bool, optional
        Show a tqdm bar on stderr; default: when stderr is a terminal.
    on_record : callable, optional
        Called with each new record after it is written.
    plugins : tuple of str, optional
        Modules every worker imports before its runs (``--plugin``).
    lock : bool, optional
        Take the folder's lock (default); False when the caller holds it (:func:`folder_lock`).

    Returns
    -------
    SweepOutcome
        Counts of skipped, completed and failed runs.

    Raises
    ------
    SweepError
        When the folder is locked by another sweep or the back-end lost its workers; every run
        recorded so far is kept, and re-running resumes.
    """
    from fieldseek.studies.backends import BackendError, InProcessBackend

    start = time.perf_counter()
    out = Path(out_dir)
    runs = out / RUNS
    backend = InProcessBackend() if backend is None else backend
    with folder_lock(out) if lock else contextlib.nullcontext():
        runs.mkdir(parents=True, exist_ok=True)
        _clean_temporaries(runs)
        write_json(out / MANIFEST, sweep.to_manifest())
        skipped = sum(_is_done(out, s.key, save_results, retry_failed) for s in sweep.specs())

        def tasks() -> Iterator[RunTask]:
            for spec in sweep.specs():
                if _is_done(out, spec.key, save_results, retry_failed):
                    continue
                save = str(record_path(out.resolve(), spec.key, ".nc")) if save_results else None
                yield RunTask(spec, sweep.base, sweep.run_overrides(spec.cell), run_fn, save,
                              tuple(plugins))

        completed = failed = 0
        bar = _progress(sweep.n_runs, skipped, progress, sys.stderr)
        try:
            for task, record, error in backend.imap_unordered(execute_run, tasks()):
                if error is not None:  # the back-end lost this run (e.g. it killed workers)
                    record = {"status": "error", "key": task.spec.key,
                              "params": _plain(task.spec.cell), "seed": task.spec.seed,
                              "scenario": sweep.base.name,
                              "error": f"{type(error).__name__}: {error}"}
                write_json(record_path(out, task.spec.key), record)
                completed += 1
                if completed % GC_EVERY == 0:
                    gc.collect()
                failed += record["status"] == "error"
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
                if on_record is not None:
                    on_record(record)
        except BackendError as err:
            raise SweepError(f"{err}; {completed} runs of this call are saved, re-run to "
                             "resume") from None
        finally:
            bar.close()
    return SweepOutcome(sweep.n_runs, skipped, completed, failed, time.perf_counter() - start)


def iter_records(out_dir: str | Path,
                 sweep: Sweep) -> Iterator[tuple[RunSpec, dict[str, Any] | None]]:
    """Yield each run of ``sweep`` in grid order with its record (None when missing).

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder.
    sweep : Sweep
        The sweep (e.g. ``Sweep.from_manifest`` of ``DIR/sweep.json``).

    Yields
    ------
    tuple of (RunSpec, dict or None)
        One record at a time, read from disk; nothing is accumulated.
    """
    for spec in sweep.specs():
        yield spec, read_record(record_path(out_dir, spec.key), spec.key)


def read_manifest(out_dir: str | Path) -> Sweep:
    """The sweep whose runs are in ``out_dir`` (from ``DIR/sweep.json``).

    Parameters
    ----------
    out_dir : str or Path
        A sweep's output folder.

    Returns
    -------
    Sweep
        The sweep definition, with its grid rebuilt.

    Raises
    ------
    ScenarioError
        When the folder holds no sweep manifest.
    """
    from fieldseek.experiment.limits import MAX_SWEEP_RUNS

    path = Path(out_dir) / MANIFEST
    try:
        data = json.loads(read_small_text(path))
    except FileNotFoundError:
        raise ScenarioError(f"{out_dir}: not a sweep folder (no {MANIFEST})") from None
    except (OSError, ValueError) as err:
        raise ScenarioError(f"{path}: unreadable sweep manifest: {one_line_error(err)}") from None
    try:
        sweep = Sweep.from_manifest(data)
    except ScenarioError as err:
        raise ScenarioError(f"{path}: {err}") from None
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as err:
        what = f"no {err}" if isinstance(err, KeyError) else one_line_error(err)
        raise ScenarioError(f"{path}: not a sweep manifest ({what})") from None
    if sweep.n_runs > MAX_SWEEP_RUNS:
        raise ScenarioError(f"{path}: declares {sweep.n_runs:,} runs, more than the "
                            f"{MAX_SWEEP_RUNS:,} a sweep may have")
    return sweep


def one_line_error(err: BaseException) -> str:
    """An exception's message on one line (its type when it has none)."""
    text = " ".join(str(err).split())
    return text or type(err).__name__
