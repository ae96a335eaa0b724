"""Logged readings from a file: a run's ``result.nc``, a CSV table, or Parquet.

A table has one row per reading and the columns ``time,robot,x,y,value`` and optionally
``noise_std`` (other columns are ignored): ``time`` in time units, non-decreasing; ``robot``
an integer index from 0; ``x``, ``y`` in domain units; ``value`` in concentration units (an
empty cell, ``nan`` or ``NaN`` is a missing reading); ``noise_std`` >= 0 (default: the
scenario's ``robots.noise_std``). A ``result.nc`` holds its run's readings
(:mod:`fieldseek.experiment.readings`) and also the robots' positions, the true field, the
declared sources and the scenario, which :mod:`fieldseek.experiment.reconstruct` uses.

A file that cannot be used is refused with a :class:`~fieldseek.errors.DataFileError` of one
line naming the file and the column, row or value at fault (rows are counted as a
spreadsheet counts them: the header is row 1).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fieldseek.errors import DataFileError
from fieldseek.experiment.readings import READING_MISSING, READING_USED, ReadingLog
from fieldseek.field.grid import FloatArray

__all__ = ["MAX_READINGS_FILE_BYTES", "REQUIRED_COLUMNS", "LoggedReadings", "read_readings",
           "readings_from_table"]

#: Columns a readings table must have; ``noise_std`` may follow.
REQUIRED_COLUMNS = ("time", "robot", "x", "y", "value")
#: Largest readings file read, bytes (a CSV row is ~60 bytes: ~35 million readings).
MAX_READINGS_FILE_BYTES = 2 << 30
#: Cells read as a missing value.
_MISSING_CELLS = frozenset({"", "nan", "NaN", "NAN"})


@dataclass(frozen=True)
class LoggedReadings:
    """Readings to reconstruct from, and what else their file holds.

    Attributes
    ----------
    source : str
        The file, for messages.
    log : ReadingLog
        The readings (``std`` NaN where the file gave none: the scenario's is used).
    row_offset : int
        Row number of reading 0 in the file (2 for a table with its header; 0 for a result,
        whose readings are numbered from 0).
    result : EpisodeResult or None
        The run, when the file is a ``result.nc`` (its robots, truth, sources, scenario).
    """

    source: str
    log: ReadingLog
    row_offset: int
    result: Any = None

    def where(self, index: int) -> str:
        """How a message names reading ``index``: ``row 12`` of a table, ``reading 10``."""
        if self.result is not None:
            return f"reading {index}"
        return f"row {index + self.row_offset}"


def read_readings(path: str | Path) -> LoggedReadings:
    """Read logged readings from a ``.nc`` result, a ``.csv`` or a ``.parquet`` table.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    LoggedReadings
        The readings (in file order) and, for a result, the run.

    Raises
    ------
    DataFileError
        Not a regular file, too big, of an unknown kind, empty, or holding a bad column,
        cell or value (named with its row).
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: not a regular file")
    size = path.stat().st_size
    if size > MAX_READINGS_FILE_BYTES:
        raise DataFileError(f"{path}: {size} bytes, above the limit of "
                            f"{MAX_READINGS_FILE_BYTES} bytes for a readings file")
    if size == 0:
        raise DataFileError(f"{path}: the file is empty")
    kind = path.suffix.lower()
    if kind == ".nc":
        from fieldseek.experiment.result import EpisodeResult

        res = EpisodeResult.load(path)
        if len(res.readings) == 0:
            raise DataFileError(f"{path}: the result holds no readings")
        return LoggedReadings(str(path), res.readings, 0, res)
    if kind == ".csv":
        columns = _csv_columns(path)
    elif kind in (".parquet", ".pq"):
        columns = _parquet_columns(path)
    else:
        raise DataFileError(f"{path}: unknown kind {path.suffix!r} (give a .nc result, a .csv "
                            "or a .parquet table)")
    return LoggedReadings(str(path), readings_from_table(columns, str(path)), 2)


def _csv_columns(path: Path) -> dict[str, list[str]]:
    """The CSV's columns as lists of cells (header row 1), checked for shape."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise DataFileError(f"{path}: cannot be read as UTF-8 text ({err})") from None
    rows = list(csv.reader(io.StringIO(text)))
    while rows and not any(cell.strip() for cell in rows[-1]):
        rows.pop()  # trailing blank lines
    if not rows:
        raise DataFileError(f"{path}: the file is empty")
    header = [h.strip() for h in rows[0]]
    width = len(header)
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != width:
            raise DataFileError(f"{path}: row {n} has {len(row)} cells, the header {width}")
    return {name: [row[c].strip() for row in rows[1:]] for c, name in enumerate(header)}


def _parquet_columns(path: Path) -> dict[str, list[Any]]:
    """A Parquet table's columns (needs pyarrow, which fieldseek does not depend on)."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise DataFileError(f"{path}: reading Parquet needs pyarrow (pip install pyarrow), "
                            "or give a .csv") from None
    try:
        table = pq.read_table(path)
    except Exception as err:  # noqa: BLE001 - pyarrow raises many kinds; one line here
        raise DataFileError(f"{path}: cannot be read as Parquet ({err})") from None
    return {str(name): table.column(name).to_pylist() for name in table.column_names}


def _numbers(cells: list[Any], column: str, source: str, missing_ok: bool) -> FloatArray:
    """A column as float64; the first cell that is not a number is named with its row."""
    if missing_ok:
        cells = ["nan" if c is None or (isinstance(c, str) and c in _MISSING_CELLS) else c
                 for c in cells]
    try:
        return np.asarray(cells, dtype=np.float64)
    except (TypeError, ValueError):
        pass
    for n, cell in enumerate(cells, start=2):
        try:
            float(cell)
        except (TypeError, ValueError):
            raise DataFileError(f"{source}: column {column!r}, row {n}: {cell!r} is not a "
                                "number") from None
    raise DataFileError(f"{source}: column {column!r} is not numeric")  # pragma: no cover


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def readings_from_table(columns: dict[str, list[Any]], source: str) -> ReadingLog:
    """Check a readings table's columns and make a :class:`ReadingLog` of them.

    Parameters
    ----------
    columns : dict of str to list
        Column name to cells (strings or numbers), one per reading, in file order.
    source : str
        The file, for messages.

    Returns
    -------
    ReadingLog
        ``status`` is used, or missing where ``value`` is NaN (the reconstruction applies
        the scenario's sensor-health test and innovation gate itself); ``std`` is NaN where
        the table has no ``noise_std``.

    Raises
    ------
    DataFileError
        A column missing, a cell not a number (its row named), times that go back, a robot
        index that is not a whole number >= 0, a non-finite position or time, a negative
        or non-finite ``noise_std``, or no rows.
    """
    for name in REQUIRED_COLUMNS:
        if name not in columns:
            raise DataFileError(f"{source}: no column {name!r} (a readings table has the "
                                f"columns {','.join(REQUIRED_COLUMNS)}[,noise_std])")
    n = len(columns["time"])
    if n == 0:
        raise DataFileError(f"{source}: the table has no readings (only a header)")
    data = {name: _numbers(columns[name], name, source, missing_ok=name == "value")
            for name in (*REQUIRED_COLUMNS, *(["noise_std"] if "noise_std" in columns else []))}
    for name in ("time", "robot", "x", "y"):
        bad = ~np.isfinite(data[name])
        if bad.any():
            i = _first_bad(bad)
            raise DataFileError(f"{source}: column {name!r}, row {i + 2}: "
                                f"{columns[name][i]!r} is not a finite number")
    back = np.diff(data["time"]) < 0
    if back.any():
        i = _first_bad(back) + 1
        raise DataFileError(f"{source}: column 'time', row {i + 2}: {data['time'][i]:g} is "
                            f"before the row above ({data['time'][i - 1]:g}); times must not "
                            "decrease")
    robot = data["robot"]
    bad = (robot < 0) | (robot != np.floor(robot))
    if bad.any():
        i = _first_bad(bad)
        raise DataFileError(f"{source}: column 'robot', row {i + 2}: {columns['robot'][i]!r} "
                            "is not a robot index (a whole number >= 0)")
    std = data.get("noise_std", np.full(n, np.nan))
    if "noise_std" in data:
        bad = ~(std >= 0.0) | ~np.isfinite(std)
        if bad.any():
            i = _first_bad(bad)
            raise DataFileError(f"{source}: column 'noise_std', row {i + 2}: "
                                f"{columns['noise_std'][i]!r} is not a standard deviation "
                                "(a finite number >= 0)")
    value = data["value"]
    inf = np.isinf(value)
    if inf.any():
        i = _first_bad(inf)
        raise DataFileError(f"{source}: column 'value', row {i + 2}: "
                            f"{columns['value'][i]!r} is infinite (leave the cell empty for a "
                            "missing reading)")
    status = np.where(np.isnan(value), READING_MISSING, READING_USED).astype(np.int8)
    return ReadingLog(time=data["time"], robot=robot.astype(np.int64), x=data["x"],
                      y=data["y"], value=value, std=std, status=status)

