"""Camera sensing and the fault models: what they inject, drawn from which stream."""

from __future__ import annotations

import numpy as np
import pytest

from fieldseek.field.grid import Grid
from fieldseek.robots.faults import STUCK_ROBOT, SensorFaults, burst_chain
from fieldseek.robots.sensors import SensorModel, camera_patch, camera_patch_side

GRID = Grid(30, 25, 0.5)
X, Y = GRID.coordinates()
FIELD = 1.0 + 0.3 * X[:, None] - 0.7 * Y[None, :] + 0.05 * X[:, None] * Y[None, :]
ROBOTS = np.array([[3.1, 4.2], [0.2, 11.9], [7.0, 6.0], [14.4, 0.3]])


def test_camera_reads_the_truth_at_every_node_of_each_square():
    h = 1.5
    values, nodes, origins = camera_patch(FIELD, GRID, ROBOTS, h)
    side = camera_patch_side(h, GRID.spacing)
    assert side == 7 and values.shape == (4 * side**2,)
    for i, r in enumerate(ROBOTS):
        expect = {(a, b) for a in range(GRID.nx) for b in range(GRID.ny)
                  if abs(X[a] - r[0]) <= h + 1e-9 and abs(Y[b] - r[1]) <= h + 1e-9}
        block = slice(i * side**2, (i + 1) * side**2)
        got = nodes[block][~np.isnan(values[block])]
        seen = {(round(x / GRID.spacing), round(y / GRID.spacing)) for x, y in got}
        assert seen == expect  # exactly the square's nodes, clipped to the grid
        idx = np.rint(got / GRID.spacing).astype(int)
        np.testing.assert_array_equal(values[block][~np.isnan(values[block])],
                                      FIELD[idx[:, 0], idx[:, 1]])
        assert np.all(np.isnan(nodes[block][np.isnan(values[block])]))
        assert tuple(origins[i]) == (int(np.ceil(r[0] / 0.5 - h / 0.5 - 1e-9)),
                                     int(np.ceil(r[1] / 0.5 - h / 0.5 - 1e-9)))


def test_camera_with_zero_noise_equals_the_truth_and_dropout_blanks_single_nodes():
    model = SensorModel(0.0, "camera", camera_half_width=1.0)
    state = model.fault_state(GRID.spacing)
    clean = model.read(FIELD, GRID, ROBOTS, np.random.default_rng(0), state=state)
    np.testing.assert_array_equal(clean, camera_patch(FIELD, GRID, ROBOTS, 1.0)[0])
    lossy = SensorModel(0.0, "camera", dropout=0.3, camera_half_width=1.0)
    read = lossy.read(FIELD, GRID, ROBOTS, np.random.default_rng(0), state=state)
    lost = np.isnan(read) & ~np.isnan(clean)
    assert 0.15 < lost.sum() / (~np.isnan(clean)).sum() < 0.45  # per node, not per robot
    per = model.slots_per_robot(GRID.spacing)
    assert all(0 < lost[i * per:(i + 1) * per].sum() < per for i in range(4))


def test_outliers_have_the_documented_rate_size_and_signs_and_leave_the_noise_alone():
    n, noise, rate, scale = 20000, 0.05, 0.05, 50.0
    pts = np.tile([[5.0, 5.0]], (n, 1))
    plain = SensorModel(noise)
    spiky = SensorModel(noise, faults=SensorFaults(outlier_rate=rate, outlier_scale=scale))
    base = plain.read(FIELD, GRID, pts, np.random.default_rng(3))
    got = spiky.read(FIELD, GRID, pts, np.random.default_rng(3),
                     fault_rng=np.random.default_rng(9), state=spiky.fault_state(0.5))
    jump = got - base
    spikes = jump != 0.0
    # the same sensor stream: only the spiked readings differ, by exactly ± scale σ
    np.testing.assert_allclose(np.abs(jump[spikes]), scale * noise, rtol=1e-12)
    assert abs(spikes.mean() - rate) < 4 * np.sqrt(rate * (1 - rate) / n)
    assert abs(np.mean(jump[spikes] > 0) - 0.5) < 0.05


def test_a_stuck_sensor_repeats_its_reading_of_the_stuck_step():
    model = SensorModel(0.05, "camera", camera_half_width=1.0,
                        faults=SensorFaults(stuck_step=3))
    state, rng = model.fault_state(GRID.spacing), np.random.default_rng(1)
    per = model.slots_per_robot(GRID.spacing)
    reads = []
    for k in range(7):
        pos = ROBOTS + 0.6 * k  # moving, in a changing field
        reads.append(model.read(FIELD, GRID, pos, rng, step=k, state=state))
    mine = slice(STUCK_ROBOT * per, (STUCK_ROBOT + 1) * per)
    for k in (4, 5, 6):  # a slot without a node now (the square moved) is missing
        there = ~np.isnan(reads[k][mine])
        assert there.sum() >= per // 2
        np.testing.assert_array_equal(reads[k][mine][there], reads[3][mine][there])
    assert not np.array_equal(reads[3][mine], reads[2][mine])
    assert not np.array_equal(reads[6][per:], reads[5][per:])  # the others read on


def test_burst_chain_has_the_stationary_fraction_and_mean_run_length():
    f, length, steps = 0.2, 10.0, 400_000
    on = burst_chain(f, length, np.random.default_rng(5).random(steps))
    assert abs(on.mean() - f) < 0.01
    edges = np.diff(on.astype(np.int8))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    runs = ends[ends > starts[0]][: len(starts) - 1] - starts[: len(starts) - 1]
    assert abs(runs.mean() - length) < 0.3
    # geometric run lengths: P(run = 1) = 1/L
    assert abs(np.mean(runs == 1) - 1.0 / length) < 0.01


def test_a_burst_blanks_every_reading_of_every_robot():
    model = SensorModel(0.05, faults=SensorFaults(burst_dropout=0.5, burst_length=3.0))
    state, frng = model.fault_state(0.5), np.random.default_rng(2)
    rows = [model.read(FIELD, GRID, ROBOTS, np.random.default_rng(k), step=k, fault_rng=frng,
                       state=state) for k in range(200)]
    blank = np.array([np.isnan(r).all() for r in rows])
    partial = np.array([np.isnan(r).any() and not np.isnan(r).all() for r in rows])
    assert 0.3 < blank.mean() < 0.7 and not partial.any()


@pytest.mark.parametrize(("kwargs", "word"), [
    ({"outlier_rate": 1.5}, "outlier_rate"),
    ({"burst_dropout": 1.0}, "burst_dropout"),
    ({"burst_dropout": 0.9, "burst_length": 2.0}, "burst_length"),
])
def test_bad_fault_parameters_are_refused(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SensorFaults(**kwargs)
