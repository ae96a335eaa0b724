"""First-order robot dynamics ṙ_i = u_i (paper §II-B), integrated by explicit Euler.

Every robot's commanded velocity is limited to a maximum speed, the step is taken over one
sampling interval ``dt`` and the result is projected into Ω with :meth:`Grid.clip`, so no
robot ever leaves the domain whatever it is told to do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fieldseek.field.grid import Grid

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Speeds below this (domain units per unit time) are treated as zero when limiting.
SPEED_EPSILON = 1e-12


def limit_speed(velocities: FloatArray, max_speed: float) -> FloatArray:
    """Scale down every velocity whose norm exceeds ``max_speed``, keeping its direction.

    Parameters
    ----------
    velocities : ndarray, shape (N, 2)
        Velocities, domain units per unit time.
    max_speed : float
        Largest allowed speed, domain units per unit time (``inf`` disables the limit).

    Returns
    -------
    ndarray, shape (N, 2)
        The limited velocities (a new array).
    """
    u = np.array(velocities, dtype=np.float64, copy=True).reshape(-1, 2)
    speed = np.hypot(u[:, 0], u[:, 1])
    scale = np.ones_like(speed)
    fast = speed > max(max_speed, SPEED_EPSILON)
    scale[fast] = max_speed / speed[fast]
    u *= scale[:, None]
    return u


@dataclass(frozen=True)
class FirstOrderDynamics:
    """Single-integrator robots with a speed limit, kept inside Ω.

    Parameters
    ----------
    max_speed : float
        Largest speed of a robot, domain units per unit time.
    """

    max_speed: float

    def __post_init__(self) -> None:
        if not self.max_speed > 0.0:
            raise ValueError(f"max_speed must be positive, got {self.max_speed!r}")

    def step(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        dt: float,
        grid: Grid,
        active: BoolArray | None = None,
    ) -> FloatArray:
        """Advance the robots by one Euler step.

        Parameters
        ----------
        positions : ndarray, shape (N, 2)
            Current positions ``r_i``, domain units.
        velocities : ndarray, shape (N, 2)
            Commanded velocities ``u_i``, domain units per unit time.
        dt : float
            Time step, time units.
        grid : Grid
            The domain Ω the robots are clipped into.
        active : ndarray of bool, shape (N,), optional
            Robots that move; inactive (lost) robots keep their position. All by default.

        Returns
        -------
        ndarray, shape (N, 2)
            New positions ``clip(r_i + dt * limit(u_i))``, domain units (a new array).
        """
        return step_positions(positions, velocities, dt, grid, self.max_speed, active)


def step_positions(
    positions: FloatArray,
    velocities: FloatArray,
    dt: float,
    grid: Grid,
    max_speed: float = np.inf,
    active: BoolArray | None = None,
) -> FloatArray:
    """Euler step of ṙ = u with a speed limit, clipped into Ω (functional form).

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Current positions, domain units.
    velocities : ndarray, shape (N, 2)
        Commanded velocities, domain units per unit time.
    dt : float
        Time step, time units.
    grid : Grid
        The domain Ω.
    max_speed : float, optional
        Speed limit, domain units per unit time; unlimited by default.
    active : ndarray of bool, shape (N,), optional
        Robots that move; the others stay put.

    Returns
    -------
    ndarray, shape (N, 2)
        New positions, domain units.
    """
    u = limit_speed(velocities, max_speed)
    if active is not None:
        u[~np.asarray(active, dtype=bool)] = 0.0
    moved = np.asarray(positions, dtype=np.float64).reshape(-1, 2) + dt * u
    return grid.clip(moved)
