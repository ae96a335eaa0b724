"""The command line's reconstruction options: ``run --method``, ``compare --methods``, and a
run that fails at run time (exit 1, one line)."""

import json
from dataclasses import dataclass

import pytest

from fieldseek.cli.commands import EXIT_BAD_INPUT, EXIT_FAILURE, main
from fieldseek.estimation.paper.mapper import PaperMapper
from fieldseek.estimation.registry import register_mapper


@dataclass(frozen=True)
class SlowPaper(PaperMapper):
    """The paper's numerics through the generic mapper path (same map, other name)."""

    name: str = "slow-paper"


@pytest.fixture(scope="module", autouse=True)
def _registered():
    register_mapper("slow-paper", lambda options: SlowPaper(fill=options.get("fill",
                                                                          "local-model")))


def test_run_records_the_method_and_draws_the_map_quality_figure(tmp_path, capsys):
    out = tmp_path / "r"
    code = main(["run", "paper", "--steps", "30", "--method", "slow-paper", "--out", str(out),
                 "--no-animation"])
    stdout = capsys.readouterr().out
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimation_method"] == "slow-paper"
    assert summary["final_calibration"] is None  # the paper's numerics carry no σ
    assert "/ slow-paper /" in stdout
    assert (out / "figures" / "map_quality.png").stat().st_size > 1000


def test_compare_crosses_strategies_with_methods_and_pairs_the_methods(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["compare", "paper", "--strategies", "proposed,random", "--methods",
                 "paper,slow-paper", "--seeds", "2", "--workers", "1", "--out", str(out)])
    assert code == 0
    doc = json.loads((out / "comparison.json").read_text())
    assert set(doc["strategies"]) == {"proposed+paper", "proposed+slow-paper", "random+paper",
                                      "random+slow-paper"}
    assert doc["methods"] == ["paper", "slow-paper"]
    # The same numerics through the two paths: every paired difference is exactly zero.
    for pair in ("proposed+paper - proposed+slow-paper", "random+paper - random+slow-paper"):
        assert doc["paired_methods"][pair]["mean_difference"] == 0.0
    assert "proposed+paper - random+paper" in doc["paired"]
    assert "proposed+slow-paper" in capsys.readouterr().out


@pytest.mark.parametrize(("args", "named"), [
    (["run", "paper", "--method", "nope"], "--method"),
    (["compare", "paper", "--methods", "paper,nope"], "--methods"),
    (["compare", "paper", "--methods", "paper,paper"], "--methods"),
])
def test_bad_methods_exit_2_naming_the_option(args, named, capsys, tmp_path):
    code = main([*args, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert named in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_a_field_that_overflows_fails_with_exit_1_and_one_line(tmp_path, capsys,
                                                               overflowing_truth):
    overflowing_truth(at=5)
    code = main(["run", "paper", "--steps", "20", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == EXIT_FAILURE
    assert "non-finite" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "summary.json").exists()


def test_compare_reports_the_steps_to_confidence(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["compare", "paper", "--strategies", "informative,lawnmower", "--seeds", "2",
                 "--workers", "1", "--set", "run.steps=40", "--set", "planner.confidence=5",
                 "--out", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0
    doc = json.loads((out / "comparison.json").read_text())
    seen = doc["strategies"]["informative"]["steps_to_confidence"]
    assert seen["n"] == 2 and seen["reached"] == 2 and 0 < seen["median"] < 40
    # The lawn-mower has found nothing by then: its map expects to be wrong by far more.
    assert doc["strategies"]["lawnmower"]["steps_to_confidence"]["reached"] == 0
    assert "confident (planner.confidence = 5) at step median" in stdout


def test_compare_reports_the_steps_to_any_error_target(tmp_path, capsys):
    out = tmp_path / "t"
    code = main(["compare", "paper", "--strategies", "proposed,lawnmower", "--seeds", "2",
                 "--workers", "1", "--set", "run.steps=30", "--error-target", "0.999",
                 "--out", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0
    doc = json.loads((out / "comparison.json").read_text())
    for name in ("proposed", "lawnmower"):
        steps = doc["strategies"][name]["steps_to_error"]
        assert {"0.05", "0.999"} <= set(steps)  # the presets and the one asked for
        assert steps["0.999"]["n"] == 2
    # A normalised error just below 1 is reached once anything is mapped (proposed, from
    # step 0 the formation reads a plume), never by the lawn-mower that has seen nothing.
    assert doc["strategies"]["proposed"]["steps_to_error"]["0.999"]["reached"] == 2
    assert "steps to 0.999: median" in stdout


@pytest.mark.parametrize("value", ["0", "-0.1", "abc"])
def test_compare_refuses_an_error_target_that_is_not_a_positive_number(value, capsys):
    code = main(["compare", "paper", "--seeds", "2", "--error-target", value])
    assert code == EXIT_BAD_INPUT
    assert "--error-target" in capsys.readouterr().err


def test_a_bad_plume_add_iterations_is_refused_naming_the_key(tmp_path, capsys):
    out = tmp_path / "bad"
    code = main(["run", "paper", "--steps", "5", "--set", "estimation.plume.add_iterations=0",
                 "--out", str(out)])
    assert code == EXIT_BAD_INPUT
    assert "estimation.plume.add_iterations = 0: must be an integer >= 1" in (
        capsys.readouterr().err)
    assert not out.exists()
