"""A scenario file may build on another (``base = "paper"``); the built-ins are listed."""

import pytest

import fieldseek as fs
from fieldseek.cli.commands import main


def test_a_file_builds_on_a_builtin_and_changes_only_its_keys(tmp_path):
    path = tmp_path / "windy.toml"
    path.write_text('base = "paper"\n[field]\nadvection = [0.1, 0.0]\n[run]\nsteps = 50\n')
    sc = fs.load_scenario(path)
    paper = fs.load_scenario("paper")
    assert sc.field.advection == (0.1, 0.0) and sc.run.steps == 50
    assert sc.field.diffusion == paper.field.diffusion  # merged key by key
    assert sc.field.sources == paper.field.sources  # untouched lists kept
    assert sc.robots == paper.robots
    assert sc.name == "windy"  # named after the file, not "paper"


def test_lists_replace_and_bases_chain_relative_to_their_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "one.toml").write_text(
        'base = "three-sources"\nname = "one"\n[[field.sources]]\nposition = [30.0, 30.0]\n')
    top = tmp_path / "top.toml"
    top.write_text('base = "sub/one.toml"\n[robots]\ncount = 5\n')
    sc = fs.load_scenario(top)
    assert len(sc.field.sources) == 1 and sc.field.sources[0].position == (30.0, 30.0)
    assert sc.robots.count == 5 and sc.run.steps == fs.load_scenario("three-sources").run.steps


def test_a_base_cycle_or_a_bad_base_is_one_line(tmp_path):
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(fs.ScenarioError, match="build on each other"):
        fs.load_scenario(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text("base = 3\n")
    with pytest.raises(fs.ScenarioError, match="base = 3"):
        fs.load_scenario(tmp_path / "c.toml")
    (tmp_path / "d.toml").write_text('base = "nope"\n')
    with pytest.raises(fs.ScenarioError, match="'.*nope': no such file"):
        fs.load_scenario(tmp_path / "d.toml")


def test_scenarios_lists_the_builtins_and_prints_a_template(capsys, tmp_path):
    assert main(["scenarios"]) == 0
    listed = capsys.readouterr().out
    for name in fs.builtin_scenarios():
        assert name in listed
    assert main(["scenarios", "advection"]) == 0
    text = capsys.readouterr().out
    (tmp_path / "copy.toml").write_text(text)
    assert fs.load_scenario(tmp_path / "copy.toml") == fs.load_scenario("advection")
    assert main(["scenarios", "nope"]) == 2
