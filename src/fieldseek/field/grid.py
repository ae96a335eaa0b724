"""The node grid of the domain Ω, point sampling and view-scope rasterisation.

Conventions (DESIGN.md §3): nodes sit at ``x_i = i * spacing`` and ``y_j = j * spacing``
for ``i = 0..nx-1`` and ``j = 0..ny-1``; a field array is indexed ``field[i, j]`` for the
point ``(x_i, y_j)``; positions are ``[x, y]`` in domain units.

Every per-step helper here touches only the neighbourhood of the points it is given (the
bounding box of a polygon, the four nodes around a point), never the whole grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Grid:
    """A uniform node grid covering the rectangle Ω = [0, (nx-1)Δ] × [0, (ny-1)Δ].

    Parameters
    ----------
    nx, ny : int
        Number of nodes along x and y (each at least 3).
    spacing : float
        Node spacing Δ, domain units.
    """

    nx: int
    ny: int
    spacing: float

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(nx, ny)`` of a field on this grid."""
        return (self.nx, self.ny)

    @property
    def extent(self) -> tuple[float, float]:
        """Side lengths ``(Lx, Ly)`` of Ω, domain units."""
        return ((self.nx - 1) * self.spacing, (self.ny - 1) * self.spacing)

    @property
    def node_count(self) -> int:
        """Number of nodes ``nx * ny``."""
        return self.nx * self.ny

    def coordinates(self) -> tuple[FloatArray, FloatArray]:
        """Node coordinates.

        Returns
        -------
        x : ndarray, shape (nx,)
            Node x coordinates, domain units.
        y : ndarray, shape (ny,)
            Node y coordinates, domain units.
        """
        return (
            np.arange(self.nx, dtype=np.float64) * self.spacing,
            np.arange(self.ny, dtype=np.float64) * self.spacing,
        )

    def contains(self, points: FloatArray, margin: float = 0.0) -> BoolArray:
        """Tell which points lie in Ω shrunk by ``margin`` on every side.

        Parameters
        ----------
        points : ndarray, shape (..., 2)
            Positions ``[x, y]``, domain units.
        margin : float, optional
            Distance to keep from the boundary, domain units.

        Returns
        -------
        ndarray of bool, shape (...)
            True where ``margin <= x <= Lx - margin`` and likewise for y.
        """
        lx, ly = self.extent
        p = np.asarray(points, dtype=np.float64)
        return (
            (p[..., 0] >= margin)
            & (p[..., 0] <= lx - margin)
            & (p[..., 1] >= margin)
            & (p[..., 1] <= ly - margin)
        )

    def clip(self, points: FloatArray, margin: float = 0.0) -> FloatArray:
        """Project points into Ω shrunk by ``margin``.

        Parameters
        ----------
        points : ndarray, shape (..., 2)
            Positions, domain units.
        margin : float, optional
            Distance to keep from the boundary, domain units.

        Returns
        -------
        ndarray, shape (..., 2)
            The clipped positions (a new array).
        """
        lx, ly = self.extent
        out = np.array(points, dtype=np.float64, copy=True)
        np.clip(out[..., 0], margin, lx - margin, out=out[..., 0])
        np.clip(out[..., 1], margin, ly - margin, out=out[..., 1])
        return out

    def nearest_node(self, point: FloatArray) -> tuple[int, int]:
        """Index ``(i, j)`` of the node nearest to ``point`` (clipped into the grid)."""
        i = int(np.clip(round(float(point[0]) / self.spacing), 0, self.nx - 1))
        j = int(np.clip(round(float(point[1]) / self.spacing), 0, self.ny - 1))
        return i, j


@numba.njit(cache=True)
def bilinear_kernel(
    field: FloatArray, points: FloatArray, spacing: float, out: FloatArray
) -> None:
    """Compiled core of :func:`sample_bilinear` (points outside Ω are clamped onto it).

    Parameters
    ----------
    field : ndarray, shape (nx, ny)
        Node values.
    points : ndarray, shape (M, 2)
        Positions, domain units.
    spacing : float
        Node spacing, domain units.
    out : ndarray, shape (M,)
        Receives the interpolated values.
    """
    nx, ny = field.shape
    for k in range(points.shape[0]):
        gx = points[k, 0] / spacing
        gy = points[k, 1] / spacing
        gx = min(max(gx, 0.0), nx - 1.0)
        gy = min(max(gy, 0.0), ny - 1.0)
        i = min(int(gx), nx - 2)
        j = min(int(gy), ny - 2)
        fx = gx - i
        fy = gy - j
        out[k] = (
            field[i, j] * (1.0 - fx) * (1.0 - fy)
            + field[i + 1, j] * fx * (1.0 - fy)
            + field[i, j + 1] * (1.0 - fx) * fy
            + field[i + 1, j + 1] * fx * fy
        )


def sample_bilinear(
    field: FloatArray, grid: Grid, points: FloatArray, out: FloatArray | None = None
) -> FloatArray:
    """Interpolate a node field bilinearly at arbitrary points.

    Points outside Ω are clamped onto its boundary.

    Parameters
    ----------
    field : ndarray, shape (nx, ny)
        Node values.
    grid : Grid
        The grid of ``field``.
    points : ndarray, shape (M, 2)
        Positions ``[x, y]``, domain units.
    out : ndarray, shape (M,), optional
        Buffer for the result.

    Returns
    -------
    ndarray, shape (M,)
        Interpolated values, in the units of ``field``.
    """
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    if out is None:
        out = np.empty(pts.shape[0], dtype=np.float64)
    bilinear_kernel(field, pts, float(grid.spacing), out)
    return out


def sample_bilinear_reference(field: FloatArray, grid: Grid, points: FloatArray) -> FloatArray:
    """Readable numpy version of :func:`sample_bilinear`, used by the tests.

    Parameters
    ----------
    field : ndarray, shape (nx, ny)
        Node values.
    grid : Grid
        The grid of ``field``.
    points : ndarray, shape (M, 2)
        Positions, domain units.

    Returns
    -------
    ndarray, shape (M,)
        Interpolated values.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    gx = np.clip(pts[:, 0] / grid.spacing, 0.0, grid.nx - 1.0)
    gy = np.clip(pts[:, 1] / grid.spacing, 0.0, grid.ny - 1.0)
    i = np.minimum(gx.astype(np.int64), grid.nx - 2)
    j = np.minimum(gy.astype(np.int64), grid.ny - 2)
    fx, fy = gx - i, gy - j
    return (
        field[i, j] * (1 - fx) * (1 - fy)
        + field[i + 1, j] * fx * (1 - fy)
        + field[i, j + 1] * (1 - fx) * fy
        + field[i + 1, j + 1] * fx * fy
    )


def order_polygon(vertices: FloatArray) -> FloatArray:
    """Order vertices counter-clockwise by angle about their mean.

    Parameters
    ----------
    vertices : ndarray, shape (N, 2)
        Polygon corners (the robots' positions), domain units.

    Returns
    -------
    ndarray, shape (N, 2)
        The same corners, counter-clockwise.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 2)
    return v[ccw_order_kernel(v)]


@numba.njit(cache=True)
def _convex_mask_kernel(
    poly: FloatArray, i0: int, j0: int, spacing: float, mask: BoolArray
) -> None:
    n = poly.shape[0]
    tol = 1e-9 * spacing * spacing
    for a in range(mask.shape[0]):
        x = (i0 + a) * spacing
        for b in range(mask.shape[1]):
            y = (j0 + b) * spacing
            inside = True
            for e in range(n):
                x1, y1 = poly[e, 0], poly[e, 1]
                x2, y2 = poly[(e + 1) % n, 0], poly[(e + 1) % n, 1]
                if (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1) < -tol:
                    inside = False
                    break
            mask[a, b] = inside


@numba.njit(cache=True)
def ccw_order_kernel(vertices: FloatArray) -> np.ndarray:
    """Indices ordering vertices counter-clockwise by angle about their mean (stable).

    Parameters
    ----------
    vertices : ndarray, shape (N, 2)
        Polygon corners, domain units.

    Returns
    -------
    ndarray of int64, shape (N,)
        The core of :func:`order_polygon`: an insertion sort (N is a handful of robots, and
        it compiles in a fraction of the time numba's argsort takes).
    """
    n = vertices.shape[0]
    cx, cy = 0.0, 0.0
    for k in range(n):
        cx += vertices[k, 0]
        cy += vertices[k, 1]
    cx, cy = cx / n, cy / n
    angle = np.empty(n)
    order = np.empty(n, dtype=np.int64)
    for k in range(n):
        angle[k] = np.arctan2(vertices[k, 1] - cy, vertices[k, 0] - cx)
        order[k] = k
    for k in range(1, n):
        item, m = order[k], k
        while m > 0 and angle[order[m - 1]] > angle[item]:
            order[m] = order[m - 1]
            m -= 1
        order[m] = item
    return order


@numba.njit(cache=True)
def polygon_mask_kernel(vertices: FloatArray, spacing: float, nx: int,
                        ny: int) -> tuple[int, int, BoolArray]:
    """Compiled core of :func:`polygon_mask` (same parameters, the grid as spacing and size).

    Parameters
    ----------
    vertices : ndarray, shape (N, 2)
        Corners of Γ in any order, domain units.
    spacing : float
        Node spacing, domain units.
    nx, ny : int
        Grid size in nodes.

    Returns
    -------
    i0, j0 : int
        Lower-left node of the bounding box.
    mask : ndarray of bool, shape (bi, bj)
        Nodes of the box inside or on Γ (shape (0, 0) when Γ misses the grid).
    """
    order = ccw_order_kernel(vertices)
    n = vertices.shape[0]
    poly = np.empty((n, 2))
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    for k in range(n):
        x, y = vertices[order[k], 0], vertices[order[k], 1]
        poly[k, 0], poly[k, 1] = x, y
        lo_x, hi_x = min(lo_x, x), max(hi_x, x)
        lo_y, hi_y = min(lo_y, y), max(hi_y, y)
    i0 = max(int(np.ceil(lo_x / spacing - 1e-9)), 0)
    j0 = max(int(np.ceil(lo_y / spacing - 1e-9)), 0)
    i1 = min(int(np.floor(hi_x / spacing + 1e-9)), nx - 1)
    j1 = min(int(np.floor(hi_y / spacing + 1e-9)), ny - 1)
    if i1 < i0 or j1 < j0:
        return i0, j0, np.zeros((0, 0), dtype=np.bool_)
    mask = np.empty((i1 - i0 + 1, j1 - j0 + 1), dtype=np.bool_)
    _convex_mask_kernel(poly, i0, j0, spacing, mask)
    return i0, j0, mask


def polygon_mask(grid: Grid, vertices: FloatArray) -> tuple[int, int, BoolArray]:
    """Rasterise the convex view-scope polygon Γ onto the nodes of its bounding box.

    Parameters
    ----------
    grid : Grid
        The node grid.
    vertices : ndarray, shape (N, 2)
        Corners of Γ (the robots' positions) in any order, domain units. Γ is taken as the
        convex polygon through them, which it is for a symmetric formation.

    Returns
    -------
    i0, j0 : int
        Index of the bounding box's lower-left node.
    mask : ndarray of bool, shape (bi, bj)
        True for the nodes of the box ``[i0:i0+bi, j0:j0+bj]`` that lie inside or on Γ.
        The box is empty (shape (0, 0)) when Γ lies outside the grid.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    return polygon_mask_kernel(v, float(grid.spacing), grid.nx, grid.ny)
