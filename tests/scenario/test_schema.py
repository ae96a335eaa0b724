import math

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.scenario import ScenarioError


def test_builtin_scenarios_load():
    assert {"paper", "advection", "three-sources"} <= set(fs.builtin_scenarios())
    sc = fs.load_scenario("paper")
    assert sc.grid.shape == (100, 100)
    np.testing.assert_array_equal(sc.source_positions(), [[20, 30], [80, 70]])
    assert sc.field.diffusion == 0.1 and sc.field.advection == (0.0, 0.0)
    assert sc.robots.count == 4 and sc.robots.start == (10.0, 10.0)
    three = fs.load_scenario("three-sources")
    assert len({s.amplitude for s in three.field.sources}) == 3


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ({"robots.cnt": 4}, "robots.cnt"),
        ({"bogus": 1}, "bogus"),
        ({"robots.count": "four"}, "robots.count"),
        ({"robots.count": 2}, "robots.count"),
        ({"field.diffusion": -0.1}, "field.diffusion"),
        ({"domain.spacing": 0.0}, "domain.spacing"),
        ({"field.dt": 0}, "field.dt"),
        ({"field.dt": math.inf}, "field.dt"),
        ({"field.diffusion": math.nan}, "field.diffusion"),
        ({"field.advection": [0.1, math.nan]}, "field.advection"),
        ({"robots.start": [1.0, 1.0]}, "robots.start"),
        ({"robots.start": [500.0, 10.0]}, "robots.start"),
        ({"domain.boundary": "periodic"}, "domain.boundary"),
        ({"planner.similarity": "sine"}, "planner.similarity"),
        ({"run.steps": 0}, "run.steps"),
        ({"domain.size": [100]}, "domain.size"),
        ({"field.sources": [{"position": [200.0, 10.0]}]}, "field.sources[0].position"),
        ({"field.sources": [{"position": [20.0, 10.0], "wdth": 3}]}, "field.sources[0].wdth"),
        ({"field.sources": [{"amplitude": 3.0}]}, "field.sources[0].position"),
        ({"field.scheme": "central", "field.diffusion": 0.0, "field.advection": [1.0, 0.0]},
         "field.scheme"),
    ],
)
def test_bad_values_raise_one_line_naming_the_key(override, named):
    sc = fs.load_scenario("paper")
    with pytest.raises(ScenarioError) as info:
        sc.with_overrides(override)
    message = str(info.value)
    assert named in message
    assert "\n" not in message


def test_initial_array_from_npy_and_nc(tmp_path):
    sc = fs.load_scenario("paper")
    z = np.random.default_rng(0).random((100, 100))
    np.save(tmp_path / "z.npy", z)
    loaded = fs.load_scenario("paper").with_overrides({"field.initial": str(tmp_path / "z.npy")})
    got = fs.simulate_field(loaded, steps=0)
    np.testing.assert_array_equal(got[1:-1, 1:-1], z[1:-1, 1:-1])
    assert np.all(got[0] == 0) and np.all(got[:, -1] == 0)  # Dirichlet boundary

    import xarray as xr
    xr.Dataset({"concentration": (("x", "y"), z)}).to_netcdf(tmp_path / "z.nc")
    nc = sc.with_overrides({"field.initial": str(tmp_path / "z.nc")})
    np.testing.assert_array_equal(fs.simulate_field(nc, steps=0), got)


@pytest.mark.parametrize("bad", [np.zeros((50, 100)), np.full((100, 100), np.nan)])
def test_bad_initial_array_is_refused(tmp_path, bad):
    np.save(tmp_path / "bad.npy", bad)
    with pytest.raises(ScenarioError, match="field.initial"):
        fs.load_scenario("paper").with_overrides({"field.initial": str(tmp_path / "bad.npy")})


def test_relative_initial_path_resolves_against_the_file(tmp_path):
    np.save(tmp_path / "start.npy", np.ones((20, 20)))
    (tmp_path / "s.toml").write_text(
        'name = "t"\n[domain]\nsize = [20, 20]\n[field]\ninitial = "start.npy"\n'
        "[robots]\nstart = [10.0, 10.0]\n")
    sc = fs.load_scenario(tmp_path / "s.toml")
    assert fs.simulate_field(sc, steps=0)[5, 5] == 1.0


def test_missing_file_and_invalid_toml(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        fs.load_scenario(tmp_path / "nope.toml")
    (tmp_path / "broken.toml").write_text("name = \n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        fs.load_scenario(tmp_path / "broken.toml")


def test_with_overrides_leaves_the_original_alone():
    sc = fs.load_scenario("paper")
    other = sc.with_overrides({"robots.count": 6, "run.seed": 3})
    assert other.robots.count == 6 and other.run.seed == 3
    assert sc.robots.count == 4 and sc.run.seed == 0


def test_failure_step_with_three_robots_is_refused_in_one_line():
    # The runner fails a robot only while more than 3 are active: with 3 the key did nothing.
    sc = fs.load_scenario("paper")
    with pytest.raises(ScenarioError) as info:
        sc.with_overrides({"robots.count": 3, "robots.failure_step": 1})
    assert "robots.failure_step" in str(info.value) and "\n" not in str(info.value)
    assert sc.with_overrides({"robots.count": 3}).robots.failure_step == 0
    assert sc.with_overrides({"robots.count": 4, "robots.failure_step": 1}).robots.count == 4


@pytest.mark.parametrize(
    ("override", "ok"),
    [
        ({"robots.dropout": 1.0}, False),
        ({"robots.dropout": 0.999}, True),
        ({"robots.dropout": 0.0}, True),
        ({"robots.max_speed_ratio": 1.0}, False),
        ({"robots.max_speed_ratio": 0.5}, False),
        ({"robots.max_speed_ratio": 1.001}, True),
        ({"robots.count": 3}, True),
        ({"field.diffusion": 0.0, "estimation.method": "paper"}, True),
        ({"field.diffusion": 0.0}, False),  # plume models log θ
    ],
)
def test_scenario_bounds_at_their_edges(override, ok):
    sc = fs.load_scenario("paper")
    if ok:
        got = sc.with_overrides(override)
        for dotted, value in override.items():
            section, key = dotted.split(".")
            assert getattr(getattr(got, section), key) == (
                tuple(value) if isinstance(value, list) else value)
        return
    with pytest.raises(ScenarioError) as info:
        sc.with_overrides(override)
    assert next(iter(override)) in str(info.value) and "\n" not in str(info.value)


def test_outflow_boundary_is_a_scenario_choice(tmp_path):
    z = np.random.default_rng(0).random((100, 100))
    np.save(tmp_path / "z.npy", z)
    sc = fs.load_scenario("advection").with_overrides(
        {"domain.boundary": "outflow", "field.initial": str(tmp_path / "z.npy")})
    assert sc.domain.boundary == "outflow"
    from fieldseek.truth import make_truth_stepper

    assert make_truth_stepper(sc).boundary == "outflow"
    np.testing.assert_array_equal(fs.simulate_field(sc, steps=0), z)  # walls kept, not zeroed
    after = fs.simulate_field(sc, steps=5)
    assert after.sum() < z.sum() and np.all(after[-1] > 0)  # mass leaves east and north
