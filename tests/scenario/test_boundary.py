"""Scenario input at the boundary: unreadable files, absurd magnitudes, seeds and grid sizes."""

import pickle

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.cli.commands import main
from fieldseek.scenario import MAX_SEED, ScenarioError

SOURCE = [20.0, 30.0]


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ({"field.sources": [{"position": SOURCE, "amplitude": 1e300}]},
         "field.sources[0].amplitude"),
        ({"field.sources": [{"position": SOURCE, "emission": 1e308}]},
         "field.sources[0].emission"),
        ({"robots.noise_std": 1e300}, "robots.noise_std"),
        ({"run.seed": 2**63}, "run.seed"),
        ({"run.seed": 10**23}, "run.seed"),
        ({"domain.size": [200_000, 10]}, "domain.size"),
        ({"domain.size": [20_000, 20_000]}, "domain.size"),
        ({"domain.spacing": 1e300}, "domain.spacing"),
        ({"robots.sensing": "footprint", "robots.footprint_half_width": 1e300},
         "robots.footprint_half_width"),
        ({"robots.count": 10**6}, "robots.count"),
        ({"planner.candidates": 10**9}, "planner.candidates"),
    ],
)
def test_absurd_values_are_refused_with_one_line_naming_the_key(override, named):
    with pytest.raises(ScenarioError) as info:
        fs.load_scenario("paper").with_overrides(override)
    assert named in str(info.value) and "\n" not in str(info.value)


def test_values_at_the_bounds_are_accepted():
    sc = fs.load_scenario("paper").with_overrides({
        "field.sources": [{"position": SOURCE, "amplitude": 1e12, "emission": 1e12}],
        "robots.noise_std": 1e6, "run.seed": MAX_SEED})
    assert sc.run.seed == 2**63 - 1 and sc.field.sources[0].emission == 1e12


def test_large_magnitudes_at_the_bounds_run_finite():
    sc = fs.load_scenario("paper").with_overrides({
        "domain.size": [30, 30], "robots.start": [8.0, 8.0],
        "field.sources": [{"position": [15.0, 15.0], "amplitude": 1e12, "emission": 1e12}],
        "robots.noise_std": 1e6, "run.steps": 5})
    res = fs.run_episode(sc)
    for name in ("mapping_error", "value_estimate", "center", "truth_final", "estimate_final"):
        assert np.all(np.isfinite(getattr(res, name))), name


@pytest.mark.parametrize("override", [{"field.diffusion": 2000.0},
                                      {"field.advection": [50.0, -50.0]},
                                      {"field.dt": 1e4}])
def test_strong_coefficients_substep_and_stay_finite(override):
    """Legitimate scenarios: below the 10 000-substep cap they run, and stay finite."""
    sc = fs.load_scenario("paper").with_overrides({
        "domain.size": [20, 20], "robots.start": [8.0, 8.0], "robots.formation_radius": 2.0,
        "field.sources": [{"position": [10.0, 10.0], "width": 3.0}], "run.steps": 2,
        **override})
    res = fs.run_episode(sc)
    assert np.all(np.isfinite(res.truth_final)) and np.all(np.isfinite(res.mapping_error))


def test_a_scenario_needing_too_many_substeps_is_refused():
    with pytest.raises(ScenarioError, match="field.dt"):
        fs.load_scenario("paper").with_overrides({"field.diffusion": 5000.0})


def test_a_binary_scenario_file_is_one_line_naming_it(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00\x01name = 'x'\n")
    with pytest.raises(ScenarioError) as info:
        fs.load_scenario(path)
    assert str(path) in str(info.value) and "UTF-8" in str(info.value)


def test_an_unreadable_scenario_file_is_one_line_naming_it():
    with pytest.raises(ScenarioError) as info:
        fs.load_scenario("/proc/self/mem")
    assert "/proc/self/mem" in str(info.value) and "unreadable" in str(info.value)


def _pickled_npy(path):
    with open(path, "wb") as fh:
        pickle.dump(np.zeros((100, 100)), fh)


def _text_npy(path):
    path.write_text("0 1 2\n3 4 5\n")


def _pickle_named_nc(path):
    with open(path, "wb") as fh:
        pickle.dump({"concentration": np.zeros((100, 100))}, fh)


def _object_npy(path):
    np.save(path, np.array([[{"a": 1}] * 100] * 100, dtype=object), allow_pickle=True)


def _strings_npy(path):
    np.save(path, np.full((100, 100), "x"))


@pytest.mark.parametrize(("name", "make"), [("pickled.npy", _pickled_npy),
                                            ("text.npy", _text_npy),
                                            ("pickle.nc", _pickle_named_nc),
                                            ("object.npy", _object_npy),
                                            ("strings.npy", _strings_npy)])
def test_an_unreadable_initial_array_is_one_line_naming_field_initial(tmp_path, name, make):
    make(tmp_path / name)
    with pytest.raises(ScenarioError) as info:
        fs.load_scenario("paper").with_overrides({"field.initial": str(tmp_path / name)})
    message = str(info.value)
    assert message.startswith("field.initial = ") and name in message and "\n" not in message


def test_cli_binary_scenario_and_pickled_initial_exit_2_with_one_line(tmp_path, capsys):
    binary = tmp_path / "b.toml"
    binary.write_bytes(bytes(range(256)))
    _pickled_npy(tmp_path / "start.npy")
    pickled = tmp_path / "p.toml"
    pickled.write_text('name = "p"\n[field]\ninitial = "start.npy"\n')
    for path, named in ((binary, "b.toml"), (pickled, "field.initial")):
        code = main(["run", str(path), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and named in err, err
    assert not (tmp_path / "out").exists()
