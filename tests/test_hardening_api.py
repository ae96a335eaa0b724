"""The Python API at its edges: seeds, protocols, registrations, plugins, a plugin's outputs."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.cli.commands import main
from fieldseek.errors import EpisodeError
from fieldseek.estimation.registry import MAPPERS
from fieldseek.planning import registry
from fieldseek.plugins import EntryPointGroup, PluginError, load_plugins
from fieldseek.registry import Registry

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_plugins import installed_package  # noqa: E402

SMALL = {"domain.size": [30, 30], "field.sources": [{"position": [15.0, 15.0]}],
         "robots.start": [6.0, 6.0], "run.steps": 6, "run.record_every": 2,
         "estimation.method": "paper"}


@pytest.fixture
def small():
    return fs.load_scenario("paper", SMALL)


@pytest.mark.parametrize("seed", [2**63, -1, 2.5, "3", True])
def test_a_seed_outside_what_numpy_and_netcdf_store_is_refused(small, seed):
    with pytest.raises(fs.ScenarioError, match=r"^run\.seed = .*: must be an integer >= 0 and "
                                               r"<= 9223372036854775807$"):
        fs.run_episode(small, seed=seed)


def test_the_largest_seed_runs_and_is_saved(small, tmp_path):
    res = fs.run_episode(small, seed=2**63 - 1, steps=2)
    again = fs.EpisodeResult.load(res.save(tmp_path / "r.nc"))
    assert again.seed == 2**63 - 1


def test_an_object_that_is_not_a_planner_or_a_mapper_is_a_type_error(small):
    with pytest.raises(TypeError, match=r"^planner=object object: not a fieldseek\.planning\."
                                        r"base\.Planner \(it lacks name, init, step\)$"):
        fs.run_episode(small, planner=object())
    with pytest.raises(TypeError, match=r"mapper=int object: not a .*Mapper"):
        fs.run_episode(small, mapper=5)


@pytest.mark.parametrize("name", [5, "", "a.b", "has space", "1st", None])
def test_a_method_name_must_be_identifier_like(name):
    reg = Registry("strategy", "strategies", "planner", dict)
    with pytest.raises(ValueError, match="name must be a string of letters"):
        reg.register(name, lambda options: None)


def test_a_built_in_is_not_replaced_silently(monkeypatch):
    monkeypatch.setattr(MAPPERS, "_methods", dict(MAPPERS._table()))
    before = MAPPERS.get("plume")
    with pytest.raises(ValueError, match=r"'plume' is a built-in .*replace=True"):
        fs.register_mapper("plume", lambda options: None)
    assert MAPPERS.get("plume") is before
    replacement = lambda options: None  # noqa: E731
    fs.register_mapper("plume", replacement, replace=True)
    assert MAPPERS.get("plume") is replacement
    monkeypatch.setattr(registry.STRATEGIES, "_methods", dict(registry.STRATEGIES._table()))
    with pytest.raises(ValueError, match="'proposed' is a built-in"):
        fs.register_strategy("proposed", lambda options: None)
    fs.register_strategy("mine-1", lambda options: None)
    fs.register_strategy("mine-1", lambda options: None)  # a user's own name: re-registered


def test_two_distributions_declaring_one_entry_point_are_refused_naming_both(tmp_path,
                                                                             monkeypatch):
    installed_package(tmp_path / "a", "first_plugin", "twice")
    installed_package(tmp_path / "b", "second_plugin", "twice")
    monkeypatch.syspath_prepend(str(tmp_path / "a"))
    monkeypatch.syspath_prepend(str(tmp_path / "b"))
    with pytest.raises(PluginError, match=r"'twice' .* two distributions, '(first|second)"
                                          r"_plugin' and '(first|second)_plugin'"):
        EntryPointGroup("fieldseek.planners").load("twice")


def test_a_plugin_that_calls_sys_exit_at_import_is_one_line_exit_2(tmp_path, monkeypatch,
                                                                   capsys):
    (tmp_path / "quits_plugin.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(PluginError, match=r"quits_plugin: cannot be imported \(it called "
                                          r"sys\.exit\(3\) on import\)"):
        load_plugins(["quits_plugin"])
    sys.modules.pop("quits_plugin", None)
    code = main(["run", "paper", "--out", str(tmp_path / "o"), "--plugin", "quits_plugin"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "quits_plugin" in err
    assert not (tmp_path / "o").exists()


@dataclass
class _State:
    mean: np.ndarray
    std: np.ndarray
    diffusion: float
    advection: np.ndarray
    sources: np.ndarray


@dataclass(frozen=True)
class OddMapper:
    """A plugin mapper reporting what it is told to (σ, θ, v)."""

    sigma: float = 1.0
    theta: float = 0.1
    wind: float = 0.0
    name: str = "odd"

    def init(self, ctx, rng):
        shape = ctx.grid.shape
        return _State(np.zeros(shape), np.full(shape, self.sigma), self.theta,
                      np.array([self.wind, 0.0]), np.zeros((0, 2)))

    def update(self, state, readings, ctx):
        return state

    def forecast(self, state, ctx):
        return state


def test_a_plugin_mappers_outputs_are_held_to_a_built_ins_rules(small):
    res = fs.run_episode(small, mapper=OddMapper())
    assert np.isfinite(res.mapping_error).all()
    for bad, what in ((OddMapper(sigma=-1.0), "a σ map"), (OddMapper(sigma=np.inf), "a σ map"),
                      (OddMapper(sigma=np.nan), "a σ map"), (OddMapper(theta=np.nan), "θ = nan"),
                      (OddMapper(theta=-0.1), "θ = -0.1"),
                      (OddMapper(wind=np.inf), r"θ = 0.1, v = \[inf, 0\]")):
        with pytest.raises(EpisodeError, match=rf"^mapper 'odd' reported {what}"):
            fs.run_episode(small, mapper=bad)


def test_load_refuses_a_field_file_and_a_result_no_run_could_write(small, tmp_path, capsys):
    field = tmp_path / "sim"
    assert main(["simulate", "paper", "--steps", "2", "--out", str(field)]) == 0
    capsys.readouterr()
    with pytest.raises(ValueError, match=r"field\.nc: not an episode result.*simulate"):
        fs.EpisodeResult.load(field / "field.nc")
    import xarray as xr

    path = fs.run_episode(small, steps=2).save(tmp_path / "r.nc")
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    bad = ds.copy()
    bad.attrs["seed"] = -1
    bad.to_netcdf(tmp_path / "neg.nc")
    with pytest.raises(ValueError, match=r"neg\.nc: seed = -1"):
        fs.EpisodeResult.load(tmp_path / "neg.nc")
    bad = ds.copy()
    bad["mapping_error"].values[1] = np.nan
    bad.to_netcdf(tmp_path / "nan.nc")
    with pytest.raises(ValueError, match=r"nan\.nc: mapping_error holds NaN"):
        fs.EpisodeResult.load(tmp_path / "nan.nc")


def test_load_refuses_what_is_not_a_regular_file(tmp_path):
    import os

    os.mkfifo(tmp_path / "r.nc")
    for path in (tmp_path / "r.nc", "/dev/zero", tmp_path):
        with pytest.raises(ValueError, match="not a regular file"):
            fs.EpisodeResult.load(path)
