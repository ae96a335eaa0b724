"""The true field from plain parameters: its initial state, its stepper, whole simulations.

Nothing here knows a scenario: :mod:`fieldseek.truth` composes these functions from a
:class:`~fieldseek.scenario.Scenario` (and the scenario's validation calls them the same way),
so the dependencies run one way: ``field`` ← ``scenario`` ← ``truth`` ← ``experiment``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fieldseek.checks import MAX_REAL
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.sources import emission_field, gaussian_sources

__all__ = ["InitialFieldError", "initial_field_from", "load_initial_array", "simulate",
           "snapshot_steps", "truth_stepper_from"]

#: Longest reason quoted from a file reader's error.
_REASON_CHARS = 160
#: dtype kinds an initial field may hold: booleans, integers, floats (not complex, dates).
_REAL_KINDS = "biuf"


class InitialFieldError(ValueError):
    """An initial-field file cannot be used; the message says why (without naming a key)."""


def _checked_layout(shape: tuple[int, ...], dtype: np.dtype, expected: tuple[int, int]) -> None:
    """Refuse an array of another shape or of non-real numbers before it is read."""
    if len(shape) != 2 or tuple(shape) != tuple(expected):
        raise InitialFieldError(f"array of shape {tuple(shape)}, expected domain.size "
                                f"{tuple(expected)}")
    if dtype.kind not in _REAL_KINDS:
        raise InitialFieldError(f"array of {dtype} values, expected real numbers")


def _read_array(path: Path, shape: tuple[int, int]) -> FloatArray:
    if path.suffix == ".npy":  # memory-mapped: the header's shape and dtype before the data
        mapped = np.load(path, allow_pickle=False, mmap_mode="r")
        _checked_layout(mapped.shape, mapped.dtype, shape)
        return np.array(mapped, dtype=np.float64)
    import xarray as xr

    with xr.open_dataset(path) as ds:
        every = [str(n) for n in ds.data_vars]
        names = [n for n in ("concentration", "z") if n in every] or every
        if not names:
            raise InitialFieldError("the file has no variable")
        data = ds[names[0]]
        if "time" in data.dims:
            data = data.isel(time=0)
        _checked_layout(data.shape, data.dtype, shape)  # declared: nothing read yet
        return np.asarray(data.values, dtype=np.float64)


def load_initial_array(path: Path, shape: tuple[int, int]) -> FloatArray:
    """Read an initial field from a ``.npy`` or ``.nc`` file and check it.

    Parameters
    ----------
    path : Path
        The file (a NumPy array without pickles, or a netCDF file whose variable
        ``concentration``, ``z`` or else the first is used, at its first ``time``).
    shape : tuple of int
        The grid's ``(nx, ny)``.

    Returns
    -------
    ndarray, shape (nx, ny)
        The array, C-contiguous float64.

    Raises
    ------
    InitialFieldError
        When the file is missing, unreadable, of another shape or of non-real numbers (checked
        before the data is read), or holds NaN, inf or a magnitude above ``MAX_REAL``.
    """
    if path.suffix not in (".npy", ".nc"):
        raise InitialFieldError("expected a .npy or .nc file")
    if not path.is_file():
        raise InitialFieldError("no such file")
    try:
        z = _read_array(path, shape)
    except InitialFieldError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError, EOFError) as err:
        kind = "a NumPy .npy array" if path.suffix == ".npy" else "a netCDF file"
        reason = " ".join(str(err).split()) or type(err).__name__
        if len(reason) > _REASON_CHARS:
            reason = reason[: _REASON_CHARS - 3] + "..."
        raise InitialFieldError(f"cannot be read as {kind} of numbers ({reason})") from None
    if z.ndim != 2 or z.shape != tuple(shape):
        raise InitialFieldError(f"array of shape {z.shape}, expected domain.size {tuple(shape)}")
    if not np.all(np.isfinite(z)):
        raise InitialFieldError("the array holds NaN or inf")
    if float(np.max(np.abs(z))) > MAX_REAL:
        raise InitialFieldError(f"the array holds values beyond ±{MAX_REAL:g}")
    return np.ascontiguousarray(z)


def initial_field_from(grid: Grid, boundary: str, positions: FloatArray,
                       amplitudes: FloatArray, widths: FloatArray,
                       array: FloatArray | None = None) -> FloatArray:
    """The field at step 0: a given array, or the sum of Gaussian plumes.

    Parameters
    ----------
    grid : Grid
        The node grid.
    boundary : str
        The walls; ``"dirichlet"`` zeroes the boundary nodes.
    positions : ndarray, shape (S, 2)
        Plume centres, domain units (used without ``array``).
    amplitudes, widths : ndarray, shape (S,)
        Their peaks (concentration units) and standard deviations (domain units).
    array : ndarray, shape (nx, ny), optional
        The initial field itself (e.g. from :func:`load_initial_array`); copied.

    Returns
    -------
    ndarray, shape (nx, ny)
        The initial field.
    """
    if array is None:
        z = gaussian_sources(grid, positions, amplitudes, widths)
    else:
        z = np.array(array, dtype=np.float64, order="C")
    if boundary == "dirichlet":
        z[0, :] = z[-1, :] = 0.0
        z[:, 0] = z[:, -1] = 0.0
    return z


def truth_stepper_from(grid: Grid, diffusion: float, advection: FloatArray | tuple[float, float],
                       dt: float, boundary: str, scheme: str, positions: FloatArray,
                       emissions: FloatArray, widths: FloatArray) -> FieldStepper:
    """The stepper of a true field: diffusion, wind, walls and the sources' release.

    Parameters
    ----------
    grid : Grid
        The node grid.
    diffusion : float
        θ, domain units² per unit time.
    advection : array_like, shape (2,)
        Wind v, domain units per unit time.
    dt : float
        Step length, time units.
    boundary, scheme : str
        Walls and advection scheme (see :func:`~fieldseek.field.pde.make_stepper`).
    positions : ndarray, shape (S, 2)
        Source centres, domain units.
    emissions, widths : ndarray, shape (S,)
        Peak release rates (concentration per unit time; 0: none) and widths.

    Returns
    -------
    FieldStepper
        The stepper, with the release as its source term.

    Raises
    ------
    ValueError
        When no stable step exists for the scheme (from ``make_stepper``).
    """
    source = emission_field(grid, positions, emissions, widths) if len(emissions) else None
    return make_stepper(grid, diffusion, advection, dt, boundary, scheme, source)


def simulate(stepper: FieldStepper, z: FloatArray, steps: int,
             record_every: int | None = None) -> FloatArray:
    """Advance a field by ``steps`` steps, or keep snapshots on the way.

    Parameters
    ----------
    stepper : FieldStepper
        The field's stepper.
    z : ndarray, shape (nx, ny)
        The initial field; advanced in place.
    steps : int
        Steps of ``dt`` (>= 0).
    record_every : int, optional
        Return snapshots every ``record_every`` steps (and at the last) instead of the end.

    Returns
    -------
    ndarray, shape (nx, ny), or (T, nx, ny) with ``record_every``
        The field after ``steps`` steps, or the snapshots at 0, r, 2r, ... and ``steps``.
    """
    if steps < 0:
        raise ValueError(f"steps = {steps}: must be >= 0")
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
