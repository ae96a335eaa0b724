"""Episodes with camera sensing and sensor faults: recorded, survivable, reproducible."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.paper.mapper import PaperMapper
from fieldseek.scenario import ScenarioError

CAMERA = {"robots.sensing": "camera", "robots.camera_half_width": 3.0}


def test_bursts_never_put_a_nan_anywhere_and_the_filter_coasts_through_them(small_scenario):
    sc = small_scenario.with_overrides({"robots.burst_dropout": 0.3, "robots.burst_length": 8.0,
                                        "run.steps": 150})
    res = fs.run_episode(sc, strategy="proposed", seed=1)
    for name in ("mapping_error", "center", "robots", "value_estimate", "gradient_estimate",
                 "value_std", "gradient_std", "estimate_snapshots"):
        assert np.isfinite(getattr(res, name)).all(), name
    # in a burst nothing is read: the uncertainty grows step after step
    grows = np.diff(res.value_std) > 0
    assert grows.sum() >= 0.15 * res.steps
    speed = np.linalg.norm(np.diff(res.center, axis=0), axis=1)
    assert speed.max() <= sc.robots.speed * 1.05


def test_a_stuck_sensor_is_excluded_and_recorded(small_scenario, tmp_path):
    sc = small_scenario.with_overrides({"robots.stuck_step": 20})
    res = fs.run_episode(sc, strategy="proposed", seed=0)
    assert 20 < res.excluded_robots[0] <= 35
    assert (res.excluded_robots[1:] == -1).all()
    assert res.summary()["excluded_robots"] == res.excluded_robots.tolist()
    back = fs.EpisodeResult.load(res.save(tmp_path / "r.nc"))
    assert back.equals(res)


def test_outliers_are_rejected_counted_and_kept_out_of_the_map(small_scenario):
    clean = fs.run_episode(small_scenario, strategy="lawnmower", seed=4)
    sc = small_scenario.with_overrides({"robots.outlier_rate": 0.1, "estimation.paper.fill":
                                        "interpolate"})
    res = fs.run_episode(sc, strategy="lawnmower", seed=4)
    readings = (res.steps + 1) * sc.robots.count
    assert res.rejected_readings.shape == (res.steps + 1,)
    assert 0.05 < res.rejected_readings.sum() / readings < 0.12
    assert res.summary()["rejected_readings"] == int(res.rejected_readings.sum())
    assert clean.rejected_readings.sum() == 0
    # a rejected spike is missing for the interpolating fill too: no 50σ bumps in the map
    assert res.mapping_error[-1] < 1.02 * clean.mapping_error[-1]


def test_switching_a_fault_on_keeps_the_seeds_noise_and_the_clean_run_unchanged(small_scenario):
    base = fs.run_episode(small_scenario, strategy="random", seed=2)
    again = fs.run_episode(small_scenario.with_overrides({"robots.outlier_rate": 0.0}),
                           strategy="random", seed=2)
    for name in ("mapping_error", "robots", "value_estimate", "gradient_estimate"):
        np.testing.assert_array_equal(getattr(again, name), getattr(base, name))
    # the planner's draws do not depend on the fault stream: the same waypoints
    spiky = fs.run_episode(small_scenario.with_overrides({"robots.outlier_rate": 0.2}),
                           strategy="random", seed=2)
    np.testing.assert_array_equal(spiky.destinations, base.destinations)


@dataclass(frozen=True)
class Recording(PaperMapper):
    """The paper mapper through its readable path, keeping what it was handed."""

    name: str = "recording"
    seen: list = None  # type: ignore[assignment]

    def update(self, state, readings, ctx):
        self.seen.append(readings)
        return super().update(state, readings, ctx)


def test_a_camera_hands_the_mapper_every_node_it_read_and_marks_them_visited(small_scenario):
    sc = small_scenario.with_overrides({**CAMERA, "run.steps": 30})
    mapper = Recording(seen=[])
    res = fs.run_episode(sc, strategy="proposed", seed=0, mapper=mapper)
    first = mapper.seen[0]
    assert first.sensors.shape == (4, 2)
    nodes = first.positions
    assert nodes.shape == (first.values.size, 2) and 4 * 36 <= nodes.shape[0] <= 4 * 49
    np.testing.assert_array_equal(nodes, np.rint(nodes))  # grid nodes (spacing 1)
    near = np.abs(nodes[:, None, :] - first.sensors[None]).max(axis=2).min(axis=1)
    assert near.max() <= 3.0 + 1e-9
    point = fs.run_episode(sc.with_overrides({"robots.sensing": "point"}), strategy="proposed",
                           seed=0)
    assert res.coverage[0] > 2 * point.coverage[0]  # the patches are marked, not just Γ
    fast = fs.run_episode(sc, strategy="proposed", seed=0)
    np.testing.assert_allclose(res.mapping_error, fast.mapping_error, rtol=1e-12, atol=1e-12)


def test_camera_readings_overwrite_the_paper_map_at_their_nodes(small_scenario):
    sc = small_scenario.with_overrides({**CAMERA, "robots.noise_std": 0.0, "run.steps": 1,
                                        "run.record_every": 1})
    res = fs.run_episode(sc, strategy="lawnmower", seed=0)
    # step 0's map, before the PDE step: exact at every node the cameras saw
    r0 = res.robots[0]
    x = np.arange(sc.grid.nx) * sc.grid.spacing
    near = np.abs(x[:, None, None] - r0[None, None, :, 0]) <= 3.0
    near_y = np.abs(x[None, :, None] - r0[None, None, :, 1]) <= 3.0
    seen = (near & near_y).any(axis=2)
    truth, est = res.truth_snapshots[0], res.estimate_snapshots[0]
    np.testing.assert_array_equal(est[seen], truth[seen])


@pytest.mark.parametrize(("override", "named"), [
    ({"robots.sensing": "radar"}, "robots.sensing"),
    ({"robots.sensing": "camera", "robots.camera_half_width": 0.2}, "robots.camera_half_width"),
    ({"robots.sensing": "camera", "robots.camera_half_width": 40.0},
     "robots.camera_half_width"),
    ({"robots.camera_half_width": -1.0}, "robots.camera_half_width"),
    ({"robots.outlier_rate": 1.5}, "robots.outlier_rate"),
    ({"robots.outlier_rate": math.nan}, "robots.outlier_rate"),
    ({"robots.outlier_scale": -3.0}, "robots.outlier_scale"),
    ({"robots.stuck_step": -1}, "robots.stuck_step"),
    ({"robots.stuck_step": 5, "robots.count": 3}, "robots.stuck_step"),
    ({"robots.burst_dropout": 1.0}, "robots.burst_dropout"),
    ({"robots.burst_length": 0.5}, "robots.burst_length"),
    ({"robots.burst_dropout": 0.95, "robots.burst_length": 2.0}, "robots.burst_dropout"),
])
def test_bad_sensor_keys_are_refused_in_one_line_naming_the_key(small_scenario, override,
                                                                named):
    with pytest.raises(ScenarioError) as info:
        small_scenario.with_overrides(override)
    assert named in str(info.value) and "\n" not in str(info.value)


def test_a_result_file_from_before_the_fault_fields_is_refused_naming_what_it_lacks(
        small_scenario, tmp_path):
    # Files of an older layout are refused in one line (they also lack the CF layout and the
    # reading log): the file and the first missing variable are named, not a KeyError.
    from fieldseek.errors import DataFileError

    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 10}), seed=0)
    ds = res.to_dataset().drop_vars(["rejected_readings", "excluded_robots"])
    ds.to_netcdf(tmp_path / "old.nc", engine="netcdf4")
    with pytest.raises(DataFileError) as info:
        fs.EpisodeResult.load(tmp_path / "old.nc")
    message = str(info.value)
    assert "old.nc" in message and "'rejected_readings'" in message and "\n" not in message
