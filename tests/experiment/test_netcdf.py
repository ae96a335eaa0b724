"""The netCDF files as CF and xarray expect: (time, y, x), a time axis, labels, units."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import numpy as np
import pytest
import xarray as xr

import fieldseek as fs
from fieldseek.errors import DataFileError
from fieldseek.experiment.netcdf import snapshots_dataset

#: What cfchecker says of the contract's time coordinate: CF §4.4 wants a reference time
#: ("s since ..."), the contract keeps plain seconds (xarray would turn a reference time into
#: dates and ``sel(time=150.0)`` would no longer work). Nothing else may be reported.
KNOWN_TIME_MESSAGES = ("(4.4): Invalid units and/or reference time",
                       "(4.4.1): Use of the calendar and/or month_lengths attributes")


@pytest.fixture(scope="module")
def result_file(small_scenario, tmp_path_factory):
    res = fs.run_episode(small_scenario, seed=2)
    return res, res.save(tmp_path_factory.mktemp("nc") / "result.nc")


def test_fields_are_on_time_y_x_and_plot_with_x_across(result_file):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res, path = result_file
    with xr.open_dataset(path) as ds:
        t = float(ds.time[2])
        frame = ds.truth_snapshots.sel(time=t)
        assert frame.dims == ("y", "x")
        # the value at (x=15, y=18) is the in-memory field's [i, j] = (15, 18)
        i, j = 15, 18
        got = float(ds.truth_snapshots.sel(time=t, x=i * 1.0, y=j * 1.0))
        assert got == res.truth_snapshots[2, i, j]
        assert t == res.snapshot_steps[2] * res.dt
        fig, ax = plt.subplots()
        frame.plot(ax=ax)
        assert ax.get_xlabel().startswith("x") and ax.get_ylabel().startswith("y")
        plt.close(fig)
        np.testing.assert_array_equal(ds.center.sel(xy="x").values, res.center[:, 0])
        np.testing.assert_array_equal(ds.robots.sel(xy="y").values, res.robots[..., 1])


def test_every_coordinate_has_units_and_time_is_a_cf_time_axis(result_file):
    _, path = result_file
    with xr.open_dataset(path) as ds:
        for name, coord in ds.coords.items():
            if coord.dtype.kind in "USO":  # the labels of xy
                continue
            assert "units" in coord.attrs, name
        assert ds.time.attrs == {"units": "s", "long_name": "simulation time",
                                 "standard_name": "time", "axis": "T"}
        assert ds.x.attrs["axis"] == "X" and ds.y.attrs["axis"] == "Y"
        assert list(ds.xy.values) == ["x", "y"]


def test_field_nc_and_result_nc_share_one_naming(result_file, small_scenario, tmp_path):
    res, path = result_file
    frames = fs.simulate_field(small_scenario, 40, record_every=20)
    field = snapshots_dataset(small_scenario.grid, np.array([0.0, 20.0, 40.0]),
                              {"concentration": frames}, {})
    with xr.open_dataset(path) as ds:
        assert field.concentration.dims == ds.truth_snapshots.dims == ("time", "y", "x")
        for name in ("x", "y", "time"):
            assert field[name].attrs == ds[name].attrs, name
        # a simulated field at step 40 is the run's truth there (same scenario, no robots),
        # to the snapshots' precision (run.precision: float32 by default)
        snap = ds.truth_snapshots.sel(time=40.0).values
        np.testing.assert_array_equal(field.concentration.sel(time=40.0).values.astype(snap.dtype),
                                      snap)


def test_a_field_file_is_not_a_result(small_scenario, tmp_path):
    from fieldseek.experiment.netcdf import save_dataset

    frames = fs.simulate_field(small_scenario, 10, record_every=10)
    path = save_dataset(snapshots_dataset(small_scenario.grid, np.array([0.0, 10.0]),
                                          {"concentration": frames}, {}), tmp_path / "field.nc")
    with pytest.raises(DataFileError, match=r"field\.nc: .*field file of `fieldseek simulate`"):
        fs.EpisodeResult.load(path)
    (tmp_path / "junk.nc").write_text("not netcdf")
    with pytest.raises(DataFileError, match="junk.nc: cannot be read as netCDF"):
        fs.EpisodeResult.load(tmp_path / "junk.nc")
    with pytest.raises(DataFileError, match="not a regular file"):
        fs.EpisodeResult.load(tmp_path)


def test_an_old_layout_is_refused_naming_the_variable(result_file, tmp_path):
    _, path = result_file
    with xr.open_dataset(path) as ds:
        old = ds.load().transpose("step", "xy", "robot", "time", "x", "y", ...)
    old.to_netcdf(tmp_path / "old.nc")
    with pytest.raises(DataFileError, match=r"old\.nc: variable 'truth_snapshots' is on "
                                            r"\('time', 'x', 'y'\)"):
        fs.EpisodeResult.load(tmp_path / "old.nc")


def test_float32_stacks_and_a_missing_std_stack_round_trip(result_file, tmp_path):
    res, _ = result_file
    small = dataclasses.replace(res, truth_snapshots=res.truth_snapshots.astype(np.float32),
                                estimate_snapshots=res.estimate_snapshots.astype(np.float32),
                                std_snapshots=None)
    back = fs.EpisodeResult.load(small.save(tmp_path / "f32.nc"))
    assert back.truth_snapshots.dtype == np.float32 and back.std_snapshots is None
    np.testing.assert_array_equal(back.estimate_snapshots, small.estimate_snapshots)
    assert back.truth_snapshots.flags.c_contiguous


def test_cf_xarray_finds_the_axes(result_file):
    cf_xarray = pytest.importorskip("cf_xarray")
    del cf_xarray
    _, path = result_file
    with xr.open_dataset(path) as ds:
        axes = ds.cf.axes
        assert axes["T"] == ["time"] and axes["X"] == ["x"] and axes["Y"] == ["y"]


def test_cfchecks_reports_nothing_but_the_contract_s_time_units(result_file):
    exe = shutil.which("cfchecks")
    if exe is None:
        pytest.skip("cfchecks (pip package cfchecker) is not installed")
    _, path = result_file
    out = subprocess.run([exe, str(path)], capture_output=True, text=True, timeout=300).stdout
    counts = re.search(r"ERRORS detected: (\d+).*WARNINGS given: (\d+)", out, re.S)
    assert counts is not None, out[-2000:]
    reported = [line for line in out.splitlines() if line.startswith(("ERROR:", "WARN:"))]
    unexpected = [line for line in reported if not any(m in line for m in KNOWN_TIME_MESSAGES)]
    assert unexpected == [], unexpected
    assert int(counts[1]) + int(counts[2]) == len(reported) <= len(KNOWN_TIME_MESSAGES)
