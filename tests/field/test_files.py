"""Field files: one frame refused with a time dimension, sizes bounded, values finite."""

import numpy as np
import pytest
import xarray as xr

from fieldseek.field.files import FieldFileError, read_frame, read_trajectory, read_vector_frame

SHAPE = (6, 4)


def _nc(path, dims, values, name="concentration", **coords):
    xr.Dataset({name: (dims, values)}, coords=coords).to_netcdf(path)
    return path


def test_a_netcdf_frame_on_y_x_is_read_transposed(tmp_path):
    z = np.arange(24.0).reshape(SHAPE)
    path = _nc(tmp_path / "f.nc", ("y", "x"), z.T)
    np.testing.assert_array_equal(read_frame(path, SHAPE), z)
    np.save(tmp_path / "f.npy", z)
    np.testing.assert_array_equal(read_frame(tmp_path / "f.npy", SHAPE), z)


def test_a_time_dimension_where_one_frame_is_expected_is_refused(tmp_path):
    one = _nc(tmp_path / "one.nc", ("time", "y", "x"), np.zeros((1, 4, 6)))
    with pytest.raises(FieldFileError, match="time dimension"):
        read_frame(one, SHAPE)


@pytest.mark.parametrize(("values", "match"), [(np.full(SHAPE, np.nan), "NaN or inf"),
                                               (np.zeros((3, 3)), "shape"),
                                               (np.full(SHAPE, "a"), "not real numbers")])
def test_bad_values_are_refused(tmp_path, values, match):
    np.save(tmp_path / "bad.npy", values)
    with pytest.raises(FieldFileError, match=match):
        read_frame(tmp_path / "bad.npy", SHAPE)


def test_a_file_far_larger_than_its_frame_or_not_regular_is_refused(tmp_path):
    np.save(tmp_path / "big.npy", np.zeros((400, 400)))
    with pytest.raises(FieldFileError, match="more than the"):
        read_frame(tmp_path / "big.npy", SHAPE)
    (tmp_path / "dir.npy").mkdir()
    with pytest.raises(FieldFileError, match="not a regular file"):
        read_frame(tmp_path / "dir.npy", SHAPE)


def test_a_wind_file_has_two_components(tmp_path):
    v = np.stack([np.ones(SHAPE), -np.ones(SHAPE)])
    ds = xr.Dataset({"vx": (("y", "x"), v[0].T), "vy": (("y", "x"), v[1].T)})
    ds.to_netcdf(tmp_path / "w.nc")
    np.testing.assert_array_equal(read_vector_frame(tmp_path / "w.nc", SHAPE), v)
    _nc(tmp_path / "one.nc", ("y", "x"), v[0].T, name="vx")
    with pytest.raises(FieldFileError, match="no wind components"):
        read_vector_frame(tmp_path / "one.nc", SHAPE)


def test_a_trajectory_is_read_as_time_x_y(tmp_path):
    frames = np.random.default_rng(0).random((3, 4, 6))  # (time, y, x)
    path = _nc(tmp_path / "t.nc", ("time", "y", "x"), frames, time=[0.0, 1.0, 2.5],
               x=np.arange(6.0), y=np.arange(4.0))
    traj = read_trajectory(path)
    np.testing.assert_array_equal(traj.frames, frames.transpose(0, 2, 1))
    np.testing.assert_array_equal(traj.times, [0.0, 1.0, 2.5])
    _nc(tmp_path / "back.nc", ("time", "y", "x"), frames, time=[0.0, 2.0, 1.0],
        x=np.arange(6.0), y=np.arange(4.0))
    with pytest.raises(FieldFileError, match="strictly increasing"):
        read_trajectory(tmp_path / "back.nc")
