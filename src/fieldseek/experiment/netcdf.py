"""CF netCDF for fields: coordinates, the file layout of 2-D fields, checked opening.

The contract (shared by ``field.nc`` of ``fieldseek simulate``, ``result.nc`` and
``reconstruction.nc``): every 2-D field variable is on ``(…, y, x)``; ``x`` and ``y`` are the
grid's node positions (units "m", axis X / Y) and ``time`` the snapshots' times (units "s",
axis "T", standard_name "time"). In memory fields stay ``[i, j]`` = ``(x, y)`` (DESIGN.md §3):
:func:`field_to_file` and :func:`file_to_field` transpose at the file boundary and nowhere
else.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr

from fieldseek.errors import DataFileError
from fieldseek.experiment.io import write_atomic
from fieldseek.field.grid import FloatArray, Grid

#: The netCDF engine: netCDF4 (its wheels bundle libnetcdf), the reference implementation.
NETCDF_ENGINE: Literal["netcdf4"] = "netcdf4"
#: The dimensions of a stack of 2-D fields in a file.
STACK_DIMS = ("time", "y", "x")


def grid_coords(grid: Grid) -> dict[str, xr.DataArray]:
    """CF coordinate variables ``x`` and ``y`` of the grid's nodes (m, axes X and Y)."""
    x, y = grid.coordinates()
    return {
        "x": xr.DataArray(x, dims="x", attrs={"units": "m", "long_name": "x position",
                                              "standard_name": "projection_x_coordinate",
                                              "axis": "X"}),
        "y": xr.DataArray(y, dims="y", attrs={"units": "m", "long_name": "y position",
                                              "standard_name": "projection_y_coordinate",
                                              "axis": "Y"}),
    }


def time_coord(times: FloatArray) -> xr.DataArray:
    """The CF time coordinate of a stack of fields: seconds, axis T, standard_name time.

    Parameters
    ----------
    times : ndarray, shape (T,)
        Simulation time of each field, time units (written as seconds).

    Returns
    -------
    xarray.DataArray
        The coordinate ``time`` on the dimension ``time``.
    """
    return xr.DataArray(np.asarray(times, dtype=np.float64), dims="time",
                        attrs={"units": "s", "long_name": "simulation time",
                               "standard_name": "time", "axis": "T"})


def field_to_file(stack: np.ndarray) -> np.ndarray:
    """A stack of fields ``(..., nx, ny)`` in the file's order ``(..., ny, nx)`` (a view).

    Parameters
    ----------
    stack : ndarray, shape (..., nx, ny)
        Fields indexed ``[i, j]`` = ``(x, y)``.

    Returns
    -------
    ndarray, shape (..., ny, nx)
        The same values, indexed ``[j, i]`` (dtype kept).
    """
    return np.swapaxes(np.asarray(stack), -1, -2)


def file_to_field(stack: np.ndarray) -> np.ndarray:
    """A stack read from a file ``(..., ny, nx)`` back in memory order ``(..., nx, ny)``.

    Parameters
    ----------
    stack : ndarray, shape (..., ny, nx)
        As stored.

    Returns
    -------
    ndarray, shape (..., nx, ny)
        A C-contiguous copy indexed ``[i, j]`` (dtype kept).
    """
    return np.ascontiguousarray(np.swapaxes(np.asarray(stack), -1, -2))


def snapshots_dataset(grid: Grid, times: FloatArray, snapshots: Mapping[str, FloatArray],
                      attrs: Mapping[str, Any]) -> xr.Dataset:
    """Bundle field snapshots into a CF dataset with dims ``(time, y, x)``.

    Parameters
    ----------
    grid : Grid
        The node grid.
    times : ndarray, shape (T,)
        Simulation time of each snapshot, time units.
    snapshots : mapping of str to ndarray, shape (T, nx, ny)
        Variables to store, e.g. ``{"concentration": ...}`` (in memory order; transposed
        here).
    attrs : mapping
        Global attributes (scenario, version, ...).

    Returns
    -------
    xarray.Dataset
        The dataset.
    """
    coords: dict[str, Any] = dict(grid_coords(grid))
    coords["time"] = time_coord(times)
    data = {name: xr.DataArray(field_to_file(v), dims=STACK_DIMS,
                               attrs={"units": "1", "long_name": name.replace("_", " ")})
            for name, v in snapshots.items()}
    return xr.Dataset(data, coords=coords, attrs={"Conventions": "CF-1.8", **attrs})


def open_checked(path: str | Path, required: Iterable[str], *, what: str,
                 dims: Mapping[str, tuple[str, ...]] | None = None) -> xr.Dataset:
    """Open a netCDF file, load it and check that it holds what a reader needs.

    Parameters
    ----------
    path : str or Path
        The file.
    required : iterable of str
        Variables it must hold.
    what : str
        What the file should be, for the message (e.g. ``"an episode result"``).
    dims : mapping of str to tuple of str, optional
        Variables whose dimensions must be exactly these.

    Returns
    -------
    xarray.Dataset
        The loaded dataset (the file is closed).

    Raises
    ------
    DataFileError
        In one line naming the file: not a regular file, not readable as netCDF, a variable
        missing (the first one named; a ``field.nc`` of ``fieldseek simulate`` is named as
        such) or on other dimensions (an older layout).
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"{path}: not a regular file")
    try:
        with xr.open_dataset(path, engine=NETCDF_ENGINE) as ds:
            ds = ds.load()
    except (OSError, ValueError, RuntimeError) as err:
        reason = " ".join(str(err).split())[:160] or type(err).__name__
        raise DataFileError(f"{path}: cannot be read as netCDF ({reason})") from None
    for name in required:
        if name not in ds.variables:
            kind = (" (it is a field file of `fieldseek simulate`)"
                    if "concentration" in ds.variables else "")
            raise DataFileError(f"{path}: not {what} of this fieldseek version{kind}: it has "
                                f"no variable {name!r}")
    for name, want in (dims or {}).items():
        if tuple(ds[name].dims) != tuple(want):
            raise DataFileError(f"{path}: variable {name!r} is on {tuple(ds[name].dims)}, "
                                f"expected {tuple(want)} (an older layout; write it again "
                                "with this version)")
    return ds


#: zlib level of every numeric variable: 4 is within a few per cent of the best ratio at a
#: fraction of level 9's time (a 400² result: 79 MB uncompressed, ~19 MB).
COMPRESSION_LEVEL = 4


def save_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a dataset to netCDF atomically, its numeric variables zlib-compressed.

    A dimension labelled by strings (``xy`` = ``["x", "y"]``) is written as a character
    array (cfchecker reads no variable-length strings) and named in the ``coordinates``
    attribute of the variables on it, so that CF readers take it for the labels it is and
    xarray reads it back as the dimension's index (``ds.center.sel(xy="x")``).

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset (not modified).
    path : str or Path
        The file to write.

    Returns
    -------
    Path
        ``path``.
    """
    ds = ds.copy(deep=False)
    labels = [str(n) for n, c in ds.coords.items() if n in ds.dims and c.dtype.kind in "USO"]
    encoding: dict[str, dict[str, Any]] = {name: {"dtype": "S1"} for name in labels}
    for name, var in ds.data_vars.items():
        if var.ndim > 0 and var.dtype.kind in "fiu":
            encoding[str(name)] = {"zlib": True, "complevel": COMPRESSION_LEVEL}
        on = [n for n in labels if n in var.dims]
        if on:  # xarray names only the auxiliary coordinates: the labels are added
            aux = [str(n) for n, c in ds.coords.items()
                   if n not in ds.dims and set(c.dims) <= set(var.dims)]
            var.encoding = {**var.encoding, "coordinates": " ".join(on + aux)}
    return write_atomic(path, lambda tmp: ds.to_netcdf(tmp, engine=NETCDF_ENGINE,
                                                       encoding=encoding))
