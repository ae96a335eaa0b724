"""Per-step metrics: the mapping error (11) and friends, and source-matching errors."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from fieldseek.field.grid import FloatArray

#: Two-sigma coverage: a node is covered when |z - ẑ| <= CALIBRATION_SIGMAS σ.
CALIBRATION_SIGMAS = 2.0
#: A signal node holds truth or map above this fraction of the truth's peak |z|.
SIGNAL_FRACTION = 0.01

#: Normalised mapping errors whose first step reached (and kept) the summary reports
#: (``EpisodeResult.steps_to_error``).
ERROR_TARGETS = (0.5, 0.2, 0.1, 0.05, 0.02)


def steps_to_error(normalized: FloatArray, target: float) -> int | None:
    """First step from which a normalised e_M curve stays at or below ``target``.

    Parameters
    ----------
    normalized : ndarray, shape (K+1,)
        e_M(k) / Σ|z(k)| for k = 0..K (NaN counts as above).
    target : float
        Normalised mapping error, e.g. 0.05.

    Returns
    -------
    int or None
        The step k, or None when the last step is above ``target`` (never reached).
    """
    curve = np.asarray(normalized, dtype=np.float64)
    above = np.flatnonzero(~(curve <= target))
    if above.size == 0:
        return 0
    last = int(above[-1])
    return None if last == curve.size - 1 else last + 1


@numba.njit(cache=True, fastmath={"reassoc"})
def error_sums_kernel(truth: FloatArray, estimate: FloatArray) -> tuple[float, float, float]:
    """Compiled core of :func:`mapping_errors`: one pass over both fields.

    Parameters
    ----------
    truth, estimate : ndarray, shape (nx, ny)
        True field and reconstruction.

    Returns
    -------
    abs_err, sq_err, mass : float
        ``Σ|z − ẑ|``, ``Σ(z − ẑ)²`` and ``Σ|z|``.
    """
    abs_err = 0.0
    sq_err = 0.0
    mass = 0.0
    nx, ny = truth.shape
    for i in range(nx):
        for j in range(ny):
            d = truth[i, j] - estimate[i, j]
            abs_err += abs(d)
            sq_err += d * d
            mass += abs(truth[i, j])
    return abs_err, sq_err, mass


def mapping_errors(truth: FloatArray, estimate: FloatArray) -> tuple[float, float, float]:
    """The mapping error (11), its normalised form and the RMSE, in one fused pass.

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field z(·, k), concentration units.
    estimate : ndarray, shape (nx, ny)
        Reconstruction ẑ(·, k).

    Returns
    -------
    e_m : float
        ``Σ_r |z − ẑ|`` over every node (the paper's (11)), concentration units.
    normalised : float
        ``e_m / Σ_r |z|`` (dimensionless; 1 for a zero estimate; NaN when z ≡ 0).
    rmse : float
        ``sqrt(mean((z − ẑ)²))``, concentration units.
    """
    abs_err, sq_err, mass = error_sums_kernel(truth, estimate)
    normalised = abs_err / mass if mass > 0.0 else float("nan")
    return abs_err, normalised, float(np.sqrt(sq_err / truth.size))


def calibration(truth: FloatArray, estimate: FloatArray, std: FloatArray,
                signal_only: bool = True) -> Any:
    """Two-sigma coverage of a map: the fraction of nodes with ``|z − ẑ| ≤ 2σ``.

    Over the signal nodes (``signal_only``): those where the truth or the map exceeds
    ``SIGNAL_FRACTION`` of the truth's peak ``max |z|`` at that time. Far-field nodes where
    truth and map are both near zero are covered by any σ and would flatter the figure.

    Parameters
    ----------
    truth, estimate, std : ndarray, shape (T, nx, ny) or (nx, ny)
        True field, map and the map's standard deviation, concentration units.
    signal_only : bool, optional
        Count the signal nodes only (default), or every node.

    Returns
    -------
    ndarray, shape (T,), or float for a single field
        The fraction per field; NaN where σ holds a NaN (no σ) or no node is a signal node.
    """
    z = np.asarray(truth, dtype=np.float64)
    single = z.ndim == 2
    z, est, sd = (np.asarray(a, dtype=np.float64).reshape((-1, *z.shape[-2:]))
                  for a in (z, estimate, std))
    inside = np.abs(z - est) <= CALIBRATION_SIGMAS * sd
    if signal_only:
        floor = SIGNAL_FRACTION * np.abs(z).max(axis=(1, 2), keepdims=True)
        counted = (np.abs(z) > floor) | (np.abs(est) > floor)
    else:
        counted = np.ones(z.shape, dtype=bool)
    n = counted.sum(axis=(1, 2))
    hits = (inside & counted).sum(axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(n > 0, hits / np.maximum(n, 1), np.nan)
    out[np.isnan(sd).any(axis=(1, 2))] = np.nan
    return float(out[0]) if single else out


def match_sources(declared: FloatArray, true: FloatArray) -> FloatArray:
    """Distances between declared and true sources under the optimal one-to-one matching.

    Parameters
    ----------
    declared : ndarray, shape (S, 2)
        Declared source positions, domain units.
    true : ndarray, shape (Q, 2) or (S, Q, 2)
        True source positions, domain units; with three dimensions, ``true[i]`` are the
        positions to compare declaration ``i`` with (e.g. the plumes at its declaration time).

    Returns
    -------
    ndarray, shape (min(S, Q),)
        Distance of each matched pair (Hungarian algorithm on Euclidean distance), ordered as
        the declared sources that were matched; unmatched declarations have no entry.
    """
    d = np.asarray(declared, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(true, dtype=np.float64)
    if d.size == 0 or t.size == 0:
        return np.zeros(0)
    t = t.reshape(-1, 2)[None, :, :] if t.ndim < 3 else t
    cost = np.linalg.norm(d[:, None, :] - t, axis=2)
    from scipy.optimize import linear_sum_assignment  # 0.4 s to import: only when used

    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols]


@dataclass(frozen=True)
class SourceMatch:
    """Declared sources matched to true ones, each to its nearest (see :func:`classify_sources`).

    Attributes
    ----------
    errors : ndarray, shape (S,)
        Distance of each declaration to its nearest true source, domain units.
    nearest : ndarray of int, shape (S,)
        Index of that true source (-1 when there is none).
    found : ndarray of bool, shape (S,)
        The declaration is within the found radius of its nearest true source.
    duplicate : ndarray of bool, shape (S,)
        Found, but an earlier declaration already found the same true source.
    """

    errors: FloatArray
    nearest: np.ndarray
    found: np.ndarray
    duplicate: np.ndarray

    @property
    def true_sources_found(self) -> int:
        """Number of distinct true sources some declaration found."""
        return int(np.unique(self.nearest[self.found]).size)

    @property
    def duplicate_declarations(self) -> int:
        """Declarations of a true source already found by an earlier one."""
        return int(self.duplicate.sum())

    @property
    def false_declarations(self) -> int:
        """Declarations within the found radius of no true source."""
        return int((~self.found).sum())


def _per_declaration(positions: FloatArray, s: int) -> FloatArray:
    """Positions of shape (Q, 2) or (S, Q, 2) as (S, Q, 2)."""
    p = positions.reshape(1, -1, 2) if positions.ndim < 3 else positions
    return np.broadcast_to(p, (s, p.shape[1], 2))


def classify_sources(declared: FloatArray, start: FloatArray, end: FloatArray | None = None,
                     radius: float = math.inf) -> SourceMatch:
    """Match each declaration to its nearest true source; count found and duplicates.

    A true source is a point, or a segment from ``start`` to ``end`` (the wake of an
    emitting source: its plume maximum lies downwind of it). Each declaration is matched to
    the true source nearest to it, with no one-to-one constraint, so that a second
    declaration of one source cannot push the first onto another source (the optimal
    one-to-one assignment of :func:`match_sources` does exactly that when sources are
    declared twice). Declarations are taken in the given (time) order.

    Parameters
    ----------
    declared : ndarray, shape (S, 2)
        Declared positions in the order they were declared, domain units.
    start : ndarray, shape (Q, 2) or (S, Q, 2)
        True source positions, domain units; with three dimensions, ``start[i]`` are the
        positions to compare declaration ``i`` with (e.g. at its declaration step).
    end : ndarray, same shape as ``start``, optional
        Other ends of segments (None: points).
    radius : float, optional
        A declaration within this distance of its nearest true source found it, domain units.

    Returns
    -------
    SourceMatch
        Per-declaration distances, nearest source, found and duplicate flags.
    """
    d = np.asarray(declared, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(start, dtype=np.float64)
    s = d.shape[0]
    if a.size == 0 or s == 0:
        empty = np.zeros(s, dtype=bool)
        return SourceMatch(np.full(s, np.inf), np.full(s, -1, dtype=np.int64), empty, empty)
    a = _per_declaration(a, s)
    b = a if end is None else _per_declaration(np.asarray(end, dtype=np.float64), s)
    ab = b - a
    ap = d[:, None, :] - a
    length2 = np.einsum("sqk,sqk->sq", ab, ab)
    t = np.clip(np.einsum("sqk,sqk->sq", ap, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    dist = np.linalg.norm(ap - t[..., None] * ab, axis=2)  # (S, Q)
    nearest = dist.argmin(axis=1)
    errors = dist[np.arange(s), nearest]
    found = errors <= radius
    duplicate = np.zeros(s, dtype=bool)
    seen: set[int] = set()
    for i in range(s):  # S declarations, a handful: not a loop over grid cells
        if found[i]:
            duplicate[i] = int(nearest[i]) in seen
            seen.add(int(nearest[i]))
    return SourceMatch(errors, nearest.astype(np.int64), found, duplicate)


def path_length(centre: FloatArray) -> float:
    """Length of the centre's polyline path, domain units (``centre`` shape (K+1, 2))."""
    c = np.asarray(centre, dtype=np.float64)
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0
