"""Where a source not yet found may still be: the detection cover of the formation's path.

A plume is noticed long before Γ reaches it: its tail stands above the readings' noise some
tens of units from its centre, and the ``plume`` mapper adds a source as soon as one reading
does. So for *finding* plumes the sweep width is the detection range R, not Γ's width. This
module keeps, on a coarse planning grid of cell ``R / CELLS_PER_RADIUS``, the probability
``c(x)`` that a source at x would have been detected by a reading taken so far,

    P_d(ρ) = exp(−(ρ / R)⁴),        c(x) = max_k P_d(|x − r_k|),

(ρ the distance from the reading at r_k; the fourth power keeps P_d near 1 inside ~0.7 R and
lets it fall off over ~0.5 R). The maximum, not a product over readings: a plume missed at
one distance is missed again by the next reading one step further on at the same distance
(the readings are not independent draws), so overlap must not count twice. ``1 − c`` is the
undepleted prior of a source not yet found (uniform a priori); a leg's *discovery gain* is
the prior mass its readings would newly rule in or out, ``Σ_x max(P_d(dist(x, leg)) − c(x),
0) h²``.

In a wind an initial plume drifts with v, so the cover is kept in the frame that moves with
it (coordinates ``x − v t``): a reading at r at time t rules out the plume-frame point
``r − v t``. The planning grid is fixed in domain units, so its size follows Ω's area, not
the node count.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fieldseek.field.grid import FloatArray

__all__ = ["CELLS_PER_RADIUS", "cover_shape", "detection_probability", "initial_cover",
           "leg_gains", "mark_cover", "two_leg_gains"]

CELLS_PER_RADIUS = 4.0
"""Planning cells per detection radius R: a disc of radius R then spans ~50 cells, which
resolves the sweep's edges, while a 100 × 100 domain with R = 20 has only 21 × 21 cells."""

REACH = 1.7
"""Beyond this many R, P_d = exp(−1.7⁴) < 3e-4: a reading's cover is not updated there."""


def detection_probability(rho: FloatArray, radius: float) -> FloatArray:
    """P_d of a source at distance ``rho`` from a reading.

    Parameters
    ----------
    rho : ndarray
        Distances, domain units.
    radius : float
        Detection radius R (P_d = 1/e there), domain units.

    Returns
    -------
    ndarray
        Same shape as ``rho``, values in (0, 1].
    """
    return np.asarray(np.exp(-((np.asarray(rho, dtype=np.float64) / radius) ** 4)))


def cover_shape(extent: tuple[float, float], radius: float) -> tuple[tuple[int, int], float]:
    """Shape of the planning grid over Ω and its cell size.

    Parameters
    ----------
    extent : tuple of float
        ``(Lx, Ly)`` of Ω, domain units.
    radius : float
        Detection radius R, domain units.

    Returns
    -------
    shape : tuple of int
        ``(mx, my)`` cells; cell (a, b) is centred at ``((a + ½) h, (b + ½) h)``.
    cell : float
        Cell size h, domain units.
    """
    cell = radius / CELLS_PER_RADIUS
    return (max(math.ceil(extent[0] / cell), 1), max(math.ceil(extent[1] / cell), 1)), cell


@numba.njit(cache=True)
def _p_d(rho2: float, r2: float) -> float:
    q = rho2 / r2
    return math.exp(-q * q)


@numba.njit(cache=True)
def mark_cover(cover: FloatArray, cell: float, x: float, y: float, radius: float) -> None:
    """Raise the cover to a reading's P_d, in place: ``c = max(c, P_d(|cell − (x, y)|))``.

    Parameters
    ----------
    cover : ndarray, shape (mx, my)
        Detection cover c on the planning grid, in [0, 1].
    cell : float
        Cell size h, domain units.
    x, y : float
        Where the reading was taken (in the plume frame in a wind), domain units.
    radius : float
        Detection radius R, domain units.
    """
    mx, my = cover.shape
    reach = REACH * radius
    r2 = radius * radius
    a0 = max(int(math.floor((x - reach) / cell)), 0)
    a1 = min(int(math.ceil((x + reach) / cell)), mx - 1)
    b0 = max(int(math.floor((y - reach) / cell)), 0)
    b1 = min(int(math.ceil((y + reach) / cell)), my - 1)
    for a in range(a0, a1 + 1):
        dx = (a + 0.5) * cell - x
        for b in range(b0, b1 + 1):
            dy = (b + 0.5) * cell - y
            p = _p_d(dx * dx + dy * dy, r2)
            if p > cover[a, b]:
                cover[a, b] = p


@numba.njit(cache=True)
def _segment_pass(cover: FloatArray, cell: float, x0: float, y0: float, x1: float, y1: float,
                  radius: float, write: bool) -> float:
    """Gain of the leg (x0, y0) → (x1, y1) on ``cover``; with ``write``, also mark it there."""
    mx, my = cover.shape
    reach = REACH * radius
    reach2 = reach * reach
    r2 = radius * radius
    ux, uy = x1 - x0, y1 - y0
    length2 = ux * ux + uy * uy
    a0 = max(int(math.floor((min(x0, x1) - reach) / cell)), 0)
    a1 = min(int(math.ceil((max(x0, x1) + reach) / cell)), mx - 1)
    b0 = max(int(math.floor((min(y0, y1) - reach) / cell)), 0)
    b1 = min(int(math.ceil((max(y0, y1) + reach) / cell)), my - 1)
    total = 0.0
    for a in range(a0, a1 + 1):
        px = (a + 0.5) * cell - x0
        for b in range(b0, b1 + 1):
            c = cover[a, b]
            if c >= 1.0:
                continue
            py = (b + 0.5) * cell - y0
            t = 0.0 if length2 == 0.0 else min(max((px * ux + py * uy) / length2, 0.0), 1.0)
            dx, dy = px - t * ux, py - t * uy
            d2 = dx * dx + dy * dy
            if d2 > reach2:
                continue
            p = _p_d(d2, r2)
            if p > c:
                total += p - c
                if write:
                    cover[a, b] = p
    return total * cell * cell


@numba.njit(cache=True)
def _leg_gains_kernel(cover: FloatArray, cell: float, x0: float, y0: float, ends: FloatArray,
                      radius: float, out: FloatArray) -> None:
    for k in range(ends.shape[0]):
        out[k] = _segment_pass(cover, cell, x0, y0, ends[k, 0], ends[k, 1], radius, False)


def leg_gains(cover: FloatArray, cell: float, start: FloatArray, ends: FloatArray,
              radius: float) -> FloatArray:
    """Discovery gain of each straight leg: the prior area its readings would newly cover.

    Parameters
    ----------
    cover : ndarray, shape (mx, my)
        Detection cover c on the planning grid.
    cell : float
        Cell size h, domain units.
    start : ndarray, shape (2,)
        Start of every leg (plume frame in a wind), domain units.
    ends : ndarray, shape (C, 2)
        Leg ends (same frame), domain units.
    radius : float
        Detection radius R, domain units.

    Returns
    -------
    ndarray, shape (C,)
        ``Σ_x max(P_d(dist(x, leg)) − c(x), 0) h²``, domain units² (≥ 0).
    """
    e = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 2)
    out = np.empty(e.shape[0])
    _leg_gains_kernel(cover, float(cell), float(start[0]), float(start[1]), e, float(radius),
                      out)
    return out


def initial_cover(extent: tuple[float, float], radius: float, wall: float) -> FloatArray:
    """The cover before any reading: the prior taken off near the walls.

    Parameters
    ----------
    extent : tuple of float
        ``(Lx, Ly)`` of Ω, domain units.
    radius : float
        Detection radius R, domain units.
    wall : float
        Taper width, in R: the prior density grows linearly from 0 on Ω's edge to full at
        ``wall · R`` inside (0: uniform).

    Returns
    -------
    ndarray, shape (mx, my)
        ``1 − min(1, distance to the edge / (wall R))``.
    """
    shape, cell = cover_shape(extent, radius)
    x = (np.arange(shape[0]) + 0.5) * cell
    y = (np.arange(shape[1]) + 0.5) * cell
    dx = np.minimum(x, extent[0] - x)[:, None]
    dy = np.minimum(y, extent[1] - y)[None, :]
    edge = np.maximum(np.minimum(dx, dy), 0.0)
    if wall <= 0.0:
        return np.zeros(shape)
    return np.asarray(1.0 - np.minimum(edge / (wall * radius), 1.0))


@numba.njit(cache=True)
def _two_leg_kernel(cover: FloatArray, cell: float, x0: float, y0: float, ends: FloatArray,
                    turns: FloatArray, xlo: float, xhi: float, ylo: float, yhi: float,
                    radius: float,
                    step_length: float, scratch: FloatArray, out: FloatArray) -> None:
    mx, my = cover.shape
    reach = REACH * radius
    for k in range(ends.shape[0]):
        x1, y1 = ends[k, 0], ends[k, 1]
        g1 = _segment_pass(scratch, cell, x0, y0, x1, y1, radius, True)
        t1 = max(math.hypot(x1 - x0, y1 - y0) / step_length, 1.0)
        best = g1 / t1
        for m in range(turns.shape[0]):
            x2, y2 = x1 + turns[m, 0], y1 + turns[m, 1]
            if not (xlo <= x2 <= xhi and ylo <= y2 <= yhi):
                continue
            g2 = _segment_pass(scratch, cell, x1, y1, x2, y2, radius, False)
            t2 = max(math.hypot(turns[m, 0], turns[m, 1]) / step_length, 1.0)
            best = max(best, (g1 + g2) / (t1 + t2))
        out[k] = best
        # restore the leg's box from the cover
        a0 = max(int(math.floor((min(x0, x1) - reach) / cell)), 0)
        a1 = min(int(math.ceil((max(x0, x1) + reach) / cell)), mx - 1)
        b0 = max(int(math.floor((min(y0, y1) - reach) / cell)), 0)
        b1 = min(int(math.ceil((max(y0, y1) + reach) / cell)), my - 1)
        for a in range(a0, a1 + 1):
            for b in range(b0, b1 + 1):
                scratch[a, b] = cover[a, b]


def two_leg_gains(cover: FloatArray, cell: float, start: FloatArray, ends: FloatArray,
                  turns: FloatArray, box: tuple[float, float, float, float], radius: float,
                  step_length: float) -> FloatArray:
    """Best discovery rate of each leg followed by one more (or by none).

    For each first leg start → end, the cover is raised along it and each second leg
    end → end + turn (inside the box) is scored on the raised cover; the result is the best
    of ``G₁ / t₁`` and ``(G₁ + G₂) / (t₁ + t₂)`` over the turns: a leg is worth what it
    sweeps and what it leads to, per step.

    Parameters
    ----------
    cover : ndarray, shape (mx, my)
        Detection cover c on the planning grid (not modified).
    cell : float
        Cell size h, domain units.
    start : ndarray, shape (2,)
        Start of every first leg, domain units (plume frame in a wind).
    ends : ndarray, shape (C, 2)
        First legs' ends, same frame.
    turns : ndarray, shape (T, 2)
        Second legs as offsets from a first leg's end, domain units.
    box : tuple of float
        ``(x_lo, x_hi, y_lo, y_hi)``: where a second leg may end (same frame).
    radius : float
        Detection radius R, domain units.
    step_length : float
        Distance per step, domain units.

    Returns
    -------
    ndarray, shape (C,)
        Domain units² per step.
    """
    e = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 2)
    out = np.empty(e.shape[0])
    _two_leg_kernel(cover, float(cell), float(start[0]), float(start[1]), e,
                    np.ascontiguousarray(turns, dtype=np.float64).reshape(-1, 2),
                    float(box[0]), float(box[1]), float(box[2]), float(box[3]), float(radius),
                    float(step_length), cover.copy(), out)
    return out
