"""The truth field of a scenario: its initial state, its stepper, and whole simulations."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fieldseek.field.grid import FloatArray
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.sources import emission_field, gaussian_sources
from fieldseek.scenario import Scenario, ScenarioError


def _load_array(path: Path, spec: str) -> FloatArray:
    """The array in ``path``; ScenarioError naming ``field.initial`` when it cannot be read."""
    if path.suffix not in (".npy", ".nc"):
        raise ScenarioError(f"field.initial = {spec!r}: expected a .npy or .nc file")
    try:
        return _read_array(path)
    except ScenarioError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError, EOFError) as err:
        kind = "a NumPy .npy array" if path.suffix == ".npy" else "a netCDF file"
        reason = " ".join(str(err).split()) or type(err).__name__
        if len(reason) > 160:
            reason = reason[:157] + "..."
        raise ScenarioError(f"field.initial = {spec!r}: cannot be read as {kind} of numbers "
                            f"({reason})") from None


def _read_array(path: Path) -> FloatArray:
    if path.suffix == ".npy":
        return np.asarray(np.load(path, allow_pickle=False), dtype=np.float64)
    if path.suffix == ".nc":
        import xarray as xr

        with xr.open_dataset(path) as ds:
            every = [str(n) for n in ds.data_vars]
            names = [n for n in ("concentration", "z") if n in every] or every
            if not names:
                raise ScenarioError(f"field.initial = {str(path)!r}: the file has no variable")
            data = ds[names[0]]
            if "time" in data.dims:
                data = data.isel(time=0)
            return np.asarray(data.values, dtype=np.float64)
    raise ScenarioError(f"field.initial = {str(path)!r}: expected a .npy or .nc file")


def initial_field(scenario: Scenario) -> FloatArray:
    """The field at step 0: the sum of the source plumes, or an array loaded from a file.

    Parameters
    ----------
    scenario : Scenario
        The scenario; ``field.initial`` is ``"sources"`` or a path (relative to the scenario
        file's folder) to a ``.npy`` or ``.nc`` array of shape (nx, ny).

    Returns
    -------
    ndarray, shape (nx, ny)
        The initial field; zero on the boundary for Dirichlet.

    Raises
    ------
    ScenarioError
        When the file is missing, of the wrong shape, or holds NaN or inf.
    """
    grid = scenario.grid
    spec = scenario.field.initial
    if spec == "sources":
        srcs = scenario.field.sources
        z = gaussian_sources(grid, scenario.source_positions(),
                             np.array([s.amplitude for s in srcs]),
                             np.array([s.width for s in srcs]))
    else:
        path = Path(spec)
        if not path.is_absolute() and scenario.base_dir is not None:
            path = scenario.base_dir / path
        if not path.is_file():
            raise ScenarioError(f"field.initial = {spec!r}: no such file")
        z = _load_array(path, spec)
        if z.ndim != 2 or z.shape != grid.shape:
            raise ScenarioError(f"field.initial = {spec!r}: array of shape {z.shape}, "
                                f"expected domain.size {grid.shape}")
        if not np.all(np.isfinite(z)):
            raise ScenarioError(f"field.initial = {spec!r}: the array holds NaN or inf")
        z = np.ascontiguousarray(z)
    if scenario.domain.boundary == "dirichlet":
        z[0, :] = z[-1, :] = 0.0
        z[:, 0] = z[:, -1] = 0.0
    return z


def make_truth_stepper(scenario: Scenario) -> FieldStepper:
    """The stepper of the scenario's true field (diffusion, wind, boundary, emission)."""
    grid = scenario.grid
    srcs = scenario.field.sources
    source = emission_field(grid, scenario.source_positions(),
                            np.array([s.emission for s in srcs]),
                            np.array([s.width for s in srcs])) if srcs else None
    f = scenario.field
    try:
        return make_stepper(grid, f.diffusion, f.advection, f.dt, scenario.domain.boundary,
                            f.scheme, source)
    except ValueError as err:
        raise ScenarioError(f"field.scheme = {f.scheme!r}, field.dt = {f.dt:g}: {err}") from None


def simulate_field(scenario: Scenario, steps: int | None = None,
                   record_every: int | None = None) -> FloatArray:
    """Simulate the true field with no robots.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int, optional
        Number of steps of ``field.dt`` (default: ``run.steps``).
    record_every : int, optional
        When given, return snapshots every ``record_every`` steps instead of the last field.

    Returns
    -------
    ndarray, shape (nx, ny), or (T, nx, ny) with ``record_every``
        The field after ``steps`` steps; or the snapshots at steps 0, r, 2r, ... (and the last).
    """
    steps = scenario.run.steps if steps is None else int(steps)
    if steps < 0:
        raise ValueError(f"steps = {steps}: must be >= 0")
    z = initial_field(scenario)
    stepper = make_truth_stepper(scenario)
    if record_every is None:
        return stepper.advance(z, steps)
    marks = snapshot_steps(steps, record_every)
    out = np.empty((len(marks), *z.shape))
    out[0] = z
    for n in range(1, len(marks)):
        stepper.advance(z, marks[n] - marks[n - 1])
        out[n] = z
    return out


def snapshot_steps(steps: int, record_every: int) -> list[int]:
    """Steps at which snapshots are taken: 0, r, 2r, ... and always the last step."""
    marks = list(range(0, steps + 1, record_every))
    if marks[-1] != steps:
        marks.append(steps)
    return marks
