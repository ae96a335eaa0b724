"""The live session: readings from outside, the team's commands out, the map at any time."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.experiment.live import LiveSession
from fieldseek.experiment.readings import READING_MISSING

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "replay_live.py"


def _feed_run(live, res):
    log, n = res.readings, res.robots.shape[1]
    gaps, cmd = [], None
    for k in range(res.steps + 1):
        rows = slice(k * n, (k + 1) * n)
        values = np.where(log.status[rows] == READING_MISSING, np.nan, log.value[rows])
        cmd = live.feed(log.positions[rows], values)
        if k < res.steps:
            gaps.append(np.abs(cmd.waypoints - res.robots[k + 1]).max())
    return np.array(gaps), cmd


@pytest.mark.parametrize("extra", [{}, {"estimation.method": "plume", "run.steps": 40},
                                   {"robots.outlier_rate": 0.1, "robots.dropout": 0.1}])
def test_fed_a_run_s_readings_it_commands_the_run_s_moves(small_scenario, extra):
    sc = small_scenario.with_overrides(extra)
    res = fs.run_episode(sc, seed=1)
    live = LiveSession(sc)
    live.reset(seed=1)
    gaps, cmd = _feed_run(live, res)
    assert gaps.max() <= 1e-9  # the planner and the controller saw what the run's saw
    np.testing.assert_allclose(live.map, res.estimate_final, rtol=0, atol=1e-9)
    assert cmd.done and cmd.step == res.steps
    back = live.result()
    np.testing.assert_array_equal(back.readings.status, res.readings.status)
    np.testing.assert_array_equal(back.robots, res.robots)
    assert np.isnan(back.mapping_error).all()  # no truth in a live mission
    # a live mission's log reconstructs offline to the live map
    rec = fs.reconstruct(back, sc)
    np.testing.assert_allclose(rec.estimate_final, live.map, rtol=0, atol=1e-9)


def test_commands_stay_in_the_domain_and_below_the_speed_limit(small_scenario):
    sc = small_scenario
    live = LiveSession(sc)
    live.reset(seed=0)
    pos = np.asarray(sc.robots.start) + np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0],
                                                  [0.0, -1.0]]) * sc.robots.formation_radius
    for _ in range(15):
        cmd = live.feed(pos, np.full(4, 0.5))
        ext = np.asarray(sc.grid.extent)
        assert (cmd.waypoints >= 0).all() and (cmd.waypoints <= ext).all()
        limit = sc.robots.speed * sc.robots.max_speed_ratio
        assert np.linalg.norm(cmd.velocities, axis=1).max() <= limit * (1 + 1e-9)
        assert np.linalg.norm(cmd.centre_velocity) <= sc.robots.speed * (1 + 1e-12)
        pos = cmd.waypoints
        assert live.map.shape == sc.grid.shape and np.isfinite(live.map).all()


@pytest.mark.parametrize(("positions", "values", "std", "named"), [
    (np.zeros((3, 2)), np.zeros(3), None, "expected (4, 2)"),
    (np.full((4, 2), 500.0), np.zeros(4), None, "outside the domain"),
    (np.ones((4, 2)), np.full(4, np.inf), None, "infinite"),
    (np.ones((4, 2)), np.zeros(4), -1.0, "noise_std"),
])
def test_bad_feeds_are_refused_naming_what_is_wrong(small_scenario, positions, values, std,
                                                    named):
    live = LiveSession(small_scenario)
    live.reset()
    with pytest.raises(ValueError, match=re.escape(named)):
        live.feed(positions, values, noise_std=std)


def test_a_camera_scenario_is_refused(small_scenario):
    with pytest.raises(ValueError, match="camera"):
        LiveSession(small_scenario.with_overrides({"robots.sensing": "camera",
                                                   "robots.camera_half_width": 2.0}))


def test_the_example_replays_a_run(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 30}), seed=0)
    path = res.save(tmp_path / "result.nc")
    out = subprocess.run([sys.executable, str(EXAMPLE), str(path)], capture_output=True,
                         text=True, timeout=300, check=True).stdout
    assert "waypoint gap 0.00e+00" in out.splitlines()[-2]
    assert out.strip().endswith("by 0.00e+00 at most")
