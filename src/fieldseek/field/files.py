"""Field arrays read from files: one frame (θ(x, y), v(x, y), an initial field) or a trajectory.

Every reader checks the same things before it trusts a file: a regular file of a known kind
(``.npy`` without pickles, or netCDF ``.nc``), of a size bounded by what the caller expects,
holding finite real numbers of the expected shape. A one-frame file with a ``time``
dimension (of any length) is refused, not cut to its first frame. A refusal is a
:class:`FieldFileError` whose message says why without naming the key; the scenario adds
the key and the file.

Layouts. A ``.npy`` frame is stored as the arrays are held, ``[i, j]`` = ``(x, y)``: shape
``(nx, ny)``, or ``(2, nx, ny)`` for a vector field. A netCDF variable follows the CF layout
of the project (``(…, y, x)``, coordinates ``x``, ``y``, ``time``); a variable whose
dimensions are named ``x`` and ``y`` is read whichever their order, one with other names is
taken as ``(y, x)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fieldseek.checks import MAX_REAL
from fieldseek.field.grid import FloatArray

__all__ = ["MAX_TRUTH_FILE_BYTES", "FieldFileError", "Trajectory", "read_frame",
           "read_trajectory", "read_vector_frame"]

#: A one-frame file may exceed its array's bytes by this much (headers, coordinates).
FILE_OVERHEAD_BYTES = 1 << 20
#: Largest truth file (``field.truth``): its frames are held in memory for the run.
MAX_TRUTH_FILE_BYTES = 1 << 30
#: Most frames a truth file may hold.
MAX_TRUTH_FRAMES = 100_000
#: Longest reason quoted from a file reader's error.
_REASON_CHARS = 160
#: Variable names tried first, in order, for a scalar frame; else the file's first variable.
_SCALAR_NAMES = ("concentration", "z", "diffusion", "theta")
#: Component names of a vector (wind) field in a netCDF file, tried in order.
_VECTOR_NAMES = (("vx", "vy"), ("u", "v"), ("advection_x", "advection_y"))
#: Bytes per stored float64 value.
_FLOAT_BYTES = 8


class FieldFileError(ValueError):
    """A field file cannot be used; the message says why (without naming a key)."""


def _checked_path(path: Path, max_bytes: int) -> None:
    if path.suffix not in (".npy", ".nc"):
        raise FieldFileError("expected a .npy or .nc file")
    if not path.is_file():
        raise FieldFileError("no such file" if not path.exists() else "not a regular file")
    size = path.stat().st_size
    if size > max_bytes:
        raise FieldFileError(f"{size:,} bytes, more than the {max_bytes:,} expected")


def _reason(path: Path, err: Exception) -> FieldFileError:
    kind = "a NumPy .npy array" if path.suffix == ".npy" else "a netCDF file"
    reason = " ".join(str(err).split()) or type(err).__name__
    if len(reason) > _REASON_CHARS:
        reason = reason[: _REASON_CHARS - 3] + "..."
    return FieldFileError(f"cannot be read as {kind} of numbers ({reason})")


def _real(values: Any) -> FloatArray:
    a = np.asarray(values)
    if a.dtype.kind not in "fiu":
        raise FieldFileError(f"holds values of type {a.dtype}, not real numbers")
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise FieldFileError("the array holds NaN or inf")
    if a.size and float(np.max(np.abs(a))) > MAX_REAL:
        raise FieldFileError(f"the array holds values beyond ±{MAX_REAL:g}")
    return a


def _as_xy(data: Any, expected: tuple[int, int] | None = None) -> FloatArray:
    """A netCDF variable without a time dimension as an ``(x, y)`` array."""
    dims = tuple(str(d) for d in data.dims)
    if "time" in dims:
        raise FieldFileError(f"variable {data.name!r} has a time dimension ({data.sizes['time']} "
                             "frames) where one frame is expected")
    if len(dims) != 2:
        raise FieldFileError(f"variable {data.name!r} has dimensions {dims}, expected (y, x)")
    if expected is not None:  # the declared shape, before anything is read
        declared = tuple(data.shape) if dims == ("x", "y") else tuple(data.shape)[::-1]
        if declared != tuple(expected):
            raise FieldFileError(f"variable {data.name!r} of shape {tuple(data.shape)} on "
                                 f"{dims}, expected domain.size {tuple(expected)}")
    values = _real(data.values)
    return values if dims == ("x", "y") else values.T


def _open(path: Path) -> Any:
    import xarray as xr

    return xr.open_dataset(path)


def _guarded(path: Path, read: Any) -> Any:
    try:
        return read()
    except FieldFileError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError, EOFError, RuntimeError) as err:
        raise _reason(path, err) from None


def _shape_checked(z: FloatArray, shape: tuple[int, ...], what: str) -> FloatArray:
    if z.shape != tuple(shape):
        raise FieldFileError(f"array of shape {z.shape}, expected {what} {tuple(shape)}")
    return np.ascontiguousarray(z)


def read_frame(path: Path, shape: tuple[int, int]) -> FloatArray:
    """One scalar field on the grid: an initial field or a θ(x, y).

    Parameters
    ----------
    path : Path
        A ``.npy`` array of shape ``(nx, ny)`` without pickles, or a netCDF file whose
        variable ``concentration``, ``z``, ``diffusion``, ``theta`` (or else its first) is
        used, on ``(y, x)``, without a time dimension.
    shape : tuple of int
        The grid's ``(nx, ny)``.

    Returns
    -------
    ndarray, shape (nx, ny)
        C-contiguous float64, finite.

    Raises
    ------
    FieldFileError
        When the file is missing, not regular, too large, unreadable, of another shape, has
        a time dimension, or holds NaN, inf or non-numbers.
    """
    _checked_path(path, math.prod(shape) * _FLOAT_BYTES + FILE_OVERHEAD_BYTES)

    def read() -> FloatArray:
        if path.suffix == ".npy":
            return _real(np.load(path, allow_pickle=False))
        with _open(path) as ds:
            every = [str(n) for n in ds.data_vars]
            names = [n for n in _SCALAR_NAMES if n in every] or every
            if not names:
                raise FieldFileError("the file has no variable")
            return _as_xy(ds[names[0]], shape)

    return _shape_checked(_guarded(path, read), shape, "domain.size")


def read_vector_frame(path: Path, shape: tuple[int, int]) -> FloatArray:
    """A vector field on the grid, e.g. the wind v(x, y).

    Parameters
    ----------
    path : Path
        A ``.npy`` array of shape ``(2, nx, ny)``, or a netCDF file with two variables
        ``vx``, ``vy`` (or ``u``, ``v``) on ``(y, x)``, without a time dimension.
    shape : tuple of int
        The grid's ``(nx, ny)``.

    Returns
    -------
    ndarray, shape (2, nx, ny)
        Both components, C-contiguous float64, finite.

    Raises
    ------
    FieldFileError
        As :func:`read_frame`, or when a component is missing.
    """
    _checked_path(path, 2 * math.prod(shape) * _FLOAT_BYTES + FILE_OVERHEAD_BYTES)

    def read() -> FloatArray:
        if path.suffix == ".npy":
            return _real(np.load(path, allow_pickle=False))
        with _open(path) as ds:
            for names in _VECTOR_NAMES:
                if all(n in ds.data_vars for n in names):
                    return np.stack([_as_xy(ds[n], shape) for n in names])
        tried = ", ".join(" and ".join(n) for n in _VECTOR_NAMES)
        raise FieldFileError(f"no wind components (tried {tried})")

    return _shape_checked(_guarded(path, read), (2, *shape), "(2, nx, ny) =")


@dataclass(frozen=True)
class Trajectory:
    """A field over time as a file holds it (``field.truth``).

    Attributes
    ----------
    times : ndarray, shape (F,)
        Strictly increasing frame times, time units.
    x, y : ndarray, shape (fx,), (fy,)
        Strictly increasing node coordinates of the file's grid, domain units.
    frames : ndarray, shape (F, fx, fy)
        The field at each time, ``[t, i, j]`` = ``(time, x, y)``.
    """

    times: FloatArray
    x: FloatArray
    y: FloatArray
    frames: FloatArray


def _increasing(values: Any, name: str) -> FloatArray:
    a = _real(values).ravel()
    if a.size < 2 or not np.all(np.diff(a) > 0.0):
        raise FieldFileError(f"coordinate {name!r} must hold at least two strictly increasing "
                             "values")
    return a


def read_trajectory(path: Path, max_bytes: int = MAX_TRUTH_FILE_BYTES) -> Trajectory:
    """A CF netCDF ``concentration(time, y, x)`` with its ``time``, ``x`` and ``y``.

    Parameters
    ----------
    path : Path
        The ``.nc`` file.
    max_bytes : int, optional
        Largest accepted file size, bytes.

    Returns
    -------
    Trajectory
        Its frames as ``(time, x, y)``, finite.

    Raises
    ------
    FieldFileError
        When the file is not a usable netCDF trajectory.
    """
    if path.suffix != ".nc":
        raise FieldFileError("expected a netCDF .nc file with concentration(time, y, x)")
    _checked_path(path, max_bytes)

    def read() -> Trajectory:
        with _open(path) as ds:
            if "concentration" not in ds.data_vars:
                raise FieldFileError("the file has no variable 'concentration'")
            data = ds["concentration"]
            if set(data.dims) != {"time", "x", "y"}:
                raise FieldFileError(f"concentration has dimensions {tuple(data.dims)}, "
                                     "expected (time, y, x)")
            if data.sizes["time"] > MAX_TRUTH_FRAMES:
                raise FieldFileError(f"{data.sizes['time']:,} frames, more than the "
                                     f"{MAX_TRUTH_FRAMES:,} allowed")
            coords = {}
            for name in ("time", "x", "y"):
                if name not in ds.variables:
                    raise FieldFileError(f"no coordinate {name!r}")
                values = ds[name].values
                if name == "time" and np.issubdtype(values.dtype, np.timedelta64):
                    values = values / np.timedelta64(1, "s")
                coords[name] = _increasing(values, name)
            frames = _real(data.transpose("time", "x", "y").values)
            return Trajectory(coords["time"], coords["x"], coords["y"],
                              np.ascontiguousarray(frames))

    return _guarded(path, read)
