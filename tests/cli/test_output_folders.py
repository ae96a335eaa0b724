"""Output folders never mix two runs: default names carry what differs, a used folder is
refused in one line, ``--force`` leaves only the new run's files, a sweep resumes its own."""

import json

import pytest

from fieldseek.cli.commands import main
from fieldseek.cli.common import OUTPUT_MARKER, overrides_tag

from .conftest import lines, tiny_scenario

#: The figures a run draws (without its animation.gif).
RUN_FIGURES = ("trajectory", "concentration", "mapping_error", "map_quality", "coverage")


def quick_figures(res, folder, animation=True):
    """``save_run_figures`` without the drawing (the folders are tested, not the figures)."""
    folder.mkdir(parents=True, exist_ok=True)
    names = [f"{n}.png" for n in RUN_FIGURES] + (["animation.gif"] if animation else [])
    for name in names:
        (folder / name).write_bytes(b"figure")
    return [folder / name for name in names]


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    import fieldseek.plotting

    monkeypatch.setattr(fieldseek.plotting, "save_run_figures", quick_figures)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.toml").write_text(tiny_scenario())
    return "tiny.toml"


def files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_differing_runs_never_share_a_default_folder(tiny, tmp_path, capsys):
    variants = [[], ["--method", "paper"], ["--set", "run.steps=3"], ["--seed", "1"],
                ["--strategy", "random"], ["--set", "robots.count=4"]]
    for extra in variants:
        assert main(["run", tiny, "--no-animation", *extra]) == 0, capsys.readouterr().err
    names = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(names) == len(variants)
    capsys.readouterr()
    assert main(["run", tiny, "--no-animation", "--steps", "3"]) == 2  # = --set run.steps=3
    assert f"tiny-proposed-plume-0-{overrides_tag(('run.steps=3',))}" in capsys.readouterr().err
    assert "tiny-proposed-plume-0" in names and "tiny-proposed-paper-0" in names
    assert f"tiny-proposed-plume-0-{overrides_tag(('run.steps=3',))}" in names
    assert "tiny-random-plume-0" in names and "tiny-proposed-plume-1" in names
    for name in names:  # each holds one run, the one its name says
        summary = json.loads((tmp_path / "runs" / name / "summary.json").read_text())
        assert name.startswith(f"tiny-{summary['strategy']}-{summary['estimation_method']}-"
                               f"{summary['seed']}")


def test_compare_and_compare_methods_get_their_own_folders(tiny, tmp_path, capsys):
    base = ["compare", tiny, "--strategies", "random", "--seeds", "1", "--workers", "1"]
    assert main(base) == 0
    assert main([*base, "--methods", "plume,paper"]) == 0
    capsys.readouterr()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "tiny-compare-random-plume-1seeds", "tiny-compare-random-plume_paper-1seeds"]


def test_the_overrides_tag_is_stable_and_tells_overrides_apart():
    a = overrides_tag(("robots.count=4", "run.steps=3"))
    assert a == overrides_tag(("run.steps=3", "robots.count=4")) and len(a) == len("set") + 6
    assert a != overrides_tag(("robots.count=4", "run.steps=4"))
    assert overrides_tag(("run.steps=3", "run.steps=4")) == overrides_tag(("run.steps=4",))
    assert overrides_tag(()) == "" and overrides_tag(("run.seed=3",), named=("run.seed",)) == ""


@pytest.mark.parametrize("command", ["run", "simulate", "compare"])
def test_a_used_folder_is_refused_in_one_line_and_left_alone(command, tiny, tmp_path, capsys):
    args = {"run": ["run", tiny, "--no-animation"], "simulate": ["simulate", tiny],
            "compare": ["compare", tiny, "--strategies", "random", "--seeds", "1",
                        "--workers", "1"]}[command]
    out = tmp_path / "o"
    assert main([*args, "--out", str(out)]) == 0
    before = {f: (out / f).read_bytes() for f in files(out)}
    capsys.readouterr()
    assert main([*args, "--out", str(out)]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 1 and str(out) in err[0] and "--force" in err[0], err
    assert {f: (out / f).read_bytes() for f in files(out)} == before


def test_force_leaves_only_the_new_runs_files(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", tiny, "--out", str(out)]) == 0  # with its animation.gif
    (out / "figures" / "from-an-older-version.png").write_bytes(b"x")
    old = json.loads((out / "summary.json").read_text())
    assert main(["run", tiny, "--method", "paper", "--no-animation", "--force",
                 "--out", str(out)]) == 0, capsys.readouterr().err
    new = json.loads((out / "summary.json").read_text())
    assert (old["estimation_method"], new["estimation_method"]) == ("plume", "paper")
    assert files(out) == sorted([OUTPUT_MARKER, "result.nc", "summary.json",
                                 *(f"figures/{n}.png" for n in RUN_FIGURES)])


def test_a_failed_forced_run_leaves_the_old_one_whole(tiny, tmp_path, capsys, monkeypatch):
    import fieldseek.experiment.runner

    out = tmp_path / "o"
    assert main(["run", tiny, "--no-animation", "--out", str(out)]) == 0
    before = {f: (out / f).read_bytes() for f in files(out)}

    def boom(*args, **kwargs):
        raise FloatingPointError("blew up")

    monkeypatch.setattr(fieldseek.experiment.runner, "run_episode", boom)
    assert main(["run", tiny, "--no-animation", "--force", "--out", str(out)]) == 1
    assert {f: (out / f).read_bytes() for f in files(out)} == before
    assert main(["run", tiny, "--out", str(tmp_path / "new")]) == 1
    assert not (tmp_path / "new").exists()  # a failed run into a new folder leaves nothing


def test_force_refuses_a_folder_no_fieldseek_command_wrote(tiny, tmp_path, capsys):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("precious")
    assert main(["run", tiny, "--no-animation", "--force", "--out", str(out)]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 1 and "no fieldseek output" in err[0], err
    assert files(out) == ["chapter1.tex"]


def _sweep_file(folder, name, count):
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\nscenario = "tiny.toml"\nseeds = 1\n'
                    f'[overrides]\n"robots.count" = {count}\n'
                    '[axes]\n"planner.strategy" = ["random", "lawnmower"]\n')
    return str(path)


def test_a_sweep_resumes_its_own_folder_and_refuses_another_sweeps(tiny, tmp_path, capsys):
    out = str(tmp_path / "sw")
    first = _sweep_file(tmp_path, "first", 3)
    assert main(["sweep", first, "--out", out]) == 0
    assert main(["sweep", first, "--out", out]) == 0  # resumes: nothing to run again
    assert "0 runs done now (0 failed), 2 already recorded" in capsys.readouterr().err
    other = _sweep_file(tmp_path, "other", 4)
    records = files(tmp_path / "sw" / "runs")
    assert main(["sweep", other, "--out", out]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 1 and "another sweep" in err[0] and "--force" in err[0], err
    assert files(tmp_path / "sw" / "runs") == records
    assert main(["sweep", other, "--out", out, "--force"]) == 0
    assert "2 runs done now (0 failed), 0 already recorded" in capsys.readouterr().err
    assert len(files(tmp_path / "sw" / "runs")) == 2  # the first sweep's records are gone
    manifest = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert manifest["name"] == "other" and manifest["overrides"] == {"robots.count": 4}


def test_force_refuses_a_run_folder_holding_a_file_of_the_users(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", tiny, "--no-animation", "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    before = files(out)
    assert main(["run", tiny, "--no-animation", "--force", "--out", str(out)]) == 2
    err = lines(capsys.readouterr().err)
    assert len(err) == 1 and "'notes.txt'" in err[0], err
    assert files(out) == before
