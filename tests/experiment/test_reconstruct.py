"""Offline reconstruction: a run's own readings reproduce its map; tables are checked."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.errors import DataFileError
from fieldseek.experiment.reading_files import read_readings
from fieldseek.experiment.readings import READING_MISSING


def _write_csv(path, log, *, std=True):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", "robot", "x", "y", "value", *(["noise_std"] if std else [])])
        for i in range(len(log)):
            v = "" if np.isnan(log.value[i]) else repr(float(log.value[i]))
            w.writerow([repr(float(log.time[i])), int(log.robot[i]), repr(float(log.x[i])),
                        repr(float(log.y[i])), v, *([repr(float(log.std[i]))] if std else [])])
    return path


@pytest.mark.parametrize(("method", "extra"), [
    ("paper", {}),
    ("plume", {}),
    # faults: every status, a frozen sensor's exclusion, a lost robot
    ("paper", {"robots.outlier_rate": 0.1, "robots.stuck_step": 20, "robots.dropout": 0.1,
               "robots.failure_step": 40}),
])
def test_a_run_s_own_readings_reproduce_its_map(small_scenario, tmp_path, method, extra):
    # snapshots in float64 so that every frame, not only the final map, compares at 1e-9
    sc = small_scenario.with_overrides({"estimation.method": method, "run.precision": "float64",
                                        **extra})
    res = fs.run_episode(sc, seed=1)
    rec = fs.reconstruct(fs.EpisodeResult.load(res.save(tmp_path / "r.nc")))
    assert rec.method == method
    np.testing.assert_array_equal(rec.steps, res.snapshot_steps)
    np.testing.assert_allclose(rec.estimate, res.estimate_snapshots, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.estimate[-1], res.estimate_final, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rec.readings.status, res.readings.status)
    if method == "plume":
        np.testing.assert_allclose(rec.std, res.std_snapshots, rtol=0, atol=1e-9)
    else:
        assert rec.std is None
    # scored against the run's truth, frame by frame
    k = np.searchsorted(np.arange(res.steps + 1), rec.steps)
    np.testing.assert_allclose(rec.mapping_error, res.mapping_error[k], rtol=1e-12)
    np.testing.assert_allclose(rec.normalized_error, res.normalized_error[k], rtol=1e-12)


def test_a_csv_of_point_readings_gives_the_same_map(small_scenario, tmp_path):
    sc = small_scenario.with_overrides({"robots.dropout": 0.1})
    res = fs.run_episode(sc, seed=2)
    path = _write_csv(tmp_path / "log.csv", res.readings)
    rec = fs.reconstruct(path, sc)
    assert rec.truth is None and rec.mapping_error is None
    np.testing.assert_allclose(rec.estimate_final, res.estimate_final, rtol=0, atol=1e-9)
    assert rec.readings.counts()["missing"] == int((res.readings.status
                                                    == READING_MISSING).sum())


def test_another_mapper_and_identification_run_on_a_run_s_readings(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 60}), seed=0)
    rec = fs.reconstruct(res, method="plume",
                         overrides={"estimation.identify": ["diffusion"]})
    assert rec.method == "plume" and rec.std is not None
    assert rec.diffusion_estimate[0] == small_scenario.estimation.prior_diffusion
    # a source-model map beats the paper's on the same readings
    assert rec.normalized_error[-1] < res.normalized_error[-1]


def test_reconstruction_nc_is_cf_on_time_y_x(small_scenario, tmp_path):
    import xarray as xr

    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 30,
                                                        "estimation.method": "plume"}), seed=0)
    rec = fs.reconstruct(res)
    with xr.open_dataset(rec.save(tmp_path / "reconstruction.nc")) as ds:
        assert ds.estimate.dims == ds["std"].dims == ("time", "y", "x")  # ds.std: a method
        assert ds.time.attrs["axis"] == "T" and ds.time.attrs["units"] == "s"
        np.testing.assert_array_equal(ds.estimate.sel(time=30.0).values.T, rec.estimate[-1])


def _csv(tmp_path, text):
    path = tmp_path / "r.csv"
    path.write_text(text)
    return path


HEADER = "time,robot,x,y,value,noise_std\n"


@pytest.mark.parametrize(("text", "named"), [
    ("time,robot,x,value\n0,0,1,1\n", "no column 'y'"),
    (HEADER + "0,0,1,1,0.5,0.1\n1,0,1,abc,0.5,0.1\n", "column 'y', row 3: 'abc'"),
    (HEADER + "1,0,1,1,0.5,0.1\n0,0,1,1,0.5,0.1\n", "column 'time', row 3"),
    (HEADER + "0,0,1,1,0.5,-0.1\n", "column 'noise_std', row 2"),
    (HEADER + "0,1.5,1,1,0.5,0.1\n", "column 'robot', row 2"),
    (HEADER + "0,0,1,1,0.5\n", "row 2 has 5 cells"),
    (HEADER, "no readings"),
    ("", "empty"),
    (HEADER + "0,0,1,1,inf,0.1\n", "column 'value', row 2"),
])
def test_a_bad_table_is_refused_naming_the_column_and_row(tmp_path, text, named):
    with pytest.raises(DataFileError) as info:
        read_readings(_csv(tmp_path, text))
    assert named in str(info.value) and "\n" not in str(info.value)


def test_positions_outside_the_domain_and_unknown_robots_are_refused(tmp_path):
    sc = fs.load_scenario("paper")
    with pytest.raises(DataFileError, match=r"row 3: position \(150, 1\) is outside"):
        fs.reconstruct(_csv(tmp_path, HEADER + "0,0,1,1,0.5,0.1\n0,1,150,1,0.5,0.1\n"), sc)
    with pytest.raises(DataFileError, match="row 2: robot 9 but"):
        fs.reconstruct(_csv(tmp_path, HEADER + "0,9,1,1,0.5,0.1\n"), sc)


def test_not_a_regular_file_an_unknown_kind_and_a_too_big_file(tmp_path, monkeypatch):
    from fieldseek.experiment import reading_files

    with pytest.raises(DataFileError, match="not a regular file"):
        read_readings(tmp_path)
    (tmp_path / "r.txt").write_text("x")
    with pytest.raises(DataFileError, match="unknown kind '.txt'"):
        read_readings(tmp_path / "r.txt")
    monkeypatch.setattr(reading_files, "MAX_READINGS_FILE_BYTES", 10)
    with pytest.raises(DataFileError, match="above the limit"):
        read_readings(_csv(tmp_path, HEADER + "0,0,1,1,0.5,0.1\n"))


def test_parquet_is_read_when_pyarrow_is_there(small_scenario, tmp_path):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    res = fs.run_episode(small_scenario.with_overrides({"run.steps": 20}), seed=0)
    log = res.readings
    pq.write_table(pa.table({"time": log.time, "robot": log.robot, "x": log.x, "y": log.y,
                             "value": log.value}), tmp_path / "r.parquet")
    rec = fs.reconstruct(tmp_path / "r.parquet", small_scenario)
    np.testing.assert_allclose(rec.estimate_final, res.estimate_final, atol=1e-9, rtol=0)
