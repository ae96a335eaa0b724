"""The field keys that bring the world's truths in: late and stopping sources, θ(x, y),
v(x, y) and v(t), and a replayed truth, each refused in one line when it cannot be used."""

import numpy as np
import pytest
import xarray as xr

import fieldseek as fs
from fieldseek.cli.commands import main
from fieldseek.scenario import ScenarioError

SMALL = {"domain.size": [30, 24], "robots.start": [8.0, 8.0], "robots.formation_radius": 2.0,
         "field.sources": [{"position": [15.0, 12.0], "width": 3.0}], "run.steps": 12,
         "estimation.method": "paper"}


def _small(**more):
    return fs.load_scenario("paper").with_overrides({**SMALL, **more})


def _truth_file(path, times, nx=30, ny=24, spacing=1.0, dims=("time", "y", "x")):
    x, y = np.arange(nx) * spacing, np.arange(ny) * spacing
    frames = np.exp(-((x[None, :] - 12.0) ** 2 + (y[:, None] - 10.0) ** 2) / 20.0)
    stack = np.stack([frames * (1.0 + 0.1 * t) for t in times])
    xr.Dataset({"concentration": (dims, stack)},
               coords={"time": ("time", np.asarray(times, float), {"units": "s"}),
                       "x": x, "y": y}).to_netcdf(path)
    return path


def test_a_theta_file_is_used_by_the_truth_and_its_mean_by_the_mappers(tmp_path):
    theta = np.full((30, 24), 0.05)
    theta[15:] = 0.25
    np.save(tmp_path / "theta.npy", theta)
    sc = _small(**{"field.diffusion": str(tmp_path / "theta.npy")})
    assert sc.field.diffusion == pytest.approx(theta.mean())
    assert type(sc.truth_stepper()).__name__ == "VariableStepper"
    res = fs.run_episode(sc)
    assert res.diffusion_estimate[-1] == pytest.approx(theta.mean())
    plain = fs.run_episode(_small(**{"field.diffusion": float(theta.mean())}))
    assert not np.allclose(res.truth_final, plain.truth_final)  # θ(x, y) is not its mean


def test_a_wind_table_turns_the_wind_and_the_mappers_take_v_at_zero():
    sc = _small(**{"field.advection": [[0.0, 0.2, 0.0], [6.0, 0.0, 0.2]]})
    assert sc.field.advection == (0.2, 0.0)
    stepper = sc.truth_stepper()
    z = sc.initial_field()
    stepper.advance(z, 12)
    x, y = sc.grid.coordinates()
    cx, cy = (z * x[:, None]).sum() / z.sum(), (z * y[None, :]).sum() / z.sum()
    # ∫vx dt = 0.6 (0.2 -> 0 over [0, 6]), ∫vy dt = 0.6 + 1.2 = 1.8 over 12 time units
    assert cx == pytest.approx(15.6, abs=0.1) and cy == pytest.approx(13.8, abs=0.15)


def test_a_wind_file_of_two_components(tmp_path):
    wind = np.zeros((2, 30, 24))
    wind[0] = 0.2
    np.save(tmp_path / "v.npy", wind)
    sc = _small(**{"field.advection": str(tmp_path / "v.npy")})
    assert sc.field.advection == pytest.approx((0.2, 0.0))
    np.save(tmp_path / "v1.npy", wind[0])
    with pytest.raises(ScenarioError, match=r"^field.advection = .*v1.npy.*shape"):
        _small(**{"field.advection": str(tmp_path / "v1.npy")})


def test_a_varying_field_with_another_scheme_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="field.scheme = 'lax-wendroff'.*upwind"):
        _small(**{"field.advection": [[0.0, 0.2, 0.0], [6.0, 0.0, 0.2]],
                  "field.scheme": "lax-wendroff"})


@pytest.mark.parametrize(("override", "named"), [
    ({"field.advection": [[0.0, 0.1, 0.0], [0.0, 0.2, 0.0]]}, "field.advection"),
    ({"field.advection": [[0.0, 0.1]] * 3}, "field.advection"),
    ({"field.advection": [[0.0, 0.1, 0.0]] * 10_001}, "field.advection"),
    ({"field.diffusion": "theta.txt"}, "field.diffusion"),
    ({"field.truth": "truth.npy"}, "field.truth"),
    ({"field.sources": [{"position": [15.0, 12.0], "start": 1e13}]}, "field.sources[0].start"),
    ({"field.sources": [{"position": [15.0, 12.0], "start": 5.0, "stop": 5.0}]},
     "field.sources[0].stop"),
])
def test_bad_values_are_refused_naming_the_key(override, named):
    with pytest.raises(ScenarioError) as info:
        _small(**override)
    assert str(info.value).startswith(named) and "\n" not in str(info.value)


def test_a_time_dimension_in_a_one_frame_file_is_refused(tmp_path):
    path = _truth_file(tmp_path / "frames.nc", [0.0])
    for key in ("field.initial", "field.diffusion"):
        with pytest.raises(ScenarioError, match=f"^{key} = .*frames.nc.*time dimension"):
            _small(**{key: str(path)})


def test_a_replayed_truth_runs_and_its_source_metrics_are_unknown(tmp_path):
    path = _truth_file(tmp_path / "truth.nc", [0.0, 6.0, 12.0])
    sc = _small(**{"field.sources": [], "field.truth": str(path)})
    res = fs.run_episode(sc)
    x, y = sc.grid.coordinates()
    blob = np.exp(-((x[:, None] - 12.0) ** 2 + (y[None, :] - 10.0) ** 2) / 20.0)
    np.testing.assert_allclose(res.truth_final, blob * 2.2, atol=1e-12)
    summary = res.summary()
    assert summary["source_errors"] is None and summary["true_sources_found"] is None
    import json
    json.dumps(summary, allow_nan=False)


def test_a_truth_that_does_not_cover_is_refused_in_one_line(tmp_path, capsys):
    short = _truth_file(tmp_path / "short.nc", [0.0, 6.0])
    with pytest.raises(ScenarioError, match="^field.truth = .*short.nc.*times"):
        _small(**{"field.sources": [], "field.truth": str(short)})
    small = _truth_file(tmp_path / "small.nc", [0.0, 20.0], nx=20)
    with pytest.raises(ScenarioError, match="^field.truth = .*small.nc.*grid does not cover"):
        _small(**{"field.sources": [], "field.truth": str(small)})
    with pytest.raises(ScenarioError, match="^field.sources: the truth is replayed"):
        _small(**{"field.truth": str(small)})
    code = main(["run", "paper", "--set", "field.sources=[]", "--set",
                 f"field.truth='{short}'", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "short.nc" in err[0]
    assert not (tmp_path / "out").exists()


def test_a_source_switched_on_late_adds_nothing_before_its_start():
    sc = _small(**{"field.sources": [{"position": [15.0, 12.0], "width": 3.0,
                                      "amplitude": 0.0, "emission": 1.0, "start": 5.0}]})
    res = fs.run_episode(sc, steps=12)
    assert np.all(res.truth_snapshots[0] == 0.0) and res.truth_final.sum() > 0.0


@pytest.mark.parametrize(("name", "kind"), [("switch-on", "ScheduledStepper"),
                                            ("theta-map", "VariableStepper"),
                                            ("wind-map", "VariableStepper"),
                                            ("turning-wind", "VariableStepper"),
                                            ("replayed-truth", "ReplayStepper")])
def test_the_field_examples_parse_and_step(name, kind):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.toml"
    sc = fs.load_scenario(path)
    stepper = sc.truth_stepper()
    z = sc.initial_field()
    stepper.advance(z, 3)
    assert type(stepper).__name__ == kind and np.all(np.isfinite(z))


@pytest.mark.slow
def test_a_simulated_run_replayed_as_the_truth_is_the_same_field(tmp_path):
    sets = {**SMALL, "field.advection": [[0.0, 0.2, 0.0], [6.0, 0.0, 0.2]]}
    args = [a for key, value in sets.items()
            for a in ("--set", f"{key}={_toml(value)}")]
    assert main(["simulate", "paper", *args, "--out", str(tmp_path / "sim"), "--steps", "12",
                 "--every", "4"]) == 0
    replay = _small(**{"field.sources": [], "field.truth": str(tmp_path / "sim" / "field.nc")})
    z = replay.initial_field()
    replay.truth_stepper().advance(z, 10)  # between the frames at 8 and 12: interpolated
    sc = _small(**{"field.advection": sets["field.advection"]})
    at8, at12 = fs.simulate_field(sc, 8), fs.simulate_field(sc, 12)
    np.testing.assert_allclose(z, 0.5 * (at8 + at12), rtol=0, atol=1e-12)


def _toml(value):
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return "[" + ", ".join("{" + ", ".join(f"{k} = {_toml(v)}" for k, v in d.items()) + "}"
                               for d in value) + "]"
    return repr(value).replace("'", '"')
