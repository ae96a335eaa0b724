"""The visited map: grid nodes covered by the view-scope Γ along the trajectory.

A node counts as visited once it has been inside (or on) the convex polygon of the robots'
positions at some step. Each :meth:`VisitedMap.mark_polygon` call touches only the bounding
box of Γ; the visited count and the coordinate sums of the visited nodes are kept as running
sums, so the coverage fraction and the centroid C_u of the unvisited nodes are O(1) reads.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from fieldseek.field.grid import BoolArray, FloatArray, Grid, polygon_mask

__all__ = ["VisitedBuffers", "VisitedMap"]


class VisitedBuffers(NamedTuple):
    """The writable arrays of a :class:`VisitedMap`, as compiled code takes them.

    Parameters
    ----------
    mask : ndarray of bool, shape (nx, ny)
        The visited flags.
    sums : ndarray of int64, shape (3,)
        Visited count and the sums of their i and j indices (exact integers).
    """

    mask: BoolArray
    sums: np.ndarray


class VisitedMap:
    """Visited nodes of a grid, marked incrementally.

    Parameters
    ----------
    grid : Grid
        The node grid of Ω.

    Notes
    -----
    This is the one mutable object of the planning package; the runner owns and marks it,
    planners only use the read-only accessors.
    """

    def __init__(self, grid: Grid) -> None:
        self._grid = grid
        self._mask = np.zeros(grid.shape, dtype=np.bool_)
        # [visited count, sum of their i indices, sum of their j indices] (exact integers)
        self._sums = np.zeros(3, dtype=np.int64)
        # sums of i and j over all nodes, in closed form
        self._total_i = grid.ny * grid.nx * (grid.nx - 1) // 2
        self._total_j = grid.nx * grid.ny * (grid.ny - 1) // 2

    @property
    def grid(self) -> Grid:
        """The grid this map covers."""
        return self._grid

    @property
    def mask(self) -> BoolArray:
        """Read-only view of the visited flags, shape (nx, ny), ``mask[i, j]`` ↔ (x_i, y_j)."""
        view = self._mask.view()
        view.flags.writeable = False
        return view

    @property
    def count(self) -> int:
        """Number of visited nodes."""
        return int(self._sums[0])

    @property
    def unvisited_count(self) -> int:
        """Number of nodes not visited yet."""
        return self._grid.node_count - int(self._sums[0])

    @property
    def fraction(self) -> float:
        """Coverage: visited fraction of the nodes of Ω, in [0, 1]."""
        return int(self._sums[0]) / self._grid.node_count

    def unvisited_centroid(self) -> FloatArray | None:
        """Centroid C_u of the unvisited nodes.

        Returns
        -------
        ndarray, shape (2,) or None
            ``[x, y]`` in domain units, or None when every node is visited.
        """
        n = self.unvisited_count
        if n == 0:
            return None
        s = self._grid.spacing
        sum_i, sum_j = int(self._sums[1]), int(self._sums[2])
        return np.array([(self._total_i - sum_i) * s / n, (self._total_j - sum_j) * s / n])

    def is_visited(self, points: FloatArray) -> BoolArray:
        """Tell whether the node nearest to each point is visited.

        Parameters
        ----------
        points : ndarray, shape (M, 2)
            Positions in Ω, domain units (clamped onto the grid).

        Returns
        -------
        ndarray of bool, shape (M,)
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        g = self._grid
        i = np.clip(np.rint(p[:, 0] / g.spacing).astype(np.int64), 0, g.nx - 1)
        j = np.clip(np.rint(p[:, 1] / g.spacing).astype(np.int64), 0, g.ny - 1)
        return self._mask[i, j]

    def mark_polygon(self, vertices: FloatArray) -> int:
        """Mark the nodes inside or on the convex polygon Γ of the robots' positions.

        Parameters
        ----------
        vertices : ndarray, shape (N, 2)
            The robots' positions, domain units.

        Returns
        -------
        int
            Number of nodes newly visited.
        """
        i0, j0, inside = polygon_mask(self._grid, np.asarray(vertices, dtype=np.float64))
        return self.mark_mask(i0, j0, inside)

    def mark_mask(self, i0: int, j0: int, inside: BoolArray) -> int:
        """Mark the nodes of a rasterised view-scope (as :func:`polygon_mask` returns it).

        Parameters
        ----------
        i0, j0 : int
            Lower-left node of the bounding box.
        inside : ndarray of bool, shape (bi, bj)
            The nodes of the box ``[i0:i0+bi, j0:j0+bj]`` to mark.

        Returns
        -------
        int
            Number of nodes newly visited.
        """
        return int(mark_kernel(self._mask, self._sums, i0, j0, inside))

    def kernel_buffers(self) -> VisitedBuffers:
        """The writable arrays :func:`mark_kernel` updates, for a compiled caller.

        Returns
        -------
        VisitedBuffers
            The visited flags and their running sums (the arrays themselves, not copies).

        Notes
        -----
        Only the runner's fused step uses this, to mark Γ without leaving compiled code;
        anything else should call :meth:`mark_mask`.
        """
        return VisitedBuffers(self._mask, self._sums)

    def centroid_reference(self) -> FloatArray | None:
        """Brute-force centroid of the unvisited nodes (a full-grid pass; for tests)."""
        i, j = np.nonzero(~self._mask)
        if i.size == 0:
            return None
        return np.array([i.mean(), j.mean()]) * self._grid.spacing


@numba.njit(cache=True)
def mark_kernel(mask: BoolArray, sums: np.ndarray, i0: int, j0: int, inside: BoolArray) -> int:
    """Compiled core of :meth:`VisitedMap.mark_mask`.

    Parameters
    ----------
    mask : ndarray of bool, shape (nx, ny)
        Visited flags, updated in place.
    sums : ndarray of int64, shape (3,)
        Visited count and index sums, updated in place.
    i0, j0 : int
        Lower-left node of the box.
    inside : ndarray of bool, shape (bi, bj)
        The nodes of the box ``[i0:i0+bi, j0:j0+bj]`` to mark.

    Returns
    -------
    int
        Number of nodes newly visited.
    """
    added = 0
    for a in range(inside.shape[0]):
        for b in range(inside.shape[1]):
            if inside[a, b] and not mask[i0 + a, j0 + b]:
                mask[i0 + a, j0 + b] = True
                added += 1
                sums[1] += i0 + a
                sums[2] += j0 + b
    sums[0] += added
    return added
