"""The true field from plain parameters: its initial state, its stepper, whole simulations.

Nothing here knows a scenario: :mod:`fieldseek.truth` composes these functions from a
:class:`~fieldseek.scenario.Scenario` (and the scenario's validation calls them the same way),
so the dependencies run one way: ``field`` ← ``scenario`` ← ``truth`` ← ``experiment``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fieldseek.field.files import FieldFileError, read_frame
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.replay import ReplayStepper
from fieldseek.field.schedule import ScheduledStepper, SourceSchedule
from fieldseek.field.sources import emission_field, gaussian_sources
from fieldseek.field.variable import VariableStepper, WindTable, make_variable_stepper

__all__ = ["InitialFieldError", "TruthStepper", "initial_field_from", "load_initial_array",
           "simulate", "snapshot_steps", "truth_stepper_from"]

#: The one-frame reader's error, under the name callers of the initial field knew.
InitialFieldError = FieldFileError


def load_initial_array(path: Path, shape: tuple[int, int]) -> FloatArray:
    """Read an initial field from a ``.npy`` or ``.nc`` file and check it.

    Parameters
    ----------
    path : Path
        The file (see :func:`~fieldseek.field.files.read_frame`: one frame, no time
        dimension).
    shape : tuple of int
        The grid's ``(nx, ny)``.

    Returns
    -------
    ndarray, shape (nx, ny)
        The array, C-contiguous float64.

    Raises
    ------
    FieldFileError
        When the file is missing, unreadable, of another shape, has a time dimension, or
        holds NaN or inf.
    """
    return read_frame(path, shape)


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


#: What steps a true field: the PDE with constant or variable coefficients, with or without
#: a source schedule.
TruthStepper = FieldStepper | VariableStepper | ScheduledStepper


def truth_stepper_from(grid: Grid, diffusion: float | FloatArray,
                       advection: FloatArray | tuple[float, float] | WindTable,
                       dt: float, boundary: str, scheme: str, positions: FloatArray,
                       emissions: FloatArray, widths: FloatArray,
                       schedule: SourceSchedule | None = None) -> TruthStepper:
    """The stepper of a true field: diffusion, wind, walls and the sources' release.

    Parameters
    ----------
    grid : Grid
        The node grid.
    diffusion : float or ndarray, shape (nx, ny)
        θ, domain units² per unit time; an array for a θ(x, y).
    advection : array_like, shape (2,) or (2, nx, ny), or WindTable
        Wind v, domain units per unit time: constant, at each node, or changing in time.
    dt : float
        Step length, time units.
    boundary, scheme : str
        Walls and advection scheme (see :func:`~fieldseek.field.pde.make_stepper`); a θ or
        v that varies is stepped with ``"upwind"`` (:mod:`fieldseek.field.variable`), which
        ``scheme`` must then be, or ``"auto"``.
    positions : ndarray, shape (S, 2)
        Source centres, domain units.
    emissions, widths : ndarray, shape (S,)
        Peak release rates (concentration per unit time; 0: none) and widths.
    schedule : SourceSchedule, optional
        The sources' start and stop times, when any source starts late or stops.

    Returns
    -------
    FieldStepper, VariableStepper or ScheduledStepper
        The stepper, with the release as its source term (a schedule's stepper starts at
        time 0: build one per run).

    Raises
    ------
    ValueError
        When no stable step exists, or a varying θ / v is asked for with another scheme.
    """
    timed = schedule is not None and schedule.timed
    source = None if timed or not len(emissions) else emission_field(grid, positions,
                                                                      emissions, widths)
    wind = advection if isinstance(advection, WindTable) else np.asarray(advection,
                                                                         dtype=np.float64)
    theta = np.asarray(diffusion, dtype=np.float64)
    base: FieldStepper | VariableStepper
    if theta.ndim == 0 and not isinstance(wind, WindTable) and wind.shape == (2,):
        base = make_stepper(grid, float(theta), wind, dt, boundary, scheme, source)
    else:
        if scheme not in ("auto", "upwind"):
            raise ValueError(f"a θ or wind that varies is stepped with the upwind scheme; "
                             f"scheme {scheme!r} has no variable-coefficient form (use "
                             "'auto' or 'upwind')")
        theta_map = np.broadcast_to(theta, grid.shape)
        if not isinstance(wind, WindTable) and wind.shape == (2,):
            wind = np.broadcast_to(wind[:, None, None], (2, *grid.shape))
        base = make_variable_stepper(grid, theta_map, wind, dt, boundary, source)
    if not timed or schedule is None:
        return base
    return ScheduledStepper(base, schedule, grid, boundary == "dirichlet")


def simulate(stepper: TruthStepper | ReplayStepper, z: FloatArray, steps: int,
             record_every: int | None = None) -> FloatArray:
    """Advance a field by ``steps`` steps, or keep snapshots on the way.

    Parameters
    ----------
    stepper : FieldStepper, VariableStepper, ScheduledStepper or ReplayStepper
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
