"""Per-step metrics: the mapping error (11) and friends, and source-matching errors."""

from __future__ import annotations

import numba
import numpy as np
from scipy.optimize import linear_sum_assignment

from fieldseek.field.grid import FloatArray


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
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols]


def path_length(centre: FloatArray) -> float:
    """Length of the centre's polyline path, domain units (``centre`` shape (K+1, 2))."""
    c = np.asarray(centre, dtype=np.float64)
    return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0
