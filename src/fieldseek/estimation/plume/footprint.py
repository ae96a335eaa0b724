"""Where the team has read, per node: what the gate and the σ of unseen sources ask of the past.

The ``plume`` mapper's fit keeps only a window of readings (:mod:`.fit`, :mod:`.prior`); the
gate's questions about the whole past (did a reading ever come within a few widths of this
source? when did one last come near this emitter? which nodes has the team ruled out?) need
only where and when readings were taken. :class:`Footprint` keeps, per grid node, the time
and the position of the last reading nearest to it: three arrays of the grid's shape, updated
in O(readings) a step, and queried over the box a source can reach, so that neither the
memory nor a query grows with the step index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fieldseek.estimation.plume.model import KIND_PLUME
from fieldseek.field.grid import FloatArray

__all__ = ["Footprint"]


@dataclass
class Footprint:
    """The last reading at each node.

    Attributes
    ----------
    time : ndarray, shape (nx, ny)
        Time of the last reading nearest to the node, time units (−inf: none yet).
    x, y : ndarray, shape (nx, ny)
        Its position, domain units.
    spacing : float
        Node spacing, domain units.
    """

    time: FloatArray
    x: FloatArray
    y: FloatArray
    spacing: float

    @classmethod
    def empty(cls, shape: tuple[int, int], spacing: float) -> Footprint:
        """No reading yet.

        Parameters
        ----------
        shape : tuple of int
            ``(nx, ny)``.
        spacing : float
            Node spacing, domain units.

        Returns
        -------
        Footprint
            Every time −inf.
        """
        return cls(np.full(shape, -np.inf), np.zeros(shape), np.zeros(shape), float(spacing))

    def record(self, xy: FloatArray, t: float) -> None:
        """Record readings taken at ``xy`` at time ``t``, in place.

        Parameters
        ----------
        xy : ndarray, shape (M, 2)
            Positions, domain units.
        t : float
            Their time, time units.
        """
        nx, ny = self.time.shape
        i = np.clip(np.rint(xy[:, 0] / self.spacing).astype(np.int64), 0, nx - 1)
        j = np.clip(np.rint(xy[:, 1] / self.spacing).astype(np.int64), 0, ny - 1)
        self.time[i, j] = t
        self.x[i, j] = xy[:, 0]
        self.y[i, j] = xy[:, 1]

    def _box(self, src: FloatArray, kind: int, v: FloatArray, t: float,
             reach: float) -> tuple[slice, slice]:
        """Nodes within ``reach`` of the source's centre at any time in [0, t]."""
        p = src[:2]
        end = p + (v * t if kind == KIND_PLUME else 0.0)
        lo = (np.minimum(p, end) - reach) / self.spacing
        hi = (np.maximum(p, end) + reach) / self.spacing
        nx, ny = self.time.shape
        i0, j0 = max(int(math.floor(lo[0])), 0), max(int(math.floor(lo[1])), 0)
        i1, j1 = min(int(math.ceil(hi[0])) + 1, nx), min(int(math.ceil(hi[1])) + 1, ny)
        return slice(i0, max(i1, i0)), slice(j0, max(j1, j0))

    def distance2(self, src: FloatArray, kind: int, theta: float, v: FloatArray, t: float,
                  radius: float) -> tuple[FloatArray, FloatArray]:
        """Squared distances, in widths, of the recorded readings near a source.

        Parameters
        ----------
        src : ndarray, shape (5,)
            The source's row ``[p_x, p_y, log w, A, R]``.
        kind : int
            Its kind (a plume's centre drifts with v: its distance is to its centre at the
            reading's time; an emitter's centre is fixed).
        theta : float
            θ, domain units² per unit time (the width grows with the reading's time).
        v : ndarray, shape (2,)
            Wind, domain units per unit time.
        t : float
            Now, time units.
        radius : float
            Only readings within this many of the source's widths are looked for.

        Returns
        -------
        d2 : ndarray, shape (m,)
            Squared distances in widths of the recorded readings in the source's reach.
        times : ndarray, shape (m,)
            Their times.
        """
        w2 = math.exp(2.0 * src[2])
        reach = radius * math.sqrt(w2 + 2.0 * theta * max(t, 0.0))
        bi, bj = self._box(src, kind, v, t, reach)
        times = self.time[bi, bj]
        seen = np.isfinite(times)
        ts = times[seen]
        shift = ts if kind == KIND_PLUME else 0.0
        dx = self.x[bi, bj][seen] - (src[0] + v[0] * shift)
        dy = self.y[bi, bj][seen] - (src[1] + v[1] * shift)
        return (dx * dx + dy * dy) / (w2 + 2.0 * theta * ts), ts
