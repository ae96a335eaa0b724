"""Sweep statistics: one table row per parameter cell, and the series of one figure per axis.

The figures themselves are drawn above this package, by
:func:`fieldseek.plotting.draw_sweep_figures` from :func:`axis_series`.

The table is computed by reading the run records back from ``DIR/runs`` one at a time, in grid
order (so it is the same, bit for bit, whichever back-end ran the sweep and in whatever order the
runs finished). Columns, after one column per axis:

==============================  ===============================================================
column                          meaning
==============================  ===============================================================
runs                            runs in the cell (the number of seeds)
n                               runs recorded ``ok`` with a finite ``final_mapping_error``
failures                        runs recorded ``error``
missing                         runs with no record yet (an interrupted sweep)
invalid                         runs recorded ``ok`` whose ``final_mapping_error`` is not a
                                finite number (a damaged or edited record), left out of n
final_mapping_error_mean        mean of ``final_mapping_error`` over the cell's n runs
final_mapping_error_std         its sample standard deviation (ddof 1; 0 for n = 1)
final_mapping_error_ci95_lo     Student-t 95 % interval of the mean, lower end
final_mapping_error_ci95_hi     upper end
final_normalized_error_mean     mean of ``final_normalized_error``
sources_found_mean              mean number of declared sources
coverage_mean                   mean final visited fraction
steps_per_second_mean           mean simulation speed, steps / s (depends on the machine)
==============================  ===============================================================

Every statistic is over the same n runs: a mean whose metric is not a finite number in one
of them (null, text, an infinity) is NaN (``–`` in the Markdown table), never a mean of fewer
values than n says.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fieldseek.experiment.io import write_atomic
from fieldseek.studies.stats import summarize
from fieldseek.studies.sweep import Sweep, value_label
from fieldseek.studies.sweep_runs import iter_records, read_manifest

__all__ = [
    "COLUMNS",
    "AxisSeries",
    "SweepTable",
    "axis_series",
    "build_table",
    "render_markdown",
    "write_report",
    "write_tables",
]

#: Statistics columns after the axis columns (see the module docstring).
COLUMNS = (
    "runs", "n", "failures", "missing", "invalid",
    "final_mapping_error_mean", "final_mapping_error_std",
    "final_mapping_error_ci95_lo", "final_mapping_error_ci95_hi",
    "final_normalized_error_mean", "sources_found_mean", "coverage_mean",
    "steps_per_second_mean",
)
#: Columns that depend on the machine and load, not on the results.
TIMING_COLUMNS = ("steps_per_second_mean",)
#: Summary metrics averaged per cell: (record key, column).
_MEANS = (("final_normalized_error", "final_normalized_error_mean"),
          ("sources_found", "sources_found_mean"), ("coverage", "coverage_mean"),
          ("steps_per_second", "steps_per_second_mean"))
_STRATEGY = "planner.strategy"


@dataclass(frozen=True)
class SweepTable:
    """The per-cell statistics of a sweep.

    Attributes
    ----------
    axes : list of str
        The axis columns (dotted keys), in grid order.
    rows : list of dict
        One per cell, in grid order: the axis labels (str) then :data:`COLUMNS`.
    total, done, failed : int
        Runs in the grid, runs with a record, runs recorded as errors.
    """

    axes: list[str]
    rows: list[dict[str, Any]]
    total: int
    done: int
    failed: int

    @property
    def columns(self) -> list[str]:
        """Every column: the axes then :data:`COLUMNS`."""
        return [*self.axes, *COLUMNS]


def _number(record: dict[str, Any], key: str) -> float:
    value = record.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return math.nan
    return float(value)


class _Cell:
    """Running tallies of one cell: counts, and the few numbers per run the row needs."""

    def __init__(self, cell: dict[str, Any]) -> None:
        self.cell = cell
        self.runs = self.failures = self.missing = self.invalid = 0
        self.errors: list[float] = []
        self.means: dict[str, list[float]] = {key: [] for key, _ in _MEANS}

    def add(self, record: dict[str, Any] | None) -> None:
        self.runs += 1
        if record is None:
            self.missing += 1
        elif record.get("status") != "ok":
            self.failures += 1
        elif not math.isfinite(error := _number(record, "final_mapping_error")):
            self.invalid += 1
        else:
            self.errors.append(error)
            for key, values in self.means.items():
                values.append(_number(record, key))

    def row(self, axes: Sequence[str]) -> dict[str, Any]:
        row: dict[str, Any] = {name: value_label(self.cell[name]) for name in axes}
        row.update(runs=self.runs, n=len(self.errors), failures=self.failures,
                   missing=self.missing, invalid=self.invalid)
        s = summarize(self.errors)
        row.update(final_mapping_error_mean=float(s.mean), final_mapping_error_std=float(s.std),
                   final_mapping_error_ci95_lo=float(s.ci95[0]),
                   final_mapping_error_ci95_hi=float(s.ci95[1]))
        for key, column in _MEANS:
            row[column] = _mean_of_all(self.means[key])
        return row


def _mean_of_all(values: list[float]) -> float:
    """The mean of every value, NaN when there is none or one is not finite."""
    if not values or not all(math.isfinite(v) for v in values):
        return math.nan
    return float(summarize(values).mean)


def build_table(out_dir: str | Path, sweep: Sweep | None = None) -> SweepTable:
    """Per-cell statistics of the sweep in ``out_dir``, read from its run records.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder.
    sweep : Sweep, optional
        The sweep (default: read from ``DIR/sweep.json``).

    Returns
    -------
    SweepTable
        One row per cell. Records are read one at a time; only a few numbers per run of the
        current cell are kept.
    """
    sweep = read_manifest(out_dir) if sweep is None else sweep
    rows: list[dict[str, Any]] = []
    done = failed = 0
    current: _Cell | None = None
    index = -1
    for spec, record in iter_records(out_dir, sweep):
        if spec.cell_index != index:
            if current is not None:
                rows.append(current.row(sweep.axis_names))
            current, index = _Cell(spec.cell), spec.cell_index
        assert current is not None
        current.add(record)
        done += record is not None
        failed += record is not None and record.get("status") != "ok"
    if current is not None:
        rows.append(current.row(sweep.axis_names))
    return SweepTable(sweep.axis_names, rows, sweep.n_runs, done, failed)


def _csv_value(value: Any) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def _md_value(value: Any) -> str:
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.4g}"
    return str(value).replace("|", "\\|")


def render_csv(table: SweepTable) -> str:
    """The table as CSV text (floats at full precision, ``nan`` when undefined)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(table.columns)
    for row in table.rows:
        writer.writerow([_csv_value(row[c]) for c in table.columns])
    return buffer.getvalue()


def render_markdown(table: SweepTable) -> str:
    """The table as a GitHub Markdown table (4 significant digits), with a status line."""
    short = {"final_mapping_error_mean": "e_M mean", "final_mapping_error_std": "e_M std",
             "final_mapping_error_ci95_lo": "e_M 95% lo", "final_mapping_error_ci95_hi":
             "e_M 95% hi", "final_normalized_error_mean": "norm. err mean",
             "sources_found_mean": "sources mean", "coverage_mean": "coverage mean",
             "steps_per_second_mean": "steps/s mean"}
    headers = [short.get(c, c) for c in table.columns]
    lines = ["| " + " | ".join(headers) + " |",
             "|" + "|".join("---" if c in table.axes else "---:" for c in table.columns) + "|"]
    for row in table.rows:
        lines.append("| " + " | ".join(_md_value(row[c]) for c in table.columns) + " |")
    invalid = sum(int(row["invalid"]) for row in table.rows)
    status = f"{table.done} of {table.total} runs recorded, {table.failed} failed" + (
        f", {invalid} invalid (a recorded e_M that is not a finite number)." if invalid else ".")
    return "\n".join(lines) + "\n\n" + status + "\n"


def write_tables(out_dir: str | Path, table: SweepTable) -> tuple[Path, Path]:
    """Write ``DIR/table.csv`` and ``DIR/table.md`` atomically; return their paths."""
    out = Path(out_dir)
    csv_text, md_text = render_csv(table), render_markdown(table)
    csv_path = write_atomic(out / "table.csv",
                            lambda p: p.write_text(csv_text, encoding="utf-8"))
    md_path = write_atomic(out / "table.md", lambda p: p.write_text(md_text, encoding="utf-8"))
    return csv_path, md_path


def _is_numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


@dataclass(frozen=True)
class AxisSeries:
    """The statistics behind one axis' figure: the final e_M per value, one line per strategy.

    Attributes
    ----------
    axis : str
        The axis' dotted key.
    labels : list of str
        Its values as labels.
    xs : list of float
        Where they go on the x axis (the values when numeric, else 0, 1, ...).
    numeric : bool
        The values are numbers.
    lines : dict of str to list of Summary
        One entry per strategy ("" when the strategy is not an axis, or is this one): the
        summary of the final mapping errors at each value, pooled over the other axes.
    pooled : list of str
        The other axes pooled over.
    """

    axis: str
    labels: list[str]
    xs: list[float]
    numeric: bool
    lines: dict[str, list[Any]]
    pooled: list[str]


def axis_series(out_dir: str | Path, sweep: Sweep | None = None) -> list[AxisSeries]:
    """Per axis, the mean final mapping error with its 95 % interval at each value.

    With ``planner.strategy`` among the axes, each other axis has one line per strategy.
    Runs are pooled over the other axes; failed and missing runs are left out.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder.
    sweep : Sweep, optional
        The sweep (default: read from ``DIR/sweep.json``).

    Returns
    -------
    list of AxisSeries
        One per axis, in the sweep's order (none when the sweep has no axis).
    """
    sweep = read_manifest(out_dir) if sweep is None else sweep
    if not sweep.axes:
        return []
    by_strategy = _STRATEGY in sweep.axis_names
    # axis -> (strategy label or "", value label) -> final mapping errors of its ok runs
    groups: dict[str, dict[tuple[str, str], list[float]]] = {
        name: defaultdict(list) for name in sweep.axis_names}
    for spec, record in iter_records(out_dir, sweep):
        if record is None or record.get("status") != "ok":
            continue
        error = _number(record, "final_mapping_error")
        if not math.isfinite(error):  # counted as invalid in the table
            continue
        line = value_label(spec.cell[_STRATEGY]) if by_strategy else ""
        for name in sweep.axis_names:
            groups[name][(line if name != _STRATEGY else "", value_label(spec.cell[name]))
                         ].append(error)
    strategies = [value_label(v) for v in dict(sweep.axes)[_STRATEGY]] if by_strategy else []
    series = []
    for name, values in sweep.axes:
        labels = [value_label(v) for v in values]
        numeric = _is_numeric(values)
        xs = [float(v) for v in values] if numeric else [float(i) for i in range(len(values))]
        lines = strategies if by_strategy and name != _STRATEGY else [""]
        pooled = [a for a in sweep.axis_names if a != name and not (a == _STRATEGY and lines[0])]
        series.append(AxisSeries(name, labels, xs, numeric,
                                 {line: [summarize(groups[name].get((line, label), []))
                                         for label in labels] for line in lines}, pooled))
    return series


def write_report(out_dir: str | Path) -> tuple[SweepTable, list[Path]]:
    """Write ``table.csv`` and ``table.md`` of a sweep folder (figures: see ``plotting``).

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder (with ``sweep.json``).

    Returns
    -------
    tuple of (SweepTable, list of Path)
        The table, and every file written.
    """
    table = build_table(out_dir, read_manifest(out_dir))
    return table, list(write_tables(out_dir, table))
