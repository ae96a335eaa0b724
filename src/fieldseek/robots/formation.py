"""Symmetric formation geometry and the formation controller (Zhang & Leonard, TAC 2010).

Geometry: ``N >= 3`` robots sit on a regular polygon of radius ``R`` about the formation
centre, ``q_k = R [cos(φ + 2πk/N), sin(φ + 2πk/N)]``. With ``N = 4`` and ``φ = 0`` this is
the symmetric cross (diamond) of the paper's Fig. 2: robots at ``±R`` along x and ``±R``
along y. The offsets sum to zero, so the centre ``r_c = mean(r_i)`` (paper §II-B) is the
polygon's centre whenever the shape is exact.

Control: each robot is driven to its slot with a proportional gain on top of the commanded
centre velocity,

    u_i = v_c + K (r_ref + q_i − r_i),

then speed-limited. With ``r_ref = r_c`` the corrections sum to zero, so the centre moves
exactly with ``v_c`` while the shape error ``e_i = r_i − r_c − q_i`` obeys
``e_{k+1} = (1 − K dt) e_k``: the centre and shape dynamics decouple, as with the Jacobi
coordinates of Zhang & Leonard, and the shape converges geometrically for
``0 < K dt < 2`` whatever the centre does. Saturation (speed limit, clipping into Ω) can
only slow that convergence; the shape error stays bounded by its initial value plus the
distance lost to saturation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from fieldseek.robots.dynamics import limit_speed_kernel

FloatArray = NDArray[np.float64]

#: Smallest team a symmetric formation (and the cooperative Kalman filter) supports.
MIN_ROBOTS = 3


def formation_offsets(count: int, radius: float, rotation: float = 0.0) -> FloatArray:
    """Slots of a regular-polygon formation relative to its centre.

    Parameters
    ----------
    count : int
        Number of robots N (at least 3).
    radius : float
        Formation radius R, domain units.
    rotation : float, optional
        Angle φ of the first slot from the +x axis, radians.

    Returns
    -------
    ndarray, shape (N, 2)
        Offsets ``q_k``, domain units; they sum to zero. For N = 4 and φ = 0:
        ``[[R, 0], [0, R], [-R, 0], [0, -R]]``.
    """
    if count < MIN_ROBOTS:
        raise ValueError(f"a formation needs at least {MIN_ROBOTS} robots, got {count}")
    if not radius > 0.0:
        raise ValueError(f"formation radius must be positive, got {radius!r}")
    angle = rotation + 2.0 * np.pi * np.arange(count) / count
    q = radius * np.column_stack([np.cos(angle), np.sin(angle)])
    q[np.abs(q) < 1e-12 * radius] = 0.0  # exact zeros for the cross
    return q


def reform_offsets(positions: FloatArray, radius: float) -> FloatArray:
    """Re-spread the remaining robots on a symmetric polygon, moving them as little as possible.

    Used after a robot loss: the ``M = N − 1`` survivors get the slots of a regular
    ``M``-gon, assigned in their angular order about their centre and rotated to minimise
    the total squared distance to their current offsets.

    Parameters
    ----------
    positions : ndarray, shape (M, 2)
        Positions of the remaining robots, domain units (M at least 3).
    radius : float
        Formation radius R, domain units.

    Returns
    -------
    ndarray, shape (M, 2)
        Offset of each remaining robot's new slot, in the order of ``positions``.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    count = p.shape[0]
    rel = p - p.mean(axis=0)
    order = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable")
    base = 2.0 * np.pi * np.arange(count) / count
    rel_c = rel[order, 0] + 1j * rel[order, 1]
    # argmin_φ Σ |R e^{i(φ+β_k)} − d_k|²  =  arg Σ d_k e^{−iβ_k}
    rotation = float(np.angle(np.sum(rel_c * np.exp(-1j * base))))
    slots = formation_offsets(count, radius, rotation)
    offsets = np.empty_like(slots)
    offsets[order] = slots
    return offsets


def formation_centre(positions: FloatArray) -> FloatArray:
    """Formation centre ``r_c = (1/N) Σ r_i`` (paper §II-B).

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.

    Returns
    -------
    ndarray, shape (2,)
        The centre, domain units.
    """
    return np.asarray(positions, dtype=np.float64).reshape(-1, 2).mean(axis=0)


def shape_error(positions: FloatArray, offsets: FloatArray) -> float:
    """Largest distance of a robot from its slot about the current centre.

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    offsets : ndarray, shape (N, 2)
        Their slots ``q_i``, domain units.

    Returns
    -------
    float
        ``max_i |r_i − r_c − q_i|``, domain units.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    e = p - p.mean(axis=0) - offsets
    return float(np.max(np.hypot(e[:, 0], e[:, 1])))


@numba.njit(cache=True)
def control_kernel(p: FloatArray, offsets: FloatArray, v_c: FloatArray, ref: FloatArray,
                   gain: float, max_speed: float, out: FloatArray) -> None:
    """Compiled core of :meth:`FormationController.control`.

    Parameters
    ----------
    p : ndarray, shape (N, 2)
        Robot positions, domain units.
    offsets : ndarray, shape (N, 2)
        Their slots about the reference centre, domain units.
    v_c : ndarray, shape (2,)
        Centre velocity, domain units per time.
    ref : ndarray, shape (2,)
        Reference centre r_ref; NaN means the mean of ``p``.
    gain : float
        Formation gain K, 1 / time.
    max_speed : float
        Speed limit, domain units per time.
    out : ndarray, shape (N, 2)
        Receives the velocity commands.
    """
    # u_i = limit(v_c + K (r_ref + q_i − r_i)); r_ref = mean position when ref is NaN.
    rx, ry = ref[0], ref[1]
    if np.isnan(rx):
        rx, ry = p[:, 0].sum() / p.shape[0], p[:, 1].sum() / p.shape[0]
    u = np.empty_like(p)
    for i in range(p.shape[0]):
        u[i, 0] = v_c[0] + gain * (rx + offsets[i, 0] - p[i, 0])
        u[i, 1] = v_c[1] + gain * (ry + offsets[i, 1] - p[i, 1])
    limit_speed_kernel(u, max_speed, out)


@dataclass(frozen=True)
class FormationController:
    """Proportional formation controller with a per-robot speed limit.

    Parameters
    ----------
    gain : float
        Proportional gain K on the slot error, 1 / time units. The Euler-discretised shape
        error contracts by ``|1 − K dt|`` per step: stable for ``0 < K dt < 2``.
    max_speed : float
        Largest robot speed, domain units per unit time. It must exceed the commanded
        centre speed, or the shape cannot be corrected while the centre moves.
    """

    gain: float
    max_speed: float

    def __post_init__(self) -> None:
        if not self.gain > 0.0:
            raise ValueError(f"formation gain must be positive, got {self.gain!r}")
        if not self.max_speed > 0.0:
            raise ValueError(f"max_speed must be positive, got {self.max_speed!r}")

    def control(
        self,
        positions: FloatArray,
        offsets: FloatArray,
        centre_velocity: FloatArray,
        slots_centre: FloatArray | None = None,
    ) -> FloatArray:
        """Velocity command of every robot.

        Parameters
        ----------
        positions : ndarray, shape (N, 2)
            Robot positions ``r_i``, domain units.
        offsets : ndarray, shape (N, 2)
            Their slots ``q_i`` relative to the centre, domain units.
        centre_velocity : ndarray, shape (2,)
            Commanded centre velocity ``v_c``, domain units per unit time.
        slots_centre : ndarray, shape (2,), optional
            Reference centre ``r_ref`` of the slots, domain units. Defaults to the current
            centre ``r_c``, which decouples shape and centre motion exactly.

        Returns
        -------
        ndarray, shape (N, 2)
            ``u_i = limit(v_c + K (r_ref + q_i − r_i))``, domain units per unit time.
        """
        p = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
        ref = (np.full(2, np.nan) if slots_centre is None
               else np.asarray(slots_centre, dtype=np.float64).reshape(2))
        out = np.empty_like(p)
        control_kernel(p, np.ascontiguousarray(offsets, dtype=np.float64),
                       np.asarray(centre_velocity, dtype=np.float64).reshape(2), ref,
                       float(self.gain), float(self.max_speed), out)
        return out
