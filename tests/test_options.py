"""A method's options are the fields of its dataclass: one route from a file or a flag to it."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.checks import integer, real
from fieldseek.cli import main
from fieldseek.estimation.paper import PaperMapper
from fieldseek.options import check_fields, option, shared
from fieldseek.planning import registry
from fieldseek.planning.base import Command
from fieldseek.planning.seeking import SeekParams
from fieldseek.registry import Registry


@dataclass(frozen=True)
class Circler:
    """A plugin strategy: drives in a circle of its own options' making."""

    speed_share: float = option(0.5, real(0.0, strict=True, hi=1.0), "share of v_c")
    turns: int = option(2, integer(1, 100), "turns before it stops")
    wobble: float = 0.0  # a plain field: its check comes from its type
    seek: SeekParams = shared(SeekParams)
    name: str = "circler"

    def __post_init__(self) -> None:
        check_fields(self)

    def init(self, ctx, rng):
        return 0

    def step(self, state, obs, ctx, rng):
        angle = 0.1 * state
        v = self.speed_share * ctx.speed * np.array([np.cos(angle), np.sin(angle)])
        return state + 1, Command(velocity=v, mode="circle")


@pytest.fixture
def circler(monkeypatch):
    monkeypatch.setattr(registry.STRATEGIES, "_methods", dict(registry.STRATEGIES._table()))
    fs.register_strategy("circler", Circler)
    return Circler


TINY = """
name = "tiny"
[domain]
size = [30, 30]
[[field.sources]]
position = [12.0, 20.0]
[robots]
start = [6.0, 6.0]
[planner]
strategy = "circler"
window = 9
[planner.circler]
speed_share = 0.25
wobble = 1.5
[estimation]
method = "paper"
[run]
steps = 20
"""


def test_a_plugin_class_takes_its_options_from_its_table_and_the_shared_keys(circler, tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    sc = fs.load_scenario(path)
    p = sc.planner.planner
    assert isinstance(p, Circler)
    assert (p.speed_share, p.turns, p.wobble, p.seek.window) == (0.25, 2, 1.5, 9)
    again = sc.with_overrides({"planner.circler.turns": 7})
    assert again.planner.planner.turns == 7 and again.planner.planner.speed_share == 0.25
    with pytest.raises(fs.ScenarioError, match=r"^planner\.circler\.spin: unknown key \(known: "
                                               r"speed_share, turns, wobble\)$"):
        sc.with_overrides({"planner.circler.spin": 1})
    with pytest.raises(fs.ScenarioError, match=r"^planner\.circler\.speed_share = 2: must be a "
                                               r"finite number >= 1e-12 and <= 1$"):
        sc.with_overrides({"planner.circler.speed_share": 2})
    with pytest.raises(fs.ScenarioError, match=r"^planner\.circler\.wobble = 'x': must be a "
                                               r"finite number >= -1e\+12 and <= 1e\+12$"):
        sc.with_overrides({"planner.circler.wobble": "x"})
    with pytest.raises(fs.ScenarioError, match=r"^Circler\.turns = 0: must be an integer"):
        Circler(turns=0)  # built in Python: held to the same range
    assert fs.run_episode(sc, seed=0).strategy == "circler"


def test_a_plugin_option_set_on_the_command_line(circler, tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    out = tmp_path / "o"
    assert main(["run", str(path), "--set", "planner.circler.turns=3", "--no-animation",
                 "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["strategy"] == "circler"
    capsys.readouterr()
    assert main(["run", str(path), "--set", "planner.circler.turns=0", "--no-animation",
                 "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "planner.circler.turns = 0" in err[0]
    assert not (tmp_path / "bad").exists()


def test_numpy_scalars_and_arrays_pass_as_the_numbers_they_hold():
    sc = fs.load_scenario("paper").with_overrides({
        "robots.count": np.int64(5), "field.advection": np.array([0.1, 0.0]),
        "planner.informative.radii": np.array([0.5, 1.0]), "planner.stop_at_declared": np.True_})
    assert sc.robots.count == 5 and isinstance(sc.robots.count, int)
    assert sc.field.advection == (0.1, 0.0)


def test_a_registry_refuses_what_is_neither_a_class_nor_a_factory():
    reg = Registry("strategy", "strategies", "planner", dict)
    with pytest.raises(ValueError, match="name must be a string of letters"):
        reg.register("", Circler)
    with pytest.raises(ValueError, match="a method class or a factory"):
        reg.register("x", 5)
    reg.register("circler", Circler)
    assert set(reg.options("circler")) == {"speed_share", "turns", "wobble"}


@dataclass(frozen=True)
class Scaled(PaperMapper):
    """A plugin mapper: the paper's map times a factor of its own options."""

    factor: float = option(1.0, real(0.0, strict=True, hi=10.0), "map scale")
    name: str = "scaled"

    def update(self, state, readings, ctx):
        state = super().update(state, readings, ctx)
        state.mean *= self.factor
        return state


def test_a_plugin_mapper_class_takes_its_options_from_its_table(monkeypatch, small_scenario):
    from fieldseek.estimation.registry import MAPPERS

    monkeypatch.setattr(MAPPERS, "_methods", dict(MAPPERS._table()))
    fs.register_mapper("scaled", Scaled)
    sc = small_scenario.with_overrides({"estimation.method": "scaled",
                                        "estimation.scaled.factor": 0.5,
                                        "estimation.scaled.fill": "interpolate"})
    m = sc.estimation.mapper
    assert isinstance(m, Scaled) and (m.factor, m.fill) == (0.5, "interpolate")
    assert m.fused_fill() is None  # its own update: driven through it, not the fused fill
    with pytest.raises(fs.ScenarioError, match=r"^estimation\.scaled\.gain: unknown key "
                                               r"\(known: fill, factor\)$"):
        small_scenario.with_overrides({"estimation.method": "scaled",
                                       "estimation.scaled.gain": 2})
    res = fs.run_episode(sc, seed=0, steps=5)
    assert res.estimation_method == "scaled"
