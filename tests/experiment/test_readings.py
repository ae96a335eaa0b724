"""The reading log: every reading of a run, with its status, in the result and in result.nc."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.experiment.limits import episode_bytes, reading_slots
from fieldseek.experiment.readings import (
    READING_MISSING,
    READING_REJECTED,
    READING_USED,
    ReadingLog,
    reading_bytes,
)


def _steps(log: ReadingLog, dt: float) -> np.ndarray:
    return np.rint(log.time / dt).astype(np.int64)


def test_point_readings_are_the_robots_at_every_step(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario.with_overrides({"robots.dropout": 0.2}), seed=3)
    log, n = res.readings, small_scenario.robots.count
    assert len(log) == (res.steps + 1) * n
    k = _steps(log, res.dt)
    np.testing.assert_array_equal(k, np.repeat(np.arange(res.steps + 1), n))
    np.testing.assert_array_equal(log.robot, np.tile(np.arange(n), res.steps + 1))
    np.testing.assert_array_equal(log.positions, res.robots.reshape(-1, 2))
    missing = log.status == READING_MISSING
    assert np.isnan(log.value[missing]).all() and np.isfinite(log.value[~missing]).all()
    assert 0.1 < missing.mean() < 0.3  # dropout 0.2
    # the filter's gate count per step is the log's rejected readings of that step
    rejected = np.bincount(k[log.status == READING_REJECTED], minlength=res.steps + 1)
    np.testing.assert_array_equal(rejected, res.rejected_readings)
    assert (log.std == small_scenario.robots.noise_std).all()
    # the round trip keeps every column, dtypes included
    back = fs.EpisodeResult.load(res.save(tmp_path / "r.nc"))
    assert back.readings.equals(log) and back.equals(res)
    assert res.summary()["readings"] == log.counts()


def test_used_readings_are_the_truth_plus_noise(small_scenario):
    sc = small_scenario.with_overrides({"run.record_every": 1, "run.steps": 30})
    res = fs.run_episode(sc, seed=1)
    log = res.readings
    k = _steps(log, res.dt)
    h = sc.grid.spacing
    # bilinear truth at each reading from the per-step snapshots
    z = res.truth_snapshots[k]
    fx, fy = log.x / h, log.y / h
    i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
    a, b = fx - i, fy - j
    rows = np.arange(len(log))
    true = ((1 - a) * (1 - b) * z[rows, i, j] + a * (1 - b) * z[rows, i + 1, j]
            + (1 - a) * b * z[rows, i, j + 1] + a * b * z[rows, i + 1, j + 1])
    noise = (log.value - true)[log.status == READING_USED]
    std = sc.robots.noise_std
    assert abs(noise.mean()) < 4 * std / np.sqrt(noise.size)
    assert 0.8 * std < noise.std() < 1.2 * std


def test_outliers_are_logged_as_rejected_with_their_reported_value(small_scenario):
    sc = small_scenario.with_overrides({"robots.outlier_rate": 0.1})
    res = fs.run_episode(sc, strategy="lawnmower", seed=4)
    log = res.readings
    bad = log.status == READING_REJECTED
    assert bad.sum() == res.rejected_readings.sum() > 0
    assert np.isfinite(log.value[bad]).all()  # the spike as reported, not NaN
    spike = sc.robots.outlier_scale * sc.robots.noise_std
    assert np.median(np.abs(log.value[bad])) > 0.3 * spike


def test_a_frozen_sensor_s_readings_are_rejected_after_its_exclusion(small_scenario):
    res = fs.run_episode(small_scenario.with_overrides({"robots.stuck_step": 20}), seed=0)
    log, excluded = res.readings, res.excluded_robots[0]
    after = (_steps(log, res.dt) >= excluded) & (log.robot == 0)
    assert excluded > 0 and after.any()
    assert (log.status[after] == READING_REJECTED).all()


def test_a_lost_robot_reports_nothing_after_the_loss(small_scenario):
    res = fs.run_episode(small_scenario.with_overrides({"robots.failure_step": 30}), seed=0)
    log, n = res.readings, small_scenario.robots.count
    k = _steps(log, res.dt)
    assert not ((log.robot == n - 1) & (k >= 30)).any()
    assert ((log.robot == n - 1) & (k < 30)).sum() == 30


def test_camera_readings_are_bounded_by_the_patch_and_inside_the_domain(small_scenario):
    sc = small_scenario.with_overrides({"robots.sensing": "camera",
                                        "robots.camera_half_width": 3.0, "run.steps": 20})
    res = fs.run_episode(sc, seed=0)
    log = res.readings
    per_step = np.bincount(_steps(log, res.dt), minlength=res.steps + 1)
    slots = reading_slots(sc)
    assert slots == sc.robots.count * 7 ** 2
    assert (per_step <= slots).all() and per_step.max() > sc.robots.count
    ext = np.asarray(sc.grid.extent)
    assert (log.positions >= 0).all() and (log.positions <= ext).all()
    # the memory estimate counts the log (scenario limits refuse what would not fit)
    assert episode_bytes(sc) > reading_bytes(sc.run.steps, slots) > 0


@pytest.mark.parametrize("column", ["time", "value", "status"])
def test_equals_sees_a_changed_reading(small_scenario, column):
    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 5}), seed=0)
    log = res.readings
    changed = {c: getattr(log, c).copy() for c in ("time", "robot", "x", "y", "value", "std",
                                                   "status")}
    changed[column][3] += 1

    altered = dataclasses.replace(res, readings=ReadingLog(**changed))
    assert not altered.equals(res) and res.equals(dataclasses.replace(res))
