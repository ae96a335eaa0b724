"""First-order robot dynamics ṙ_i = u_i (paper §II-B), integrated by explicit Euler.

Every robot's commanded velocity is limited to a maximum speed, the step is taken over one
sampling interval ``dt`` and the result is projected into Ω with :meth:`Grid.clip`, so no
robot ever leaves the domain whatever it is told to do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from fieldseek.field.grid import Grid

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Speeds below this (domain units per unit time) are treated as zero when limiting.
SPEED_EPSILON = 1e-12


@numba.njit(cache=True)
def limit_speed_kernel(u: FloatArray, max_speed: float, out: FloatArray) -> None:
    """Compiled core of :func:`limit_speed`.

    Parameters
    ----------
    u : ndarray, shape (N, 2)
        Velocities, domain units per unit time.
    max_speed : float
        Largest allowed speed, domain units per unit time.
    out : ndarray, shape (N, 2)
        Receives the limited velocities (may not alias ``u``).
    """
    limit = max(max_speed, SPEED_EPSILON)
    for i in range(u.shape[0]):
        speed = np.hypot(u[i, 0], u[i, 1])
        scale = max_speed / speed if speed > limit else 1.0
        out[i, 0] = u[i, 0] * scale
        out[i, 1] = u[i, 1] * scale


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
    u = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 2)
    out = np.empty_like(u)
    limit_speed_kernel(u, float(max_speed), out)
    return out


@numba.njit(cache=True)
def euler_kernel(pos: FloatArray, u: FloatArray, dt: float, max_speed: float,
                 active: BoolArray, lx: float, ly: float, out: FloatArray) -> None:
    """Compiled core of :func:`step_positions`: speed-limited Euler step, clipped into Ω.

    Parameters
    ----------
    pos : ndarray, shape (N, 2)
        Positions, domain units.
    u : ndarray, shape (N, 2)
        Velocity commands, domain units per time.
    dt : float
        Time step.
    max_speed : float
        Speed limit, domain units per time.
    active : ndarray of bool, shape (N,)
        Robots that move (the others stay put).
    lx, ly : float
        Extent of Ω, domain units.
    out : ndarray, shape (N, 2)
        Receives the new positions (may alias neither ``pos`` nor ``u``).
    """
    limit_speed_kernel(u, max_speed, out)
    for i in range(pos.shape[0]):
        if not active[i]:
            out[i, 0] = pos[i, 0]
            out[i, 1] = pos[i, 1]
            continue
        out[i, 0] = min(max(pos[i, 0] + dt * out[i, 0], 0.0), lx)
        out[i, 1] = min(max(pos[i, 1] + dt * out[i, 1], 0.0), ly)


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
    pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    u = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 2)
    moving = (np.ones(len(pos), dtype=np.bool_) if active is None
              else np.ascontiguousarray(active, dtype=np.bool_))
    out = np.empty_like(pos)
    lx, ly = grid.extent
    euler_kernel(pos, u, float(dt), float(max_speed), moving, lx, ly, out)
    return out
