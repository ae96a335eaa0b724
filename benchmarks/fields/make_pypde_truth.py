"""Write the suite's truth from another solver: a py-pde trajectory as a CF netCDF.

The field ``pypde-truth`` of the field suite replays it (``field.truth``). py-pde (the
``bench`` extra) integrates ``∂c/∂t = ∇·(θ(x) ∇c) − v·∇c`` on the 100 × 100 node grid of
the suite (nodes at 0..99, spacing 1; py-pde's cells are centred on them), with

- θ(x) = 0.04 + 0.25 x / 99, rising from 0.04 to 0.29 across the domain;
- a vortex wind v = ω (−(y − 50), x − 50), ω = 0.004 (|v| = 0.16 at radius 40),
  divergence-free, so ``v·∇c = ∇·(v c)``;
- c = 0 on the walls, and two Gaussian plumes at t = 0 (peak 10 at (30, 35), width 7;
  peak 8 at (68, 66), width 5).

Frames every 10 time units from 0 to 300, written as ``concentration(time, y, x)`` with CF
coordinates ``time`` (s), ``x``, ``y`` (m). Run::

    python benchmarks/fields/make_pypde_truth.py OUT.nc
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

#: Nodes per axis and their spacing (the suite's grid).
SIZE = 100
#: Frame interval and last time, time units.
FRAME_EVERY = 10.0
END_TIME = 300.0
#: The vortex's angular speed, per unit time, and its centre.
OMEGA = 0.004
CENTRE = 50.0
#: py-pde's explicit step, time units (below its stability limit for θ ≤ 0.29, |v| ≤ 0.29).
SOLVER_DT = 0.2


def _initial(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    plumes = ((30.0, 35.0, 10.0, 7.0), (68.0, 66.0, 8.0, 5.0))
    return sum(a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2.0 * w * w))
               for cx, cy, a, w in plumes)


def trajectory() -> tuple[np.ndarray, np.ndarray]:
    """The py-pde frames ``(time, x, y)`` and their times."""
    import pde

    grid = pde.CartesianGrid([[-0.5, SIZE - 0.5], [-0.5, SIZE - 0.5]], [SIZE, SIZE])
    x, y = np.meshgrid(*grid.axes_coords, indexing="ij")
    state = pde.ScalarField(grid, _initial(x, y))
    theta = f"(0.04 + 0.25 * x / {SIZE - 1})"
    rhs = (f"{theta} * laplace(c) + {0.25 / (SIZE - 1)} * d_dx(c)"
           f" + {OMEGA} * (y - {CENTRE}) * d_dx(c) - {OMEGA} * (x - {CENTRE}) * d_dy(c)")
    eq = pde.PDE({"c": rhs}, bc={"value": 0.0})
    storage = pde.MemoryStorage()
    with warnings.catch_warnings():  # newer py-pde renames its explicit solver
        warnings.simplefilter("ignore", UserWarning)
        eq.solve(state, t_range=END_TIME, dt=SOLVER_DT, solver="explicit",
                 tracker=[storage.tracker(FRAME_EVERY)])
    frames = np.stack([np.asarray(f.data) for f in storage])
    return frames, np.asarray(storage.times, dtype=np.float64)


def write(path: Path) -> Path:
    """Write the trajectory to ``path`` (CF netCDF) and return it."""
    import xarray as xr

    frames, times = trajectory()
    axis = np.arange(SIZE, dtype=np.float64)
    ds = xr.Dataset(
        {"concentration": (("time", "y", "x"), frames.transpose(0, 2, 1),
                           {"long_name": "concentration (py-pde, vortex wind)", "units": "1"})},
        coords={"time": ("time", times, {"units": "s", "axis": "T", "standard_name": "time"}),
                "x": ("x", axis, {"units": "m", "axis": "X"}),
                "y": ("y", axis, {"units": "m", "axis": "Y"})},
        attrs={"Conventions": "CF-1.8", "source": "py-pde, benchmarks/fields/make_pypde_truth.py"})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.nc")
    ds.to_netcdf(tmp)
    tmp.replace(path)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    print(f"wrote {write(parser.parse_args().out)}")


if __name__ == "__main__":
    main()
