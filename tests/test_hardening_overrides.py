"""--set and flags at their edges, and values that used to pass validation and break the run."""

from __future__ import annotations

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.cli.commands import main
from fieldseek.scenario.schema import apply_overrides


def lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def test_a_table_given_for_a_section_is_merged_into_it():
    base = fs.load_scenario("paper")
    sc = fs.load_scenario("paper", {"robots": {"count": 5}})
    assert sc.robots.count == 5
    assert sc.robots.start == base.robots.start and sc.robots.speed == base.robots.speed
    tree = apply_overrides({"a": {"b": {"c": 1, "d": 2}}}, {"a": {"b": {"c": 3}}})
    assert tree == {"a": {"b": {"c": 3, "d": 2}}}
    assert apply_overrides({"a": {"b": 1}}, {"a.b": {"c": 1}}) == {"a": {"b": {"c": 1}}}


def test_set_robots_as_a_table_keeps_the_rest_of_the_section():
    from fieldseek.cli.common import cli_scenario

    base = cli_scenario("paper", ("robots.speed=1.5",))
    sc = cli_scenario("paper", ("robots.speed=1.5", "robots={count=5}"))
    assert (sc.robots.count, sc.robots.speed) == (5, 1.5)
    assert sc.robots.start == base.robots.start and sc.robots.noise_std == base.robots.noise_std


@pytest.mark.parametrize("value", ["5\nrun.seed=3", "5\r\nrun.seed = 3"])
def test_a_set_value_holding_a_line_break_is_refused(tmp_path, capsys, value):
    code = main(["run", "paper", "--out", str(tmp_path / "o"), "--set", f"run.steps={value}"])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "one line" in err
    assert not (tmp_path / "o").exists()


def test_run_takes_one_method(tmp_path, capsys):
    code = main(["run", "paper", "--out", str(tmp_path / "o"), "--method", "plume,enkf"])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "give one method" in err
    assert not (tmp_path / "o").exists()


def test_the_burst_rule_does_not_contradict_itself():
    # 0.9 / (1 - 0.9) is 9.000000000000002: burst_length = 9 meets it
    sc = fs.load_scenario("paper", {"robots.burst_dropout": 0.9, "robots.burst_length": 9.0})
    assert sc.robots.burst_length == 9.0
    with pytest.raises(fs.ScenarioError) as info:
        fs.load_scenario("paper", {"robots.burst_dropout": 0.9, "robots.burst_length": 8.99})
    text = str(info.value)
    needed, got = text.split(">= ")[1].split(" (got ")
    assert float(needed) > float(got.rstrip(")"))  # the numbers shown say why


@pytest.mark.parametrize(("key", "value"), [
    ("estimation.prior_diffusion", 1e300), ("estimation.plume.discrepancy", 1e300),
    ("estimation.enkf.advection_spread", 1e300), ("robots.outlier_scale", 1e300),
    ("robots.stuck_step", 2**63), ("planner.informative.detection", 1e-300),
    ("planner.informative.radii", [1e308]), ("planner.informative.radii", [0.5] * 100),
    ("planner.informative.candidates", 10**8), ("planner.informative.lookahead", 10**9),
])
def test_values_that_used_to_break_the_run_are_refused_naming_the_key(key, value):
    with pytest.raises(fs.ScenarioError, match=rf"^{key.replace('.', chr(92) + '.')} = "):
        fs.load_scenario("paper", {key: value})


def test_grid_relative_sizes_are_refused_naming_the_key():
    with pytest.raises(fs.ScenarioError, match=r"^field\.sources\[0\]\.width = 1e-06: must be "
                                               r"at least 0\.5 x domain\.spacing"):
        fs.load_scenario("paper", {"field.sources": [{"position": [50.0, 50.0],
                                                      "width": 1e-6}]})
    with pytest.raises(fs.ScenarioError, match=r"^planner\.informative\.detection = 0\.5: its "
                                               r"detection cover"):
        fs.load_scenario("paper", {"planner.strategy": "informative",
                                   "planner.informative.detection": 0.5})
    with pytest.raises(fs.ScenarioError, match=r"^estimation\.enkf\.prior_length = 1e\+06: "
                                               r"longer than the domain"):
        fs.load_scenario("paper", {"estimation.method": "enkf",
                                   "estimation.enkf.prior_length": 1e6})


def test_a_method_class_message_names_the_table_key():
    with pytest.raises(fs.ScenarioError, match=r"^estimation\.plume\.width_bounds = \(1\.0, "
                                               r"1\.0\) must be"):
        fs.load_scenario("paper", {"estimation.plume.width_bounds": [1.0, 1.0]})
    with pytest.raises(fs.ScenarioError, match=r"^estimation\.plume\.misfit_low = 30\.0 must "
                                               r"be below misfit_high"):
        fs.load_scenario("paper", {"estimation.plume.misfit_low": 30.0})


@pytest.mark.parametrize(("make", "reason"), [
    (lambda p: np.save(p, np.full((100, 100), 1e300)), "beyond"),
    (lambda p: np.save(p, np.zeros((100, 100), dtype=complex)), "complex"),
    (lambda p: np.save(p, np.zeros((100, 100), dtype="datetime64[s]")), "datetime"),
    (lambda p: np.save(p, np.zeros((3, 3))), "shape"),
])
def test_a_bad_npy_initial_field_is_refused_naming_the_key(tmp_path, make, reason):
    path = tmp_path / "z.npy"
    make(path)
    with pytest.raises(fs.ScenarioError, match=rf"^field\.initial.*{reason}"):
        fs.load_scenario("paper", {"field.initial": str(path)})


def test_a_netcdf_declaring_a_huge_variable_is_refused_before_it_is_read(tmp_path):
    import netCDF4

    path = tmp_path / "huge.nc"
    with netCDF4.Dataset(path, "w") as ds:
        ds.createDimension("x", 200_000)
        ds.createDimension("y", 200_000)
        ds.createVariable("concentration", "f8", ("y", "x"), chunksizes=(1000, 1000))
    assert path.stat().st_size < 1_000_000
    with pytest.raises(fs.ScenarioError, match=r"^field\.initial.*shape \(200000, 200000\)"):
        fs.load_scenario("paper", {"field.initial": str(path)})


@pytest.mark.parametrize("walls", ["neumann", "outflow"])
def test_the_confidence_stop_is_refused_where_the_plume_sigma_is_uncalibrated(walls):
    with pytest.raises(fs.ScenarioError, match=rf"^planner\.confidence = 0\.1: the 'plume' "
                                               rf"mapper's σ is not calibrated with "
                                               rf"domain\.boundary = '{walls}'"):
        fs.load_scenario("paper", {"planner.confidence": 0.1, "domain.boundary": walls})
    from fieldseek.estimation.plume import PlumeMapper

    enkf = fs.load_scenario("paper", {"domain.boundary": walls, "estimation.method": "enkf",
                                      "planner.confidence": 0.1})
    with pytest.raises(fs.ScenarioError, match=r"σ is not calibrated"):  # the object route
        fs.run_episode(enkf, mapper=PlumeMapper(), steps=1)
    assert fs.load_scenario("paper", {"planner.confidence": 0.1}).planner.confidence == 0.1


@pytest.mark.parametrize("method", ["plume", "enkf"])
def test_a_zero_diffusion_is_refused_for_a_mapper_that_works_in_log_theta(method):
    with pytest.raises(fs.ScenarioError, match=rf"^field\.diffusion = 0: the '{method}' mapper "
                                               r"models θ through log θ"):
        fs.load_scenario("paper", {"field.diffusion": 0.0, "estimation.method": method})
    sc = fs.load_scenario("paper", {"field.diffusion": 0.0, "estimation.method": "paper",
                                    "run.steps": 3})
    assert np.isfinite(fs.run_episode(sc).mapping_error).all()


def test_an_outlier_spike_is_bounded():
    with pytest.raises(fs.ScenarioError, match=r"^robots\.outlier_scale = 10000000\.0: must be a "
                                               r"finite number >= 0 and <= 1e\+06$"):
        fs.load_scenario("paper", {"robots.outlier_scale": 1e7})


def test_a_burst_at_its_bound_runs(tmp_path, capsys):
    code = main(["run", "paper", "--out", str(tmp_path / "o"), "--set", "run.steps=3",
                 "--set", "estimation.method=paper", "--set", "robots.burst_dropout=0.9",
                 "--set", "robots.burst_length=9", "--no-animation"])
    assert code == 0, capsys.readouterr().err
