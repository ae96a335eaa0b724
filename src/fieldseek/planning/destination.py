"""Destination selection for further exploration: Algorithm 1 of the paper.

From the centre r_c, K candidates are placed at distance d (evenly spaced angles); those
outside Ω shrunk by the margin or on a visited node are dropped. Each remaining candidate c_i
is weighted by Eq. (6),

    w_i = similarity(r_c - C_u, c_i - C_u) * ||c_i - r_{v,i}||,

with the cosine similarity (7), C_u the centroid of the unvisited nodes and r_{v,i} the first
visited point on the segment from c_i toward r_c (found by an Amanatides–Woo grid traversal
that touches only the cells on the segment). The draw uses Pr = softmax(w / T) of Eq. (8),
computed stably (max subtracted), with the injected generator.

Away from a declared source (the paper is silent: its formation would climb back). When a
planner leaves because the gradient aims at a source it has declared, ``away`` drops the
candidates within 90° of that gradient before the weights, so that the jump does not land
back on the slope just ruled out; the whole ring is used when none is left. Without it,
C_u stays near the middle of Ω while coverage is small, the similarity keeps drawing the
formation across the middle, and on ``advection`` ``proposed`` missed a plume drifting to a
corner in 6 of 40 seeds (issue 23). The alternative tried, walking down the declared slope
to its watershed before jumping, found fewer (31 of 40): the walk costs steps and leads away
from the declared source, not toward the next.

Fallbacks the paper does not state: with no candidate left, d grows by ``growth`` up to the
diagonal of Ω; after that the destination is the nearest unvisited node of the shrunk domain
(an expanding ring search around r_c); with no unvisited node there, the selection reports
``exhausted``.

A point is *visited* when its nearest node is (nodes own the square cells around them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from fieldseek.checks import boolean, choice, integer, real
from fieldseek.field.grid import BoolArray, FloatArray
from fieldseek.options import check_fields, option
from fieldseek.planning.visited import VisitedMap

__all__ = [
    "DestinationChoice",
    "DestinationParams",
    "candidate_ring",
    "cosine_similarity",
    "first_visited_along",
    "nearest_unvisited",
    "select_destination",
    "softmax",
]

Similarity = Literal["printed", "centre"]
Fallback = Literal["none", "grown", "nearest", "exhausted"]

_NOT_FOUND = -1.0
"""Ray parameter reported when a segment crosses no visited cell."""


#: Most Algorithm 1 candidates (their cost per step is in Python).
MAX_CANDIDATES = 10_000


@dataclass(frozen=True)
class DestinationParams:
    """Hyperparameters of Algorithm 1.

    Parameters
    ----------
    distance : float
        Candidate distance d from the centre, domain units (> 0).
    candidates : int
        Number K of candidates, evenly spaced in angle from angle 0 (>= 1).
    temperature : float
        Softmax temperature T of Eq. (8), in the units of the weights (domain units);
        1.0 is the paper (> 0).
    similarity : {"printed", "centre"}
        ``"printed"``: Eq. (6) as printed, the angle between r_c − C_u and c_i − C_u (seen
        from C_u). ``"centre"`` (default): the angle between C_u − r_c and c_i − r_c (seen
        from r_c). Once C_u is nearer than d, the printed form favours candidates on the
        far side of r_c *away* from C_u (c_i − C_u then points opposite to r_c − C_u for the
        candidates beyond C_u), so it is kept for reproduction only.
    growth : float
        Factor by which d grows while no candidate is left (> 1).
    away : bool
        After a leg ended at a declared source, draw only among the candidates not toward
        it (True; False: the whole ring, as before issue 23). See the module docstring.
    """

    distance: float = option(30.0, real(0.0, strict=True), "d of Algorithm 1, length",
                             key="destination_distance")
    candidates: int = option(36, integer(1, MAX_CANDIDATES), "K, candidates on the circle")
    temperature: float = option(1.0, real(0.0, strict=True),
                                "T of Eq. (8), length (1 is the paper)")
    similarity: Similarity = option("centre", choice("centre", "printed"),
                                    "angle at r_c, or Eq. (6) as printed (at C_u)")
    growth: float = option(1.5, real(1.0, strict=True),
                           "growth of d while no candidate is left", key="distance_growth")
    away: bool = option(True, boolean(), "after a known source, no candidate toward it",
                        key="away_from_declared")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class DestinationChoice:
    """Outcome of one destination selection.

    Parameters
    ----------
    destination : ndarray, shape (2,) or None
        Chosen destination, domain units; None when ``fallback == "exhausted"``.
    candidates : ndarray, shape (K, 2)
        The candidate set D at the final distance.
    feasible : ndarray of bool, shape (K,)
        Which candidates form D_u (inside the shrunk Ω and unvisited).
    weights : ndarray, shape (M,)
        Weights w_i of Eq. (6) of the M feasible candidates, domain units.
    probabilities : ndarray, shape (M,)
        Their selection probabilities, Eq. (8).
    index : int
        Index of the chosen candidate among the feasible ones (-1 for a fallback).
    distance : float
        The candidate distance finally used, domain units.
    fallback : {"none", "grown", "nearest", "exhausted"}
        Which rule produced the destination.
    """

    destination: FloatArray | None
    candidates: FloatArray
    feasible: BoolArray
    weights: FloatArray
    probabilities: FloatArray
    index: int
    distance: float
    fallback: Fallback


def candidate_ring(centre: FloatArray, distance: float, count: int) -> FloatArray:
    """Candidate set D: ``count`` points at ``distance`` from ``centre``.

    Parameters
    ----------
    centre : ndarray, shape (2,)
        Formation centre r_c, domain units.
    distance : float
        Candidate distance d from the centre, domain units.
    count : int
        Number K of candidates, evenly spaced in angle (>= 1).

    Returns
    -------
    ndarray, shape (count, 2)
        Points at angles ``2πk/count``, k = 0..count−1, domain units.
    """
    angles = np.arange(count) * (2.0 * np.pi / count)
    return np.asarray(centre, dtype=np.float64) + distance * np.column_stack(
        (np.cos(angles), np.sin(angles))
    )


def cosine_similarity(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cosine similarity (7) of vector pairs, 0 where either vector is (near) zero.

    Parameters
    ----------
    a, b : ndarray, shape (..., 2)
        Vectors (broadcast against each other).

    Returns
    -------
    ndarray, shape (...)
        Values in [-1, 1].
    """
    dot = np.sum(a * b, axis=-1)
    norms = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    tiny = np.finfo(np.float64).tiny
    return np.where(norms > tiny, dot / np.maximum(norms, tiny), 0.0)


def softmax(weights: FloatArray, temperature: float) -> FloatArray:
    """Numerically stable softmax of ``weights / temperature`` (Eq. (8)).

    Parameters
    ----------
    weights : ndarray, shape (M,)
        Weights w_i of Eq. (6), domain units (M >= 1; the maximum is subtracted before
        exponentiating, so large weights do not overflow).
    temperature : float
        Softmax temperature T, in the units of the weights (> 0).

    Returns
    -------
    ndarray, same shape as ``weights``
        Non-negative probabilities summing to 1.
    """
    z = np.ascontiguousarray(weights, dtype=np.float64)
    out = np.empty_like(z)
    _softmax_kernel(z, float(temperature), out)
    return out


@numba.njit(cache=True)
def _softmax_kernel(weights: FloatArray, temperature: float, out: FloatArray) -> None:
    top = -np.inf
    for k in range(weights.shape[0]):
        top = max(top, weights[k] / temperature)
    total = 0.0
    for k in range(weights.shape[0]):
        out[k] = np.exp(weights[k] / temperature - top)
        total += out[k]
    for k in range(weights.shape[0]):
        out[k] /= total


@numba.njit(cache=True)
def _first_visited_kernel(
    mask: BoolArray, starts: FloatArray, end: FloatArray, spacing: float, out: FloatArray
) -> None:
    nx, ny = mask.shape
    ux1 = end[0] / spacing + 0.5
    uy1 = end[1] / spacing + 0.5
    for k in range(starts.shape[0]):
        ux0 = starts[k, 0] / spacing + 0.5
        uy0 = starts[k, 1] / spacing + 0.5
        ci = min(max(int(math.floor(ux0)), 0), nx - 1)
        cj = min(max(int(math.floor(uy0)), 0), ny - 1)
        out[k] = _NOT_FOUND
        if mask[ci, cj]:
            out[k] = 0.0
            continue
        dx, dy = ux1 - ux0, uy1 - uy0
        sx = 1 if dx > 0 else -1
        sy = 1 if dy > 0 else -1
        tdx = abs(1.0 / dx) if dx != 0 else math.inf
        tdy = abs(1.0 / dy) if dy != 0 else math.inf
        tx = ((ci + (sx > 0)) - ux0) / dx if dx != 0 else math.inf
        ty = ((cj + (sy > 0)) - uy0) / dy if dy != 0 else math.inf
        while True:
            if tx < ty:
                t, tx, ci = tx, tx + tdx, ci + sx
            else:
                t, ty, cj = ty, ty + tdy, cj + sy
            if t > 1.0 or ci < 0 or cj < 0 or ci >= nx or cj >= ny:
                break
            if mask[ci, cj]:
                out[k] = t
                break


def first_visited_along(visited: VisitedMap, starts: FloatArray, end: FloatArray) -> FloatArray:
    """Find where each segment from a start toward ``end`` first enters a visited cell.

    The cell of node (i, j) is the square of side Δ centred on it. The traversal visits
    only the cells crossed by each segment (Amanatides & Woo, 1987).

    Parameters
    ----------
    visited : VisitedMap
        The visited nodes.
    starts : ndarray, shape (M, 2)
        Segment starts (the candidates c_i), domain units.
    end : ndarray, shape (2,)
        Common segment end (the centre r_c), domain units.

    Returns
    -------
    ndarray, shape (M,)
        Segment parameter t in [0, 1] of the entry point ``start + t (end - start)``, or −1
        when the segment crosses no visited cell.
    """
    pts = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 2)
    out = np.empty(pts.shape[0], dtype=np.float64)
    end_arr = np.ascontiguousarray(end, dtype=np.float64)
    _first_visited_kernel(visited.mask, pts, end_arr, float(visited.grid.spacing), out)
    return out


@numba.njit(cache=True)
def _nearest_unvisited_kernel(
    mask: BoolArray, gx: float, gy: float, lo_i: int, hi_i: int, lo_j: int, hi_j: int
) -> tuple[int, int]:
    ci = min(max(int(round(gx)), lo_i), hi_i)
    cj = min(max(int(round(gy)), lo_j), hi_j)
    best, bi, bj = math.inf, -1, -1
    r_max = max(ci - lo_i, hi_i - ci, cj - lo_j, hi_j - cj)
    for r in range(r_max + 1):
        for i in range(max(ci - r, lo_i), min(ci + r, hi_i) + 1):
            # whole column on the ring's left/right sides, else only its top and bottom cells
            j_step = 1 if i in (ci - r, ci + r) else max(2 * r, 1)
            for j in range(cj - r, cj + r + 1, j_step):
                if lo_j <= j <= hi_j and not mask[i, j]:
                    d2 = (i - gx) ** 2 + (j - gy) ** 2
                    if d2 < best:
                        best, bi, bj = d2, i, j
        if bi >= 0 and math.sqrt(best) <= r + 0.5:
            break
    return bi, bj


def nearest_unvisited(visited: VisitedMap, point: FloatArray, margin: float) -> FloatArray | None:
    """Nearest unvisited node of Ω shrunk by ``margin``, by an expanding ring search.

    The search stops at the first ring whose distance exceeds the best node found, so it
    touches only the neighbourhood it needs (the whole shrunk grid only when nothing is left).

    Parameters
    ----------
    visited : VisitedMap
        The visited nodes.
    point : ndarray, shape (2,)
        Where to search from, domain units.
    margin : float
        Distance from the boundary of Ω the node must keep, domain units.

    Returns
    -------
    ndarray, shape (2,) or None
        The node's position, domain units, or None when no unvisited node is left there.
    """
    g = visited.grid
    lx, ly = g.extent
    eps = 1e-9
    lo_i, lo_j = math.ceil(margin / g.spacing - eps), math.ceil(margin / g.spacing - eps)
    hi_i = math.floor((lx - margin) / g.spacing + eps)
    hi_j = math.floor((ly - margin) / g.spacing + eps)
    if hi_i < lo_i or hi_j < lo_j or visited.unvisited_count == 0:
        return None
    gx, gy = float(point[0]) / g.spacing, float(point[1]) / g.spacing
    bi, bj = _nearest_unvisited_kernel(visited.mask, gx, gy, lo_i, hi_i, lo_j, hi_j)
    if bi < 0:
        return None
    return np.array([bi * g.spacing, bj * g.spacing])


@numba.njit(cache=True)
def _ring_kernel(cx: float, cy: float, distance: float, margin: float, hx: float, hy: float,
                 mask: BoolArray, spacing: float, cands: FloatArray, feasible: BoolArray) -> int:
    """Fill the ring D at ``distance`` and D_u's flags; return how many are feasible.

    The compiled form of :func:`candidate_ring` + ``Grid.contains`` + ``VisitedMap.is_visited``
    (``hx, hy`` are the shrunk domain's upper corner).
    """
    nx, ny = mask.shape
    count = cands.shape[0]
    step = 2.0 * np.pi / count
    n = 0
    for k in range(count):
        px = cx + distance * np.cos(k * step)
        py = cy + distance * np.sin(k * step)
        cands[k, 0], cands[k, 1] = px, py
        i = min(max(int(np.rint(px / spacing)), 0), nx - 1)
        j = min(max(int(np.rint(py / spacing)), 0), ny - 1)
        feasible[k] = margin <= px <= hx and margin <= py <= hy and not mask[i, j]
        n += feasible[k]
    return n


@numba.njit(cache=True)
def _weights_kernel(cx: float, cy: float, kept: FloatArray, cux: float, cuy: float,
                    printed: bool, mask: BoolArray, spacing: float, out: FloatArray) -> None:
    """Weights w_i of Eq. (6): the compiled form of :func:`cosine_similarity` × distance."""
    _first_visited_kernel(mask, kept, np.array([cx, cy]), spacing, out)
    tiny = np.finfo(np.float64).tiny
    ox, oy = (cux, cuy) if printed else (cx, cy)  # the vertex the angle is seen from
    ax, ay = (cx - cux, cy - cuy) if printed else (cux - cx, cuy - cy)
    norm_a = np.sqrt(ax * ax + ay * ay)
    for k in range(kept.shape[0]):
        bx, by = kept[k, 0] - ox, kept[k, 1] - oy
        norms = norm_a * np.sqrt(bx * bx + by * by)
        sim = (ax * bx + ay * by) / max(norms, tiny) if norms > tiny else 0.0
        t = 1.0 if out[k] < 0.0 else out[k]  # no visited cell up to r_c: r_v = r_c
        dx, dy = kept[k, 0] - cx, kept[k, 1] - cy
        out[k] = sim * (t * np.sqrt(dx * dx + dy * dy))


def _weights(
    centre: FloatArray, cands: FloatArray, centroid: FloatArray, visited: VisitedMap,
    similarity: Similarity,
) -> FloatArray:
    """Weights w_i of Eq. (6) for the feasible candidates, domain units."""
    out = np.empty(cands.shape[0])
    _weights_kernel(float(centre[0]), float(centre[1]), np.ascontiguousarray(cands),
                    float(centroid[0]), float(centroid[1]), similarity == "printed",
                    visited.mask, float(visited.grid.spacing), out)
    return out


def _draw(probabilities: FloatArray, rng: np.random.Generator) -> int:
    """Index drawn with the given probabilities (inverse CDF, one uniform)."""
    return int(_inverse_cdf_kernel(np.ascontiguousarray(probabilities), rng.random()))


@numba.njit(cache=True)
def _inverse_cdf_kernel(probabilities: FloatArray, u: float) -> int:
    """First index whose cumulative probability exceeds ``u`` times the total."""
    cdf = np.cumsum(probabilities)
    target = u * cdf[-1]
    for k in range(cdf.shape[0]):
        if cdf[k] > target:
            return k
    return cdf.shape[0] - 1


def _feasible_ring(
    centre: FloatArray, visited: VisitedMap, margin: float, params: DestinationParams
) -> tuple[FloatArray, BoolArray, float]:
    """Candidate ring at d, grown by ``params.growth`` up to the diagonal until one is feasible."""
    grid = visited.grid
    lx, ly = grid.extent
    diagonal = math.hypot(lx, ly)
    cx, cy = float(centre[0]), float(centre[1])
    cands = np.empty((params.candidates, 2))
    feasible = np.empty(params.candidates, dtype=np.bool_)
    d = params.distance
    while True:
        n = _ring_kernel(cx, cy, d, margin, lx - margin, ly - margin, visited.mask,
                         float(grid.spacing), cands, feasible)
        if n > 0 or d >= diagonal:
            return cands, feasible, d
        d = min(d * params.growth, diagonal)


def select_destination(
    centre: FloatArray,
    visited: VisitedMap,
    margin: float,
    params: DestinationParams,
    rng: np.random.Generator,
    away: FloatArray | None = None,
) -> DestinationChoice:
    """Choose the next destination by Algorithm 1, with the fallbacks of the module doc.

    Parameters
    ----------
    centre : ndarray, shape (2,)
        Formation centre r_c, domain units.
    visited : VisitedMap
        Visited nodes (gives U and C_u).
    margin : float
        Destinations stay in Ω shrunk by this, domain units.
    params : DestinationParams
        d, K, T, similarity variant and growth factor.
    rng : numpy.random.Generator
        Source of the random draw (one uniform per selection by Algorithm 1).
    away : ndarray, shape (2,), optional
        A direction (any length) toward which no candidate is taken: those within 90° of it
        are dropped from D_u unless that leaves none (see the module docstring).

    Returns
    -------
    DestinationChoice
        The destination and the intermediate quantities (for tests and plots).
    """
    c = np.asarray(centre, dtype=np.float64)
    empty = np.empty(0)
    centroid = visited.unvisited_centroid()
    cands, feasible, d = _feasible_ring(c, visited, margin, params)
    if away is not None:
        behind = feasible & ((cands - c) @ np.asarray(away, dtype=np.float64) <= 0.0)
        feasible = behind if behind.any() else feasible
    if centroid is None:
        return DestinationChoice(None, cands, feasible, empty, empty, -1, d, "exhausted")
    if not feasible.any():
        nearest = nearest_unvisited(visited, c, margin)
        kind: Fallback = "exhausted" if nearest is None else "nearest"
        return DestinationChoice(nearest, cands, feasible, empty, empty, -1, d, kind)
    kept = cands[feasible]
    w = _weights(c, kept, centroid, visited, params.similarity)
    p = softmax(w, params.temperature)
    idx = _draw(p, rng)
    kind = "none" if d == params.distance else "grown"
    return DestinationChoice(kept[idx].copy(), cands, feasible, w, p, idx, d, kind)
