"""Real-time field reconstruction (Section III-C): PDE propagation plus view-scope fill.

The estimate ẑ starts from zero. Each step it is propagated with the same finite-difference
stepper as the truth (θ and v from the scenario; the reconstruction knows no source terms), and
the nodes inside the current view-scope Γ(k), the polygon of the robots' positions, are
overwritten with values derived from the robots' measurements. Only Γ's bounding box is
touched by the fill.

Fill modes (``[estimation.paper] fill``)
--------------------------------
``"local-model"`` (default)
    The filter's local quadratic model ẑ_c + ∇ẑ_c·d + ½ dᵀĤd (d = r − r_c): smoother than
    the raw readings (the filter averages over time), biased only where the field is not
    locally quadratic on the scale of the formation.
``"interpolate"``
    Piecewise-linear interpolation over the fan of triangles (r_c, r_i, r_{i+1}): the robots'
    readings at the corners and the filter's value estimate ẑ_c at the centre. A missing
    reading is replaced by the filter's local model at that robot.
``"truth"``
    An oracle that copies the true field into Γ: the best any fill of Γ alone can do.

With camera sensing (``robots.sensing = "camera"``) every node a camera read is then
overwritten with its reading (:func:`overwrite_nodes_kernel`), whatever the fill mode: a
reading of the node itself (noise σ) beats the quadratic model far from r_c; the corners of
the ``interpolate`` fan are then the filter's model at the robots.

Measured on ``paper`` (``proposed``, 20 seeds, ``benchmarks/paper_studies.py fill``): the
local model lowers the final mapping error by 0.41 % against interpolation (paired t-test
p ≈ 2e-19), about as much as the truth oracle (0.38 %). The fill matters little because the
mapping error is dominated by the part of Ω that was never inside Γ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from fieldseek.field.grid import FloatArray, Grid, ccw_order_kernel, polygon_mask

FILL_MODES = ("interpolate", "local-model", "truth")
#: Integer code of each fill mode, as :func:`fill_kernel` takes it.
FILL_CODES = {mode: code for code, mode in enumerate(FILL_MODES)}
_INTERPOLATE, _LOCAL_MODEL = FILL_CODES["interpolate"], FILL_CODES["local-model"]
#: The code that makes :func:`fill_kernel` fill nothing (a mapper other than ``paper`` takes
#: the readings itself).
NO_FILL = -1


@numba.njit(cache=True)
def _fan_fill_kernel(est: FloatArray, i0: int, j0: int, mask: np.ndarray, spacing: float,
                     centre: FloatArray, centre_value: float, corners: FloatArray,
                     corner_values: FloatArray) -> None:
    n = corners.shape[0]
    cx, cy = centre[0], centre[1]
    for a in range(mask.shape[0]):
        x = (i0 + a) * spacing
        for b in range(mask.shape[1]):
            if not mask[a, b]:
                continue
            y = (j0 + b) * spacing
            px, py = x - cx, y - cy
            value = centre_value
            for e in range(n):
                ax, ay = corners[e, 0] - cx, corners[e, 1] - cy
                bx, by = corners[(e + 1) % n, 0] - cx, corners[(e + 1) % n, 1] - cy
                det = ax * by - ay * bx
                if det <= 0.0:
                    continue
                # Barycentric weights of p in the triangle (c, a, b): p = u a + w b.
                u = (px * by - py * bx) / det
                w = (ax * py - ay * px) / det
                if u >= -1e-9 and w >= -1e-9 and u + w <= 1.0 + 1e-9:
                    value = (centre_value * (1.0 - u - w) + corner_values[e] * u
                             + corner_values[(e + 1) % n] * w)
                    break
            est[i0 + a, j0 + b] = value


@numba.njit(cache=True)
def _model_value(mean: FloatArray, dx: float, dy: float) -> float:
    return (mean[0] + mean[1] * dx + mean[2] * dy
            + 0.5 * (mean[3] * dx * dx + 2.0 * mean[4] * dx * dy + mean[5] * dy * dy))


@numba.njit(cache=True)
def _model_fill_kernel(est: FloatArray, i0: int, j0: int, mask: np.ndarray, spacing: float,
                       centre: FloatArray, mean: FloatArray) -> None:
    for a in range(mask.shape[0]):
        dx = (i0 + a) * spacing - centre[0]
        for b in range(mask.shape[1]):
            if mask[a, b]:
                dy = (j0 + b) * spacing - centre[1]
                est[i0 + a, j0 + b] = _model_value(mean, dx, dy)


@numba.njit(cache=True)
def _truth_fill_kernel(est: FloatArray, i0: int, j0: int, mask: np.ndarray,
                       truth: FloatArray) -> None:
    for a in range(mask.shape[0]):
        for b in range(mask.shape[1]):
            if mask[a, b]:
                est[i0 + a, j0 + b] = truth[i0 + a, j0 + b]


@numba.njit(cache=True)
def _interpolate_fill(est: FloatArray, i0: int, j0: int, mask: np.ndarray, spacing: float,
                      centre: FloatArray, mean: FloatArray, positions: FloatArray,
                      readings: FloatArray) -> None:
    # Corners counter-clockwise about their mean (stable order), a missing reading replaced
    # by the filter's local model at that corner.
    n = positions.shape[0]
    order = ccw_order_kernel(positions)
    corners = np.empty((n, 2))
    values = np.empty(n)
    for e in range(n):
        corners[e, 0], corners[e, 1] = positions[order[e], 0], positions[order[e], 1]
        values[e] = readings[order[e]]
        if not np.isfinite(values[e]):
            values[e] = _model_value(mean, corners[e, 0] - centre[0], corners[e, 1] - centre[1])
    _fan_fill_kernel(est, i0, j0, mask, spacing, centre, mean[0], corners, values)


@numba.njit(cache=True)
def fill_kernel(mode: int, est: FloatArray, i0: int, j0: int, mask: np.ndarray,
                spacing: float, centre: FloatArray, mean: FloatArray, positions: FloatArray,
                readings: FloatArray, truth: FloatArray) -> None:
    """Compiled core of :meth:`ViewScopeFill.apply`: fill the masked nodes of Γ's box.

    Parameters
    ----------
    mode : int
        ``FILL_CODES[fill mode]``, or :data:`NO_FILL` to leave ``est`` untouched.
    est : ndarray, shape (nx, ny)
        The reconstruction, modified in place inside the box only.
    i0, j0 : int
        Lower-left node of Γ's bounding box.
    mask : ndarray of bool, shape (bi, bj)
        The nodes of the box inside Γ.
    spacing : float
        Grid spacing, domain units.
    centre : ndarray, shape (2,)
        Formation centre, domain units.
    mean : ndarray, shape (6,)
        The filter's ``[z, ∇z, H]`` at ``centre``.
    positions : ndarray, shape (N, 2)
        Positions of the reporting robots (the corners of Γ), domain units.
    readings : ndarray, shape (N,)
        Their readings, NaN where missing.
    truth : ndarray, shape (nx, ny)
        The true field (read by the ``"truth"`` oracle only).
    """
    if mask.size == 0 or mode == NO_FILL:
        return
    if mode == _INTERPOLATE:
        _interpolate_fill(est, i0, j0, mask, spacing, centre, mean, positions, readings)
    elif mode == _LOCAL_MODEL:
        _model_fill_kernel(est, i0, j0, mask, spacing, centre, mean)
    else:
        _truth_fill_kernel(est, i0, j0, mask, truth)


@numba.njit(cache=True)
def overwrite_nodes_kernel(est: FloatArray, nodes: FloatArray, values: FloatArray,
                           spacing: float) -> None:
    """Overwrite the map at observed nodes with their readings (a camera's patches).

    Parameters
    ----------
    est : ndarray, shape (nx, ny)
        The reconstruction, modified in place at the nodes only.
    nodes : ndarray, shape (M, 2)
        Node positions of the readings, domain units (on grid nodes; NaN: none).
    values : ndarray, shape (M,)
        The readings, concentration units; NaN (missing) leaves the node as it is.
    spacing : float
        Grid spacing, domain units.
    """
    for s in range(values.shape[0]):
        if np.isnan(values[s]) or np.isnan(nodes[s, 0]):
            continue
        est[int(round(nodes[s, 0] / spacing)), int(round(nodes[s, 1] / spacing))] = values[s]


def local_model(mean: FloatArray, centre: FloatArray, points: FloatArray) -> FloatArray:
    """The filter's local quadratic model at some points.

    Parameters
    ----------
    mean : ndarray, shape (6,)
        ``[z, z_x, z_y, z_xx, z_xy, z_yy]`` at ``centre``.
    centre : ndarray, shape (2,)
        Expansion point, domain units.
    points : ndarray, shape (M, 2)
        Where to evaluate, domain units.

    Returns
    -------
    ndarray, shape (M,)
        Model values, concentration units.
    """
    d = np.asarray(points, dtype=np.float64).reshape(-1, 2) - centre
    return (mean[0] + d @ mean[1:3]
            + 0.5 * (mean[3] * d[:, 0] ** 2 + 2 * mean[4] * d[:, 0] * d[:, 1]
                     + mean[5] * d[:, 1] ** 2))


@dataclass(frozen=True)
class ViewScopeFill:
    """How the view-scope is filled from the measurements (a small dataclass of options).

    Parameters
    ----------
    mode : {"interpolate", "local-model", "truth"}
        See the module docstring.
    """

    mode: str = "local-model"

    def __post_init__(self) -> None:
        if self.mode not in FILL_MODES:
            raise ValueError(f"fill must be one of {FILL_MODES}, got {self.mode!r}")

    def apply(self, estimate: FloatArray, grid: Grid, positions: FloatArray,
              readings: FloatArray, filter_mean: FloatArray, centre: FloatArray,
              truth: FloatArray | None = None,
              gamma: tuple[int, int, np.ndarray] | None = None) -> tuple[int, int, np.ndarray]:
        """Overwrite the nodes of Γ in ``estimate``.

        Parameters
        ----------
        estimate : ndarray, shape (nx, ny)
            The reconstruction ẑ, modified in place (only Γ's bounding box).
        grid : Grid
            The node grid.
        positions : ndarray, shape (N, 2)
            Positions of the reporting robots (the corners of Γ), domain units.
        readings : ndarray, shape (N,)
            Their readings (NaN where missing), concentration units.
        filter_mean : ndarray, shape (6,)
            The filter's ``[z, ∇z, H]`` at ``centre``.
        centre : ndarray, shape (2,)
            Formation centre r_c, domain units.
        truth : ndarray, shape (nx, ny), optional
            The true field; needed by the ``"truth"`` oracle only.
        gamma : tuple, optional
            Γ already rasterised by :func:`~fieldseek.field.grid.polygon_mask` for these
            positions (saves a second rasterisation per step).

        Returns
        -------
        i0, j0 : int
            Lower-left node of Γ's bounding box.
        mask : ndarray of bool, shape (bi, bj)
            The nodes of the box that were filled.
        """
        i0, j0, mask = polygon_mask(grid, positions) if gamma is None else gamma
        if self.mode == "truth" and truth is None:
            raise ValueError("the 'truth' fill needs the true field")
        pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
        fill_kernel(FILL_CODES[self.mode], estimate, i0, j0, mask, float(grid.spacing),
                    np.asarray(centre, dtype=np.float64), np.asarray(filter_mean, np.float64),
                    pos, np.asarray(readings, dtype=np.float64).reshape(-1),
                    estimate if truth is None else truth)
        return i0, j0, mask
