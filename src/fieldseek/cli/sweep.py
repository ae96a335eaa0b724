"""The ``fieldseek sweep`` and ``fieldseek report`` commands.

Registered in :mod:`fieldseek.cli.commands` with ``cli.add_command(sweep)`` and
``cli.add_command(report)``; bad input is one line on stderr and exit status 2 (a bad sweep file
raises :class:`~fieldseek.scenario.ScenarioError`, the rest :class:`click.ClickException`).
"""

from __future__ import annotations

import contextlib
import json
import shutil
from pathlib import Path

import click

from fieldseek.cli.common import (
    OUT_FOLDER,
    RunFailure,
    default_output,
    load_cli_plugins,
    note,
    plugin_option,
    prepare_output,
    refuse_used_folder,
)
from fieldseek.studies.backends import BackendError, make_backend
from fieldseek.studies.report import build_table, render_markdown, write_tables
from fieldseek.studies.sweep import MANIFEST, Sweep, SweepError, load_sweep
from fieldseek.studies.sweep_runs import (
    LOCK,
    folder_lock,
    iter_records,
    read_manifest,
    run_sweep,
)

__all__ = ["report", "sweep"]


@click.command()
@click.argument("sweep_file", metavar="SWEEP.toml",
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=OUT_FOLDER, default=None,
              help="Output folder (default: runs/<sweep name>).")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Run on a local process pool of N workers.")
@click.option("--dask-local", type=click.IntRange(min=1), default=None, metavar="N",
              help="Run on a new Dask LocalCluster of N worker processes (loopback).")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
              help="Run on an existing Dask cluster.")
@click.option("--save-results", is_flag=True,
              help="Also save each run's netCDF result as runs/<key>.nc.")
@click.option("--retry-failed", is_flag=True,
              help="Run again the runs recorded as errors.")
@click.option("--progress/--no-progress", default=None,
              help="Show a progress bar (default: when stderr is a terminal).")
@click.option("--force", is_flag=True,
              help="Start over: remove the runs recorded in DIR (by this or another sweep) "
                   "instead of resuming; a folder of another sweep is refused without it.")
@plugin_option
def sweep(sweep_file: Path, out: Path | None, workers: int | None, dask_local: int | None,
          scheduler: str | None, save_results: bool, retry_failed: bool,
          progress: bool | None, force: bool, plugins: tuple[str, ...]) -> None:
    """Run the parameter sweep SWEEP.toml, resumably; write DIR/table.csv and print the table.

    Every run's record goes to DIR/runs/<key>.json as it completes; re-running the same command
    skips the runs already recorded (the sweep may have gained seeds or axis values; its
    scenario and overrides must be the same). --force starts over instead.
    """
    from fieldseek.experiment.limits import check_memory, worker_count

    chosen = [flag for flag, value in (("--workers", workers), ("--dask-local", dask_local),
                                       ("--scheduler", scheduler)) if value is not None]
    if len(chosen) > 1:
        raise click.UsageError(f"choose one back-end: {' or '.join(chosen)}")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "ws://",
                                                           "wss://", "inproc://")):
        raise click.BadParameter(f"{scheduler!r}: expected tcp://HOST:PORT",
                                 param_hint="--scheduler")
    plugins = load_cli_plugins(plugins)  # before the file: its strategies may be plugins'
    spec = load_sweep(sweep_file)  # a bad file or axis: ScenarioError, before any run
    warning = ""
    if workers is not None:
        workers, warning = worker_count(workers, spec.n_runs, "--workers")
    elif dask_local is not None:
        dask_local, warning = worker_count(dask_local, spec.n_runs, "--dask-local")
    if warning:
        note(warning)
    if scheduler is None:  # an existing cluster's workers use their own machines' memory
        at_once = workers or dask_local or 1
        check_memory(at_once * spec.episode_bytes,
                     f"sweep {spec.name}: {at_once} episode(s) at once of its largest cell",
                     hint="fewer workers, or smaller cells (run.steps, domain.size, "
                          "run.record_every)")
    out = default_output(out, (spec.name, "sweep: name"))
    resumable = _check_sweep_folder(out, spec, force)
    out = prepare_output(out)
    with contextlib.ExitStack() as stack:
        try:  # the lock before the back-end: a busy folder starts no worker
            stack.enter_context(folder_lock(out))
        except SweepError as err:
            raise click.ClickException(str(err)) from None
        if force and not resumable:
            _clear_sweep_folder(out)
        try:
            backend = stack.enter_context(make_backend(
                workers=workers, dask_local=dask_local, scheduler=scheduler, plugins=plugins))
            click.echo(f"sweep {spec.name}: {spec.n_cells} cells x {len(spec.seeds)} seeds = "
                       f"{spec.n_runs} runs on {backend.description} -> {out}", err=True)
            outcome = run_sweep(spec, out, backend, save_results=save_results,
                                retry_failed=retry_failed, progress=progress, plugins=plugins,
                                lock=False)
        except (BackendError, SweepError) as err:
            raise RunFailure(str(err)) from None
    table = build_table(out, spec)
    csv_path, _ = write_tables(out, table)
    click.echo(render_markdown(table), nl=False)
    click.echo(f"{outcome.completed} runs done now ({outcome.failed} failed), "
               f"{outcome.skipped} already recorded, in {outcome.seconds:.1f} s; "
               f"wrote {csv_path} and {out / 'table.md'}", err=True)
    if table.failed:
        raise RunFailure(f"{table.failed} of {table.total} runs failed: {failed_runs(out, spec)}"
                         f"; their errors are in {out / 'runs'} (status \"error\"); "
                         "--retry-failed runs them again")


def _check_sweep_folder(out: Path, spec: Sweep, force: bool) -> bool:
    """Whether ``out`` holds nothing but this sweep's records (a resume), else refuse it.

    A folder of the same sweep resumes (seeds and axis values may have been added); a folder
    of a sweep with another scenario or other overrides, or any other non-empty folder, is
    refused unless ``force`` (then it is cleared: :func:`_clear_sweep_folder`; a non-empty
    folder without any fieldseek output is refused even then).

    Parameters
    ----------
    out : Path
        The sweep's folder.
    spec : Sweep
        The sweep.
    force : bool
        ``--force``.

    Returns
    -------
    bool
        True when the folder is empty or holds this sweep (and ``force`` is not given).

    Raises
    ------
    click.ClickException
        One line naming the folder and --force (exit status 2).
    """
    if not out.is_dir() or not [e for e in out.iterdir() if e.name != LOCK]:
        return True
    if not force and (out / MANIFEST).is_file():
        try:
            before = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            before = {}
        now = spec.to_manifest()
        if all(before.get(key) == now[key] for key in SAME_SWEEP_KEYS):
            return True
        raise click.ClickException(f"--out {out}: the folder holds the records of another "
                                   "sweep (its scenario or overrides differ); give --force "
                                   "to remove them and start over, or another folder")
    refuse_used_folder(out, force)
    return False


#: Manifest entries two sweeps share when one resumes the other's folder (results depend on
#: them; the name, seeds and axis values may differ: each run's record has its own key).
SAME_SWEEP_KEYS = ("format", "scenario_tree", "overrides", "base_dir")


def _clear_sweep_folder(out: Path) -> None:
    """Remove everything in ``out`` but its lock (held by the caller)."""
    for entry in out.iterdir():
        if entry.name == LOCK:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


#: Failed runs a sweep names in its one-line exit (the rest are counted).
NAMED_FAILURES = 5


def failed_runs(out: Path, spec: Sweep, limit: int = NAMED_FAILURES) -> str:
    """The first ``limit`` failed runs of the sweep in ``out`` as ``key: error; ...``.

    Parameters
    ----------
    out : Path
        The sweep's folder.
    spec : Sweep
        The sweep.
    limit : int, optional
        How many to name (the others are counted).

    Returns
    -------
    str
        One line.
    """
    named: list[str] = []
    more = 0
    for run, record in iter_records(out, spec):
        if record is None or record.get("status") == "ok":
            continue
        if len(named) < limit:
            named.append(" ".join(f"{run.key}: {record.get('error', '?')}".split()))
        else:
            more += 1
    return "; ".join(named) + (f"; and {more} more" if more else "")


@click.command()
@click.argument("directory", metavar="DIR", type=click.Path(file_okay=False, path_type=Path))
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
def report(directory: Path, no_figures: bool) -> None:
    """Print the statistics table of the sweep in DIR; write table.csv, table.md, figures/*.png."""
    from fieldseek.plotting import draw_sweep_figures

    spec = read_manifest(directory)  # not a sweep folder: ScenarioError, one line
    prepare_output(directory, "DIR")  # read-only, or a link inside: one line, exit 2
    table = build_table(directory, spec)
    write_tables(directory, table)
    figures = [] if no_figures else draw_sweep_figures(directory, spec)
    click.echo(render_markdown(table), nl=False)
    if figures:
        n = len(figures)
        click.echo(f"wrote {n} figure{'' if n == 1 else 's'} in {directory / 'figures'}",
                   err=True)
