"""Planner plugins: an installed entry point, and --plugin MODULE, in the driver and in workers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fieldseek.cli.commands import main
from fieldseek.planning import registry
from fieldseek.plugins import EntryPointGroup, load_plugins
from fieldseek.registry import Registry

SRC = Path(__file__).resolve().parent.parent / "src"

#: A planner that never moves: its episodes have a path length of zero.
STILL = textwrap.dedent('''
    """A plugin planner that holds the formation still."""
    from dataclasses import dataclass

    import numpy as np

    from fieldseek.planning.base import Command


    @dataclass(frozen=True)
    class Still:
        name: str = "{name}"

        def init(self, ctx, rng):
            return None

        def step(self, state, obs, ctx, rng):
            return state, Command(velocity=np.zeros(2), mode="still")


    def factory(options):
        return Still()
''')

TINY = textwrap.dedent("""
    name = "tiny"
    [domain]
    size = [30, 30]
    [[field.sources]]
    position = [12.0, 20.0]
    [robots]
    start = [6.0, 6.0]
    [run]
    steps = 20
""")


def installed_package(folder: Path, name: str = "still_plugin", strategy: str = "still",
                      value: str | None = None) -> Path:
    """A tiny distribution: the package and a .dist-info with entry_points.txt."""
    package = folder / name
    package.mkdir(parents=True)
    (package / "__init__.py").write_text(STILL.format(name=strategy))
    info = folder / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[fieldseek.planners]\n{strategy} = {value or name + ':factory'}\n")
    return folder


def subprocess_env(*paths: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(str(p) for p in (SRC, *paths))}


def fieldseek(args: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fieldseek", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=240, check=False)


def test_entry_points_are_listed_without_import_and_loaded_on_first_build(tmp_path,
                                                                          monkeypatch):
    installed_package(tmp_path / "site")
    installed_package(tmp_path / "broken", "broken_plugin", "broken", "no_such_module:f")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.syspath_prepend(str(tmp_path / "broken"))
    reg = Registry("strategy", "strategies", "planner", registry.STRATEGIES._builtins,
                   entry_points="fieldseek.planners")
    assert {"still", "broken", "proposed"} <= set(reg.names())
    assert "still_plugin" not in sys.modules  # listed, not imported
    assert reg.build("still", {}).name == "still"
    with pytest.raises(ValueError, match="strategy 'broken': entry point 'broken'"):
        reg.build("broken", {})
    assert EntryPointGroup("fieldseek.mappers").names() == []
    monkeypatch.delitem(sys.modules, "still_plugin")


def test_an_entry_point_planner_works_on_the_command_line_and_in_workers(tmp_path):
    """No --plugin: the registry finds the installed entry point in the driver and in the
    compare pool's workers (each loads it itself)."""
    site = installed_package(tmp_path / "site")
    (tmp_path / "tiny.toml").write_text(TINY)
    proc = fieldseek(["compare", "tiny.toml", "--strategies", "still,random", "--seeds", "2",
                      "--workers", "2", "--out", "c"], tmp_path, subprocess_env(site))
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "c" / "comparison.json").read_text())
    assert doc["strategies"]["still"]["path_length"]["mean"] == 0.0
    assert doc["strategies"]["random"]["path_length"]["mean"] > 0.0


def test_a_plugin_module_reaches_the_sweep_workers(tmp_path):
    """--plugin imports the module in the driver and, by name, in every pool worker; a
    registration that only ran in the driver would fail there as an unknown strategy."""
    (tmp_path / "my_planners.py").write_text(
        STILL.format(name="still2") + '\nimport fieldseek\nfieldseek.register_strategy('
        '"still2", factory)\n')
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "study.toml").write_text(textwrap.dedent("""
        scenario = "tiny.toml"
        seeds = 2
        [axes]
        "planner.strategy" = ["still2", "random"]
    """))
    proc = fieldseek(["sweep", "study.toml", "--plugin", "my_planners", "--workers", "2",
                      "--out", "o"], tmp_path, subprocess_env())
    assert proc.returncode == 0, proc.stderr
    records = [json.loads(p.read_text()) for p in (tmp_path / "o" / "runs").glob("*.json")]
    assert len(records) == 4 and all(r["status"] == "ok" for r in records), records
    still = [r for r in records if r["params"]["planner.strategy"] == "still2"]
    assert len(still) == 2 and all(r["path_length"] == 0.0 for r in still)


def test_without_the_plugin_its_strategy_is_unknown(tmp_path, capsys):
    (tmp_path / "study.toml").write_text('scenario = "paper"\n[axes]\n'
                                         '"planner.strategy" = ["still9", "random"]\n')
    code = main(["sweep", str(tmp_path / "study.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "'still9': unknown strategy" in err, err


def test_run_with_a_plugin_module_in_process(tmp_path, capsys, monkeypatch):
    (tmp_path / "my_run_planners.py").write_text(
        STILL.format(name="still3") + '\nimport fieldseek\nfieldseek.register_strategy('
        '"still3", factory)\n')
    (tmp_path / "tiny.toml").write_text(TINY)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry.STRATEGIES, "_methods", dict(registry.STRATEGIES._table()))
    out = tmp_path / "o"
    code = main(["run", str(tmp_path / "tiny.toml"), "--plugin", "my_run_planners",
                 "--strategy", "still3", "--no-animation", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["strategy"] == "still3" and summary["path_length"] == 0.0
    monkeypatch.delitem(sys.modules, "my_run_planners")


@pytest.mark.parametrize(("module", "named"), [("no_such_plugin_module", "no_such_plugin"),
                                               ("not a module", "not a module name")])
@pytest.mark.parametrize("command", [["run"], ["compare"], ["sweep", "study.toml"]])
def test_a_bad_plugin_is_one_line_naming_it(command, module, named, tmp_path, capsys):
    (tmp_path / "study.toml").write_text('scenario = "paper"\n')
    args = [command[0], *(str(tmp_path / c) for c in command[1:])]
    code = main([*args, "--plugin", module, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--plugin" in err and named in err, err
    assert not (tmp_path / "o").exists()


def test_load_plugins_imports_once(tmp_path, monkeypatch):
    (tmp_path / "counted_plugin.py").write_text("import builtins\n"
                                                "builtins.counted = getattr(builtins, "
                                                "'counted', 0) + 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import builtins

    load_plugins(["counted_plugin"])
    load_plugins(["counted_plugin"])
    assert builtins.counted == 1
    monkeypatch.delattr(builtins, "counted")
    monkeypatch.delitem(sys.modules, "counted_plugin")


#: A mapper plugin that maps a constant 0.5 everywhere (its e_M is checkable by hand).
HALF = textwrap.dedent('''
    """A plugin mapper: ẑ = 0.5 everywhere, σ = 1."""
    from dataclasses import dataclass

    import numpy as np


    @dataclass
    class State:
        mean: np.ndarray
        std: np.ndarray
        diffusion: float = 0.0
        advection: np.ndarray = None
        sources: np.ndarray = None


    @dataclass(frozen=True)
    class Half:
        name: str = "half"

        def init(self, ctx, rng):
            return State(np.full(ctx.grid.shape, 0.5), np.ones(ctx.grid.shape), 0.0,
                         np.zeros(2), np.zeros((0, 2)))

        def update(self, state, readings, ctx):
            return state

        def forecast(self, state, ctx):
            return state


    def factory(options):
        return Half()
''')


def test_a_mapper_entry_point_is_found_by_estimation_method(tmp_path, monkeypatch):
    from fieldseek.estimation.registry import MAPPERS

    site = tmp_path / "site"
    (site / "half_mapper").mkdir(parents=True)
    (site / "half_mapper" / "__init__.py").write_text(HALF)
    info = site / "half_mapper-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: half_mapper\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[fieldseek.mappers]\nhalf = half_mapper:factory\n")
    monkeypatch.syspath_prepend(str(site))
    reg = Registry("estimation method", "methods", "estimation", MAPPERS._builtins,
                   entry_points="fieldseek.mappers")
    assert {"half", "paper"} <= set(reg.names())
    assert "half_mapper" not in sys.modules  # listed, not imported
    assert reg.build("half", {}).name == "half"
    # And by name on the command line, in a fresh process that only has it installed.
    (tmp_path / "tiny.toml").write_text(TINY)
    done = fieldseek(["run", "tiny.toml", "--method", "half", "--out", "o", "--no-animation"],
                     tmp_path, subprocess_env(site))
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["estimation_method"] == "half"
    monkeypatch.delitem(sys.modules, "half_mapper")
