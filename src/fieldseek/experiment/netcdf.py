"""Field snapshots as CF-style xarray datasets (netCDF4 files)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import xarray as xr

from fieldseek.experiment.io import write_atomic
from fieldseek.field.grid import FloatArray, Grid

#: The netCDF engine: netCDF4 (its wheels bundle libnetcdf), the reference implementation.
NETCDF_ENGINE: Literal["netcdf4"] = "netcdf4"


def grid_coords(grid: Grid) -> dict[str, xr.DataArray]:
    """CF coordinate variables ``x`` and ``y`` of the grid's nodes."""
    x, y = grid.coordinates()
    return {
        "x": xr.DataArray(x, dims="x", attrs={"units": "m", "long_name": "x position",
                                              "axis": "X"}),
        "y": xr.DataArray(y, dims="y", attrs={"units": "m", "long_name": "y position",
                                              "axis": "Y"}),
    }


def snapshots_dataset(grid: Grid, times: FloatArray, snapshots: Mapping[str, FloatArray],
                      attrs: Mapping[str, Any]) -> xr.Dataset:
    """Bundle field snapshots into a dataset with dims ``(time, x, y)``.

    Parameters
    ----------
    grid : Grid
        The node grid.
    times : ndarray, shape (T,)
        Simulation time of each snapshot, time units.
    snapshots : mapping of str to ndarray, shape (T, nx, ny)
        Variables to store, e.g. ``{"concentration": ...}``.
    attrs : mapping
        Global attributes (scenario, version, ...).

    Returns
    -------
    xarray.Dataset
        The dataset.
    """
    coords: dict[str, Any] = dict(grid_coords(grid))
    coords["time"] = xr.DataArray(np.asarray(times, dtype=np.float64), dims="time",
                                  attrs={"units": "s", "long_name": "simulation time"})
    data = {name: xr.DataArray(np.asarray(v), dims=("time", "x", "y"),
                               attrs={"units": "1", "long_name": name.replace("_", " ")})
            for name, v in snapshots.items()}
    return xr.Dataset(data, coords=coords, attrs={"Conventions": "CF-1.8", **attrs})


#: zlib level of every numeric variable: 4 is within a few per cent of the best ratio at a
#: fraction of level 9's time (a 400² result: 79 MB uncompressed, ~19 MB).
COMPRESSION_LEVEL = 4


def save_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a dataset to netCDF atomically, its numeric variables zlib-compressed."""
    encoding = {name: {"zlib": True, "complevel": COMPRESSION_LEVEL}
                for name, var in ds.data_vars.items()
                if var.ndim > 0 and var.dtype.kind in "fiu"}
    return write_atomic(path, lambda tmp: ds.to_netcdf(tmp, engine=NETCDF_ENGINE,
                                                       encoding=encoding))
