"""A camera's patch as a few readings of equal information (shared by the mappers).

A camera reads every node of a square about each robot (:mod:`fieldseek.robots.sensors`,
``robots.sensing = "camera"``): 49 readings per robot and step for a half-width of 3 nodes,
which a mapper that treats each one as a point reading pays for 49 times. The mappers'
observation operator is the bilinear interpolation of the nodes, and at the centre of a
cell it is exactly the mean of the cell's four corner nodes (at the middle of an edge, of its
two nodes). So each complete 2 × 2 block of a patch is replaced by *one* reading at the
block's centre, of their mean value and a quarter of their noise variance (weight 4); what is
left (the odd last row or column, nodes next to a missing one) by pairs (weight 2) and single
nodes (weight 1). For a linear-Gaussian update this loses nothing: the mean of the block is
the sufficient statistic of its readings for every field the operator can see, up to the
within-block scatter, which no model term predicts. A 7 × 7 patch becomes 16 readings.

:func:`bulk_readings` does it for any step's readings (point readings pass through with
weight 1); :func:`bulk_reference` is the readable path, node by node (a test holds them equal).
"""

from __future__ import annotations

import math

import numpy as np

from fieldseek.estimation.mapper import Readings
from fieldseek.field.grid import FloatArray

__all__ = ["bulk_readings", "bulk_reference"]

#: How far (relative to the spacing) a patch reading may sit from a node and still be one.
NODE_TOLERANCE = 1e-9


def _point(readings: Readings) -> tuple[FloatArray, FloatArray, FloatArray]:
    ok = np.isfinite(readings.values)
    pos = np.ascontiguousarray(readings.positions[ok], dtype=np.float64).reshape(-1, 2)
    vals = np.asarray(readings.values[ok], dtype=np.float64)
    return pos, vals, np.ones(vals.shape[0])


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


def bulk_readings(readings: Readings, spacing: float) -> tuple[FloatArray, FloatArray,
                                                                 FloatArray]:
    """The step's valid readings, a camera's patches reduced to block means.

    Parameters
    ----------
    readings : Readings
        One step's readings (camera patches when ``readings.sensors`` is given and the
        readings are whole patches on nodes; anything else passes through).
    spacing : float
        Grid spacing, domain units.

    Returns
    -------
    positions : ndarray, shape (M', 2)
        Domain units: block centres (or the readings' own positions).
    values : ndarray, shape (M',)
        Block means, concentration units (finite).
    weights : ndarray, shape (M',)
        Readings each stands for (4, 2 or 1): its noise variance is the reading's over
        this.
    """
    side = _patch_side(readings, spacing)
    if side == 0:
        return _point(readings)
    robots, even = readings.sensors.shape[0], side + side % 2  # type: ignore[union-attr]
    half = even // 2
    vals = np.full((robots, even, even), np.nan)
    pos = np.full((robots, even, even, 2), np.nan)
    vals[:, :side, :side] = readings.values.reshape(robots, side, side)
    pos[:, :side, :side] = readings.positions.reshape(robots, side, side, 2)
    # (block, a, b): the 2 x 2 blocks of every patch.
    vb = vals.reshape(robots, half, 2, half, 2).transpose(0, 1, 3, 2, 4).reshape(-1, 2, 2)
    pb = pos.reshape(robots, half, 2, half, 2, 2).transpose(0, 1, 3, 2, 4, 5).reshape(
        -1, 2, 2, 2)
    rest = np.isfinite(vb)
    full = rest.all(axis=(1, 2))
    rest &= ~full[:, None, None]
    along_b = rest[:, :, 0] & rest[:, :, 1]  # (block, a): a pair of nodes along b
    rest[:, :, 0] &= ~along_b
    rest[:, :, 1] &= ~along_b
    along_a = rest[:, 0, :] & rest[:, 1, :]  # (block, b): a pair of nodes along a
    rest[:, 0, :] &= ~along_a
    rest[:, 1, :] &= ~along_a
    out_pos = np.concatenate([pb[full].mean(axis=(1, 2)),
                              pb[along_b].mean(axis=1),
                              pb.transpose(0, 2, 1, 3)[along_a].mean(axis=1),
                              pb[rest]])
    out_val = np.concatenate([vb[full].mean(axis=(1, 2)), vb[along_b].mean(axis=1),
                              vb.transpose(0, 2, 1)[along_a].mean(axis=1), vb[rest]])
    weights = np.concatenate([np.full(int(full.sum()), 4.0), np.full(int(along_b.sum()), 2.0),
                              np.full(int(along_a.sum()), 2.0), np.ones(int(rest.sum()))])
    return np.ascontiguousarray(out_pos), out_val, weights


def bulk_reference(readings: Readings, spacing: float) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray]:
    """The readable path of :func:`bulk_readings`: block by block, node by node.

    Parameters
    ----------
    readings : Readings
        One step's readings.
    spacing : float
        Grid spacing, domain units.

    Returns
    -------
    positions, values, weights : ndarray
        As :func:`bulk_readings`, in the same order.
    """
    side = _patch_side(readings, spacing)
    if side == 0:
        return _point(readings)
    robots = readings.sensors.shape[0]  # type: ignore[union-attr]
    vals = readings.values.reshape(robots, side, side)
    pos = readings.positions.reshape(robots, side, side, 2)
    groups: list[list[list[tuple[int, int, int]]]] = [[], [], [], []]  # full, b, a, single
    for r in range(robots):
        for a0 in range(0, side, 2):
            for b0 in range(0, side, 2):
                cell = [(r, a, b) for a in (a0, a0 + 1) for b in (b0, b0 + 1)
                        if a < side and b < side and np.isfinite(vals[r, a, b])]
                if len(cell) == 4:
                    groups[0].append(cell)
                    continue
                left = set(cell)
                for a in (a0, a0 + 1):
                    pair = [(r, a, b0), (r, a, b0 + 1)]
                    if all(p in left for p in pair):
                        groups[1].append(pair)
                        left -= set(pair)
                for b in (b0, b0 + 1):
                    pair = [(r, a0, b), (r, a0 + 1, b)]
                    if all(p in left for p in pair):
                        groups[2].append(pair)
                        left -= set(pair)
                groups[3].extend([[p] for p in cell if p in left])
    flat = [g for kind in groups for g in kind]
    out_pos = np.array([np.mean([pos[p] for p in g], axis=0) for g in flat]).reshape(-1, 2)
    out_val = np.array([np.mean([vals[p] for p in g]) for g in flat])
    weights = np.array([float(len(g)) for g in flat])
    return out_pos, out_val, weights
