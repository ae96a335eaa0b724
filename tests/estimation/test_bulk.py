"""A camera's patches as block means: exact for the bilinear operator, equal to the reference."""

import numpy as np

from fieldseek.estimation.bulk import bulk_readings, bulk_reference
from fieldseek.estimation.mapper import Readings
from fieldseek.field.grid import Grid, sample_bilinear
from fieldseek.robots.sensors import camera_patch


def _camera(rng, grid, robots, half_width, dropout):
    truth = rng.uniform(0.0, 5.0, grid.shape)
    values, nodes, _ = camera_patch(truth, grid, robots, half_width)
    values[rng.uniform(size=values.shape) < dropout] = np.nan
    readings = Readings(step=3, positions=nodes, values=values, noise_std=0.1,
                        centre=robots.mean(axis=0), filter_mean=np.zeros(6), sensors=robots)
    return truth, readings


def test_blocks_are_exact_means_and_match_the_reference_path():
    rng = np.random.default_rng(4)
    grid = Grid(30, 25, 1.0)
    # Inside, on an edge (a truncated patch) and near a corner.
    robots = np.array([[12.3, 10.6], [0.4, 13.0], [28.7, 23.9]])
    for dropout in (0.0, 0.15):
        truth, readings = _camera(rng, grid, robots, 3.0, dropout)
        for block in (2, 4):
            got, ref = bulk_readings(readings, grid.spacing, block), bulk_reference(
                readings, grid.spacing, block)
            np.testing.assert_allclose(got[0], ref[0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(got[1], ref[1], rtol=1e-12)
            np.testing.assert_array_equal(got[2], ref[2])
            np.testing.assert_array_equal(got[3], ref[3])
            np.testing.assert_array_equal(got[2], got[3].prod(axis=1))
        pos, vals, weights, _ = bulk_readings(readings, grid.spacing)
        # Every reading is in exactly one block; a block's mean is the bilinear value there.
        assert weights.sum() == np.isfinite(readings.values).sum()
        np.testing.assert_allclose(sample_bilinear(truth, grid, pos), vals, rtol=1e-12)
        assert set(np.unique(weights)) <= {1.0, 2.0, 4.0}
    # A full 7 x 7 patch (a robot on a node): 9 blocks of 4, 6 pairs, one node; in blocks
    # of 4 nodes a side, 16 + 12 + 12 + 9.
    _, full = _camera(rng, grid, np.array([[12.0, 10.0]]), 3.0, 0.0)
    weights = sorted(bulk_readings(full, grid.spacing)[2].tolist())
    assert weights == [1.0] + [2.0] * 6 + [4.0] * 9
    assert sorted(bulk_readings(full, grid.spacing, 4)[2].tolist()) == [9.0, 12.0, 12.0, 16.0]


def test_point_readings_pass_through_without_their_missing_ones():
    pos = np.array([[1.2, 3.4], [5.0, 6.0], [7.5, 1.5]])
    readings = Readings(step=0, positions=pos, values=np.array([1.0, np.nan, 2.0]),
                        noise_std=0.1, centre=np.zeros(2), filter_mean=np.zeros(6))
    out_pos, vals, weights, extents = bulk_readings(readings, 1.0)
    assert not extents.any()  # bilinear point readings
    np.testing.assert_array_equal(out_pos, pos[[0, 2]])
    np.testing.assert_array_equal(vals, [1.0, 2.0])
    np.testing.assert_array_equal(weights, [1.0, 1.0])
