"""A truth replayed from a file: a trajectory read on its own grid, stepped by interpolation.

The file's frames (:class:`~fieldseek.field.files.Trajectory`) are mapped onto the scenario's
grid bilinearly in space (the file's grid must cover the domain) and linearly in time
between frames (its times must cover the run). :class:`ReplayStepper` has the interface of
the simulator's steppers, so a run replays a file exactly where it would step a PDE.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fieldseek.errors import EpisodeError
from fieldseek.field.files import Trajectory
from fieldseek.field.grid import FloatArray, Grid

__all__ = ["ReplayStepper", "coverage_problem", "make_replay"]

#: Coordinates within this fraction of the file's spacing of its grid count as covered.
_COVER_SLACK = 1e-6


def _axis_weights(nodes: FloatArray, axis: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """For each target node: the file's node below it and the weight of the one above."""
    lo = np.clip(np.searchsorted(axis, nodes, side="right") - 1, 0, axis.size - 2)
    w = np.clip((nodes - axis[lo]) / (axis[lo + 1] - axis[lo]), 0.0, 1.0)
    return lo, w


def coverage_problem(trajectory: Trajectory, grid: Grid, end_time: float) -> str | None:
    """Why a trajectory cannot be the truth of a run, or None when it can.

    Parameters
    ----------
    trajectory : Trajectory
        The file's field.
    grid : Grid
        The scenario's grid.
    end_time : float
        The run's last time, ``run.steps · field.dt``.

    Returns
    -------
    str or None
        What does not cover: the grid (with both extents) or the times.
    """
    x, y = grid.coordinates()
    t = trajectory
    for name, nodes, axis in (("x", x, t.x), ("y", y, t.y)):
        slack = _COVER_SLACK * float(np.min(np.diff(axis)))
        if axis[0] > nodes[0] + slack or axis[-1] < nodes[-1] - slack:
            return (f"its grid does not cover the domain ({name} in [{axis[0]:g}, "
                    f"{axis[-1]:g}], the domain's {name} in [{nodes[0]:g}, {nodes[-1]:g}])")
    span = _COVER_SLACK * float(np.min(np.diff(t.times)))
    if t.times[0] > span or t.times[-1] < end_time - span:
        return (f"its times [{t.times[0]:g}, {t.times[-1]:g}] do not cover the run "
                f"[0, {end_time:g}] (run.steps x field.dt)")
    return None


@dataclass
class ReplayStepper:
    """The truth at each step, interpolated from a trajectory; it keeps the run's clock.

    Attributes
    ----------
    grid : Grid
        The scenario's grid.
    trajectory : Trajectory
        The file's field.
    dt : float
        Step length, time units.
    step : int
        Steps taken (the clock).
    """

    grid: Grid
    trajectory: Trajectory
    dt: float
    step: int = 0
    substeps: int = 1
    stability_limit: float = math.inf
    scheme: str = "replay"
    _ix: tuple[np.ndarray, FloatArray] = field(init=False, repr=False)
    _iy: tuple[np.ndarray, FloatArray] = field(init=False, repr=False)
    _frames: dict[int, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        x, y = self.grid.coordinates()
        self._ix = _axis_weights(x, self.trajectory.x)
        self._iy = _axis_weights(y, self.trajectory.y)
        self._frames = {}

    def _frame(self, n: int) -> FloatArray:
        """Frame ``n`` on the scenario's grid (the last two are kept)."""
        if n not in self._frames:
            f = self.trajectory.frames[n]
            (i, wx), (j, wy) = self._ix, self._iy
            a = f[i][:, j] * (1.0 - wy) + f[i][:, j + 1] * wy
            b = f[i + 1][:, j] * (1.0 - wy) + f[i + 1][:, j + 1] * wy
            if len(self._frames) >= 2:
                self._frames.pop(min(self._frames))
            self._frames[n] = a * (1.0 - wx)[:, None] + b * wx[:, None]
        return self._frames[n]

    def field_at(self, t: float, out: FloatArray) -> FloatArray:
        """The truth at time ``t`` into ``out`` (shape (nx, ny)); linear between frames.

        Parameters
        ----------
        t : float
            Time, within the file's times.
        out : ndarray, shape (nx, ny)
            Written in place.

        Returns
        -------
        ndarray
            ``out``.

        Raises
        ------
        EpisodeError
            When ``t`` is outside the file's times (a run longer than ``run.steps``).
        """
        times = self.trajectory.times
        slack = _COVER_SLACK * float(np.min(np.diff(times)))
        if t < times[0] - slack or t > times[-1] + slack:
            raise EpisodeError(f"the truth file's times end at {times[-1]:g}; the run reached "
                               f"time {t:g} (field.truth covers run.steps x field.dt)")
        n = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2))
        w = float(np.clip((t - times[n]) / (times[n + 1] - times[n]), 0.0, 1.0))
        np.multiply(self._frame(n), 1.0 - w, out=out)
        out += w * self._frame(n + 1)
        return out

    def initial(self) -> FloatArray:
        """The truth at time 0, a new array of shape (nx, ny)."""
        return self.field_at(0.0, np.empty(self.grid.shape))

    def advance(self, z: FloatArray, steps: int = 1) -> FloatArray:
        """Move the clock on by ``steps`` and write the truth then into ``z``; returns ``z``."""
        self.step += steps
        return self.field_at(self.step * self.dt, z)

    def advance_into(self, z: FloatArray, spare: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One step: the truth into ``spare``; returns (``spare``, ``z``)."""
        self.step += 1
        return self.field_at(self.step * self.dt, spare), z


def make_replay(trajectory: Trajectory, grid: Grid, dt: float, end_time: float) -> ReplayStepper:
    """A replay of ``trajectory`` on ``grid``, checked to cover the run.

    Parameters
    ----------
    trajectory : Trajectory
        The file's field.
    grid : Grid
        The scenario's grid.
    dt : float
        Step length, time units.
    end_time : float
        The run's last time.

    Returns
    -------
    ReplayStepper
        At time 0.

    Raises
    ------
    ValueError
        Saying what does not cover (see :func:`coverage_problem`).
    """
    problem = coverage_problem(trajectory, grid, end_time)
    if problem is not None:
        raise ValueError(problem)
    return ReplayStepper(grid, trajectory, float(dt))
