"""Write the data files of the field examples (deterministic; no random numbers).

- ``theta-map.npy``: θ(x, y) for ``theta-map.toml``: 0.03 in a still western half, 0.25 in
  an eastern half, blended over ~10 units about x = 50 (100 × 100 nodes, float32).
- ``wind-map.npy``: v(x, y) for ``wind-map.toml``, shape (2, 100, 100): a shear wind
  ``v_x = 0.2 y / 99``, ``v_y = 0`` (still along the south wall, 0.2 along the north one;
  divergence-free).
- ``replayed-truth.nc``: a CF netCDF ``concentration(time, y, x)`` for
  ``replayed-truth.toml``: our own simulator run on a coarser grid (51 × 51 nodes, spacing 2,
  covering the 100 × 100 domain), θ(x, y) of ``theta-map.npy`` sampled there and the wind
  table of ``turning-wind.toml``, frames every 20 time units to 300 (float32).

Run from anywhere (with fieldseek importable)::

    python examples/make_field_examples.py
"""

from pathlib import Path

import numpy as np
import xarray as xr

from fieldseek.field import Grid
from fieldseek.field.simulation import initial_field_from, simulate, truth_stepper_from
from fieldseek.field.variable import WindTable

HERE = Path(__file__).resolve().parent
SIZE = 100
#: The replayed truth's grid: 51 nodes per axis, spacing 2 (it covers 0..100).
COARSE, COARSE_SPACING = 51, 2.0
#: Its frame interval and last time, time units.
FRAME_EVERY, END_TIME = 20, 300
#: The turning wind of turning-wind.toml (rows t, vx, vy).
TURNING = np.array([[0.0, 0.1, 0.0], [150.0, 0.0, 0.1], [300.0, -0.1, 0.0]])


def theta(x: np.ndarray) -> np.ndarray:
    """θ at positions ``x`` (the west–east blend)."""
    return 0.03 + 0.22 / (1.0 + np.exp(-(x - 50.0) / 5.0))


def _nodes(size: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    axis = np.arange(size) * spacing
    return np.meshgrid(axis, axis, indexing="ij")


def replayed_truth() -> xr.Dataset:
    """The coarse simulation as a CF dataset."""
    grid = Grid(COARSE, COARSE, COARSE_SPACING)
    x, _ = _nodes(COARSE, COARSE_SPACING)
    positions = np.array([[30.0, 40.0], [70.0, 60.0]])
    z = initial_field_from(grid, "dirichlet", positions, np.array([10.0, 8.0]),
                           np.array([7.0, 6.0]))
    stepper = truth_stepper_from(grid, theta(x), WindTable(TURNING[:, 0], TURNING[:, 1:]), 1.0,
                                 "dirichlet", "auto", positions, np.zeros(2), np.ones(2))
    frames = simulate(stepper, z, END_TIME, record_every=FRAME_EVERY)
    axis = np.arange(COARSE) * COARSE_SPACING
    return xr.Dataset(
        {"concentration": (("time", "y", "x"), frames.transpose(0, 2, 1).astype(np.float32),
                           {"units": "1", "long_name": "concentration"})},
        coords={"time": ("time", np.arange(0, END_TIME + 1, FRAME_EVERY, dtype=float),
                         {"units": "s", "axis": "T", "standard_name": "time"}),
                "x": ("x", axis, {"units": "m", "axis": "X"}),
                "y": ("y", axis, {"units": "m", "axis": "Y"})},
        attrs={"Conventions": "CF-1.8", "source": "examples/make_field_examples.py"})


def main() -> None:
    """Write the three files beside this script."""
    x, y = _nodes(SIZE, 1.0)
    np.save(HERE / "theta-map.npy", theta(x).astype(np.float32))
    np.save(HERE / "wind-map.npy", np.stack([0.2 * y / (SIZE - 1), 0.0 * y]).astype(np.float32))
    replayed_truth().to_netcdf(HERE / "replayed-truth.nc")
    for name in ("theta-map.npy", "wind-map.npy", "replayed-truth.nc"):
        print(f"wrote {HERE / name} ({(HERE / name).stat().st_size:,} bytes)")


if __name__ == "__main__":
    main()
