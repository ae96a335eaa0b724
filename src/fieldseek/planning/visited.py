"""The visited map: grid nodes covered by the view-scope Γ along the trajectory.

A node counts as visited once it has been inside (or on) the convex polygon of the robots'
positions at some step. Each :meth:`VisitedMap.mark_polygon` call touches only the bounding
box of Γ; the visited count and the coordinate sums of the visited nodes are kept as running
sums, so the coverage fraction and the centroid C_u of the unvisited nodes are O(1) reads.
"""

from __future__ import annotations

import numba
import numpy as np

from fieldseek.field.grid import BoolArray, FloatArray, Grid, polygon_mask

__all__ = ["VisitedMap"]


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
        self._count = 0
        self._sum_i = 0  # sum of the i indices of visited nodes (exact integers)
        self._sum_j = 0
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
        return self._count

    @property
    def unvisited_count(self) -> int:
        """Number of nodes not visited yet."""
        return self._grid.node_count - self._count

    @property
    def fraction(self) -> float:
        """Coverage: visited fraction of the nodes of Ω, in [0, 1]."""
        return self._count / self._grid.node_count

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
        return np.array(
            [(self._total_i - self._sum_i) * s / n, (self._total_j - self._sum_j) * s / n]
        )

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
        if inside.size == 0:
            return 0
        box = self._mask[i0 : i0 + inside.shape[0], j0 : j0 + inside.shape[1]]
        added, si, sj = _mark_kernel(box, inside, i0, j0)
        self._count += added
        self._sum_i += si
        self._sum_j += sj
        return int(added)

    def centroid_reference(self) -> FloatArray | None:
        """Brute-force centroid of the unvisited nodes (a full-grid pass; for tests)."""
        i, j = np.nonzero(~self._mask)
        if i.size == 0:
            return None
        return np.array([i.mean(), j.mean()]) * self._grid.spacing


@numba.njit(cache=True)
def _mark_kernel(
    box: BoolArray, inside: BoolArray, i0: int, j0: int
) -> tuple[int, int, int]:
    added = 0
    si = 0
    sj = 0
    for a in range(inside.shape[0]):
        for b in range(inside.shape[1]):
            if inside[a, b] and not box[a, b]:
                box[a, b] = True
                added += 1
                si += i0 + a
                sj += j0 + b
    return added, si, sj
