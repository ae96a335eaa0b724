"""Every flag is an override checked like --set; a run reads its scenario and builds once."""

import json

import pytest

import fieldseek as fs
from fieldseek.cli import main
from fieldseek.experiment.runner import load_step_kernels
from fieldseek.registry import Registry
from fieldseek.scenario import schema

IDENTIFY = ["--set", 'estimation.identify=["diffusion"]']


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_method_paper_with_identification_is_refused_by_every_route(tmp_path, capsys):
    sc = fs.load_scenario("paper").with_overrides({"estimation.identify": ["diffusion"]})
    with pytest.raises(fs.ScenarioError, match=r"estimation\.identify .* 'paper' mapper"):
        fs.run_episode(sc, method="paper", steps=3)
    with pytest.raises(fs.ScenarioError, match=r"estimation\.identify"):
        sc.with_overrides({"estimation.method": "paper"})
    for args in (["run", "paper", *IDENTIFY, "--method", "paper"],
                 ["run", "paper", *IDENTIFY, "--set", "estimation.method=paper"],
                 ["compare", "paper", *IDENTIFY, "--methods", "plume,paper", "--seeds", "2"]):
        out = tmp_path / args[0]
        assert main([*args, "--out", str(out)]) == 2
        assert "estimation.identify" in _one_line(capsys)
        assert not out.exists()


def test_a_flag_and_its_set_give_the_same_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", "paper", "--steps", "4", "--seed", "3", "--strategy", "random",
                 "--no-animation", "--out", str(a)]) == 0
    assert main(["run", "paper", "--set", "run.steps=4", "--set", "run.seed=3", "--set",
                 "planner.strategy=random", "--no-animation", "--out", str(b)]) == 0
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for key in ("steps", "seed", "strategy", "final_mapping_error"):
        assert sa[key] == sb[key]
    with pytest.raises(fs.ScenarioError, match=r"^run\.seed = -1: must be an integer >= 0"):
        fs.run_episode(fs.load_scenario("paper"), seed=-1, steps=2)
    with pytest.raises(fs.ScenarioError, match=r"^run\.steps = 0: must be an integer >= 1"):
        fs.run_episode(fs.load_scenario("paper"), steps=0)


def test_a_run_reads_its_scenario_once_and_builds_its_planner_and_mapper_once(tmp_path,
                                                                              monkeypatch):
    load_step_kernels()
    load_step_kernels(fs.build_mapper("plume"))  # the process's warm-up is done
    parsed, built = [], []
    parse, build = schema.scenario_from_dict, Registry.build

    def counting_parse(tree, **kw):
        parsed.append(tree.get("name"))
        return parse(tree, **kw)

    def counting_build(self, name, table, shared=None):
        built.append((self.section, name))
        return build(self, name, table, shared)

    monkeypatch.setattr(schema, "scenario_from_dict", counting_parse)
    import fieldseek.scenario.files as files

    monkeypatch.setattr(files, "scenario_from_dict", counting_parse)
    monkeypatch.setattr(Registry, "build", counting_build)
    assert main(["run", "paper", "--steps", "3", "--no-animation", "--out",
                 str(tmp_path / "r")]) == 0
    assert parsed == ["paper"]
    assert sorted(built) == [("estimation", "plume"), ("planner", "proposed")]
    built.clear()
    parsed.clear()
    fs.load_scenario("paper", {"planner.strategy": "informative",
                               "planner.informative.detection": 25.0,
                               "estimation.plume.max_sources": 3})
    assert parsed == ["paper"]
    assert sorted(built) == [("estimation", "plume"), ("planner", "informative")]
