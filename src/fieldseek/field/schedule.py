"""Sources that appear and stop: the times each one is present, and the stepper that obeys them.

A source ``s`` of :mod:`fieldseek.field.sources` has an initial puff (amplitude A_s) and a
release (rate q_s). With a start time ``t0_s`` and a stop time ``t1_s`` (``inf``: never):

* its puff is added to the field at ``t0_s`` (at step 0 when ``t0_s = 0``, as before);
* it releases during ``t0_s <= t < t1_s``.

Time is resolved to the substep: a substep starting at time ``t`` carries the release of the
sources active at ``t``, and a puff whose start falls in a substep is added before it. The
release term is rebuilt only when the set of active sources changes (at most twice per
source in a run), so a step costs the same as without a schedule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.sources import gaussian_sources

__all__ = ["ScheduledStepper", "SourceSchedule"]

#: Times within this fraction of a substep of a start count as reached (rounding of k·h).
_TIME_SLACK = 1e-9


class SourceStepper(Protocol):
    """What :class:`ScheduledStepper` needs of the stepper it drives."""

    substeps: int
    dt: float

    def substep(self, z: FloatArray, out: FloatArray) -> FloatArray:
        """One substep from ``z`` into ``out``."""
        ...

    def set_release(self, rate: FloatArray | None) -> None:
        """Make ``rate`` (concentration per unit time, or None: none) the source term."""
        ...


@dataclass(frozen=True)
class SourceSchedule:
    """When each source is present (see the module docstring).

    Attributes
    ----------
    positions : ndarray, shape (S, 2)
        Source centres, domain units.
    amplitudes, rates, widths : ndarray, shape (S,)
        Puff peaks, release rates (per unit time) and widths.
    starts, stops : ndarray, shape (S,)
        Start and stop times, time units (``stops`` may be ``inf``).
    """

    positions: FloatArray
    amplitudes: FloatArray
    rates: FloatArray
    widths: FloatArray
    starts: FloatArray
    stops: FloatArray

    @property
    def timed(self) -> bool:
        """Whether any source starts after 0 or stops."""
        return bool(np.any(self.starts > 0.0) or np.any(np.isfinite(self.stops)))

    def emitting(self, t: float) -> np.ndarray:
        """Which sources release at time ``t``, boolean, shape (S,)."""
        return (self.rates > 0.0) & (self.starts <= t) & (t < self.stops)

    def release(self, grid: Grid, active: np.ndarray) -> FloatArray | None:
        """The release term of the ``active`` sources, shape (nx, ny), or None."""
        if not active.any():
            return None
        return gaussian_sources(grid, self.positions[active], self.rates[active],
                                self.widths[active])

    def puffs(self, grid: Grid, chosen: np.ndarray) -> FloatArray:
        """The puffs of the ``chosen`` sources, shape (nx, ny)."""
        return gaussian_sources(grid, self.positions[chosen], self.amplitudes[chosen],
                                self.widths[chosen])


@dataclass
class ScheduledStepper:
    """A stepper whose sources appear and stop on a schedule; it keeps the run's clock.

    It has the interface the runner uses (``advance``, ``advance_into``, ``substeps``,
    ``dt``, ``scheme``, ``stability_limit``) and starts at time 0; build a new one per run.

    Attributes
    ----------
    base : SourceStepper
        The stepper of the PDE (constant or variable coefficients).
    schedule : SourceSchedule
        The sources' times.
    grid : Grid
        The node grid.
    dirichlet : bool
        Zero the perimeter after adding a puff (z = 0 on the walls).
    """

    base: SourceStepper
    schedule: SourceSchedule
    grid: Grid
    dirichlet: bool
    substep_index: int = 0
    _active: np.ndarray = field(init=False, repr=False)
    _pending: np.ndarray = field(init=False, repr=False)
    _scratch: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = self.schedule
        self._active = np.zeros(len(s.rates), dtype=bool)
        self._pending = (s.starts > 0.0) & (s.amplitudes > 0.0)  # puffs not yet added
        self._scratch = np.zeros(self.grid.shape)
        self._update(0.0)

    @property
    def substeps(self) -> int:
        """Substeps per step (the base stepper's)."""
        return self.base.substeps

    @property
    def dt(self) -> float:
        """Step length, time units."""
        return self.base.dt

    @property
    def scheme(self) -> str:
        """The base stepper's resolved scheme."""
        return str(getattr(self.base, "scheme", "upwind"))

    @property
    def stability_limit(self) -> float:
        """Largest stable substep of the base stepper, time units."""
        return float(getattr(self.base, "stability_limit", float("inf")))

    @property
    def time(self) -> float:
        """The clock: time the next substep starts at, time units."""
        return self.substep_index * self.base.dt / self.base.substeps

    def _update(self, t: float) -> None:
        now = self.schedule.emitting(t + _TIME_SLACK * self.base.dt / self.base.substeps)
        if not np.array_equal(now, self._active):
            self._active = now
            self.base.set_release(self.schedule.release(self.grid, now))

    def _add_puffs(self, z: FloatArray, t: float) -> None:
        h = self.base.dt / self.base.substeps
        due = self._pending & (self.schedule.starts <= t + _TIME_SLACK * h)
        if due.any():
            z += self.schedule.puffs(self.grid, due)
            self._pending &= ~due
            if self.dirichlet:
                z[0, :] = z[-1, :] = 0.0
                z[:, 0] = z[:, -1] = 0.0

    def _one(self, a: FloatArray, b: FloatArray) -> None:
        t = self.time
        self._add_puffs(a, t)
        self._update(t)
        self.base.substep(a, b)
        self.substep_index += 1

    def advance(self, z: FloatArray, steps: int = 1) -> FloatArray:
        """Advance ``z`` in place by ``steps`` steps of ``dt`` (see ``FieldStepper.advance``)."""
        a, b = z, self._scratch
        for _ in range(steps * self.base.substeps):
            self._one(a, b)
            a, b = b, a
        if a is not z:
            np.copyto(z, a)
        return z

    def advance_into(self, z: FloatArray, spare: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One step of ``dt``, ping-ponging with ``spare`` (see ``FieldStepper.advance_into``)."""
        a, b = z, spare
        for _ in range(self.base.substeps):
            self._one(a, b)
            a, b = b, a
        return a, b


def stop_times(stops: FloatArray) -> FloatArray:
    """``field.sources[].stop`` values (0: never) as times (``inf``: never)."""
    s = np.asarray(stops, dtype=np.float64)
    return np.where(s > 0.0, s, math.inf)
