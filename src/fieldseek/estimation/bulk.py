"""A camera's patch as a few readings of equal information (shared by the mappers).

A camera reads every node of a square about each robot (:mod:`fieldseek.robots.sensors`,
``robots.sensing = "camera"``): 49 readings per robot and step for a half-width of 3 nodes,
which a mapper that treats each one as a point reading pays for 49 times. Each patch is cut
into rectangular blocks of at most ``block`` × ``block`` nodes, and a block whose every node
was read becomes *one* reading: the mean of its values, at the block's centre, of the
reading noise variance over its node count (its weight), with its extent in nodes. The mean
is the sufficient statistic of the block's readings for the block-mean operator (what no
model term of finer scale inside the block predicts is lost, and nothing else):

* for ``block = 2`` the block-mean operator *is* the bilinear interpolation at the block's
  centre (the centre of a cell is the mean of its four corners, the middle of an edge of its
  two nodes), so a mapper whose operator is bilinear (``plume``) loses nothing: a 7 × 7 patch
  becomes 16 readings;
* a mapper that can apply the block mean itself (``enkf``, whose members are node fields)
  takes larger blocks: a 7 × 7 patch in blocks of 4 becomes 4 readings.

A block with a missing node (dropout, a patch cut by the grid's edge) is left as its single
node readings (weight 1, extent 1 × 1: a point reading at the node). Point readings pass
through with weight 1 and extent 0 (bilinear).

:func:`bulk_readings` is compiled; :func:`bulk_reference` is the readable path, block by
block (a test holds them equal).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fieldseek.estimation.mapper import Readings
from fieldseek.field.grid import FloatArray

__all__ = ["PAIR_BLOCK", "bulk_readings", "bulk_reference"]

#: How far (relative to the spacing) a patch reading may sit from a node and still be one.
NODE_TOLERANCE = 1e-9
#: The largest block whose mean is the bilinear value at its centre (2 x 2 nodes).
PAIR_BLOCK = 2


def _point(readings: Readings) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    ok = np.isfinite(readings.values)
    pos = np.ascontiguousarray(readings.positions[ok], dtype=np.float64).reshape(-1, 2)
    vals = np.asarray(readings.values[ok], dtype=np.float64)
    return pos, vals, np.ones(vals.shape[0]), np.zeros((vals.shape[0], 2), dtype=np.int64)


def _patch_side(readings: Readings, spacing: float) -> int:
    """Nodes per side of the camera's patches, 0 when the readings are not patches."""
    if readings.sensors is None or readings.sensors.shape[0] == 0:
        return 0
    per = readings.values.shape[0] // readings.sensors.shape[0]
    side = math.isqrt(per)
    if side < 2 or side * side * readings.sensors.shape[0] != readings.values.shape[0]:
        return 0
    ok = np.isfinite(readings.values)
    grid = readings.positions[ok] / spacing
    if not np.all(np.abs(grid - np.rint(grid)) <= NODE_TOLERANCE):
        return 0
    return side


@numba.njit(cache=True)
def _blocks_kernel(vals: FloatArray, pos: FloatArray, side: int, block: int,
                   out_pos: FloatArray, out_val: FloatArray, out_w: FloatArray,
                   out_ext: np.ndarray) -> int:
    # vals (R, side, side), pos (R, side, side, 2); fills the outputs, returns rows used.
    k = 0
    for r in range(vals.shape[0]):
        for a0 in range(0, side, block):
            for b0 in range(0, side, block):
                a1, b1 = min(a0 + block, side), min(b0 + block, side)
                full = True
                for a in range(a0, a1):
                    for b in range(b0, b1):
                        if not np.isfinite(vals[r, a, b]):
                            full = False
                if full:
                    count = (a1 - a0) * (b1 - b0)
                    sv, sx, sy = 0.0, 0.0, 0.0
                    for a in range(a0, a1):
                        for b in range(b0, b1):
                            sv += vals[r, a, b]
                            sx += pos[r, a, b, 0]
                            sy += pos[r, a, b, 1]
                    out_val[k] = sv / count
                    out_pos[k, 0], out_pos[k, 1] = sx / count, sy / count
                    out_w[k] = count
                    out_ext[k, 0], out_ext[k, 1] = a1 - a0, b1 - b0
                    k += 1
                    continue
                for a in range(a0, a1):
                    for b in range(b0, b1):
                        if np.isfinite(vals[r, a, b]):
                            out_val[k] = vals[r, a, b]
                            out_pos[k, 0], out_pos[k, 1] = pos[r, a, b, 0], pos[r, a, b, 1]
                            out_w[k] = 1.0
                            out_ext[k, 0], out_ext[k, 1] = 1, 1
                            k += 1
    return k


def bulk_readings(readings: Readings, spacing: float, block: int = PAIR_BLOCK,
                  ) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """The step's valid readings, a camera's patches reduced to block means.

    Parameters
    ----------
    readings : Readings
        One step's readings (camera patches when ``readings.sensors`` is given and the
        readings are whole patches on nodes; anything else passes through).
    spacing : float
        Grid spacing, domain units.
    block : int
        Most nodes per side of a block (:data:`PAIR_BLOCK` keeps every block's mean equal
        to the bilinear value at its centre).

    Returns
    -------
    positions : ndarray, shape (M', 2)
        Domain units: block centres (or the readings' own positions).
    values : ndarray, shape (M',)
        Block means, concentration units (finite).
    weights : ndarray, shape (M',)
        Readings each stands for: its noise variance is one reading's over this.
    extents : ndarray of int64, shape (M', 2)
        Nodes per side of each block (0, 0 for a point reading: bilinear).
    """
    side = _patch_side(readings, spacing)
    if side == 0:
        return _point(readings)
    robots = readings.sensors.shape[0]  # type: ignore[union-attr]
    vals = np.ascontiguousarray(readings.values, dtype=np.float64).reshape(robots, side, side)
    pos = np.ascontiguousarray(readings.positions, dtype=np.float64).reshape(
        robots, side, side, 2)
    m = vals.size
    out_pos, out_val, out_w = np.empty((m, 2)), np.empty(m), np.empty(m)
    out_ext = np.empty((m, 2), dtype=np.int64)
    k = _blocks_kernel(vals, pos, side, max(int(block), 1), out_pos, out_val, out_w, out_ext)
    return out_pos[:k], out_val[:k], out_w[:k], out_ext[:k]


def bulk_reference(readings: Readings, spacing: float, block: int = PAIR_BLOCK,
                   ) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
    """The readable path of :func:`bulk_readings`: block by block in numpy.

    Parameters
    ----------
    readings : Readings
        One step's readings.
    spacing : float
        Grid spacing, domain units.
    block : int
        Most nodes per side of a block.

    Returns
    -------
    positions, values, weights, extents : ndarray
        As :func:`bulk_readings`, in the same order.
    """
    side = _patch_side(readings, spacing)
    if side == 0:
        return _point(readings)
    robots = readings.sensors.shape[0]  # type: ignore[union-attr]
    vals = readings.values.reshape(robots, side, side)
    pos = readings.positions.reshape(robots, side, side, 2)
    rows: list[tuple[FloatArray, float, float, tuple[int, int]]] = []
    for r in range(robots):
        for a0 in range(0, side, block):
            for b0 in range(0, side, block):
                v = vals[r, a0: a0 + block, b0: b0 + block]
                p = pos[r, a0: a0 + block, b0: b0 + block]
                if np.isfinite(v).all():
                    rows.append((p.reshape(-1, 2).mean(axis=0), float(v.mean()),
                                 float(v.size), v.shape))
                    continue
                for a, b in zip(*np.nonzero(np.isfinite(v)), strict=True):
                    rows.append((p[a, b], float(v[a, b]), 1.0, (1, 1)))
    if not rows:
        return _point(readings)
    return (np.array([row[0] for row in rows]).reshape(-1, 2),
            np.array([row[1] for row in rows]), np.array([row[2] for row in rows]),
            np.array([row[3] for row in rows], dtype=np.int64).reshape(-1, 2))
