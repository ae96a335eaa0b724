"""The CLI at its boundary: output folders, seeds, names from files, JSON, exit statuses."""

import json
import math

import numpy as np
import pytest
import xarray as xr

from fieldseek.cli.commands import main
from fieldseek.experiment.io import check_writable_folder, safe_file_name, write_json

from .conftest import lines, tiny_scenario


def tiny(folder, name="tiny"):
    path = folder / "tiny.toml"
    path.write_text(tiny_scenario(name))
    return path


def strict_json(path):
    """Parse like a strict reader: a bare NaN or Infinity is an error."""
    def refuse(token):
        raise ValueError(f"invalid JSON constant {token}")
    return json.loads(path.read_text(), parse_constant=refuse)


# ---------------------------------------------------------------------------------------------
# Unwritable --out: refused in one line before any work


def unwritable(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    return ["/proc/fieldseek-x", str(blocker / "sub")]


@pytest.mark.parametrize("command", ["run", "simulate", "compare", "sweep"])
def test_unwritable_out_is_refused_before_any_work(command, tmp_path, capsys, monkeypatch):
    import fieldseek.experiment.runner
    import fieldseek.studies.compare
    import fieldseek.truth
    from fieldseek.cli import sweep as sweep_cli

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the output folder was checked")

    monkeypatch.setattr(fieldseek.experiment.runner, "run_episode", no_work)
    monkeypatch.setattr(fieldseek.truth, "simulate_field", no_work)
    monkeypatch.setattr(fieldseek.studies.compare, "compare_strategies", no_work)
    monkeypatch.setattr(sweep_cli, "make_backend", no_work)
    study = tmp_path / "study.toml"
    study.write_text(f'scenario = {str(tiny(tmp_path))!r}\nseeds = 1\n')
    target = {"sweep": [str(study)]}.get(command, [str(tiny(tmp_path))])
    for out in unwritable(tmp_path):
        code = main([command, *target, "--out", out])
        err = capsys.readouterr().err
        assert code == 2 and len(lines(err)) == 1, err
        assert "--out" in err and out in err and "cannot write there" in err


def test_writable_folder_probe_creates_the_folder_and_leaves_nothing_else(tmp_path):
    folder = check_writable_folder(tmp_path / "a" / "b")
    assert folder.is_dir() and list(folder.iterdir()) == []
    with pytest.raises(OSError, match="cannot write there"):
        check_writable_folder(folder / "new" / ("x" * 300))  # "new" is made, then removed
    assert list(folder.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# Seeds: bounded at what SeedSequence and netCDF int64 take


def test_a_seed_beyond_int64_is_refused_before_the_episode(tmp_path, capsys):
    for seed in (str(2**63), str(10**23)):
        code = main(["run", str(tiny(tmp_path)), "--seed", seed, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert code == 2 and len(lines(err)) == 1 and "--seed" in err, err
    assert not (tmp_path / "o").exists()


def test_the_largest_seed_runs_and_round_trips_through_netcdf(tmp_path, capsys):
    out = tmp_path / "o"
    seed = 2**63 - 1
    code = main(["run", str(tiny(tmp_path)), "--seed", str(seed), "--no-animation",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["seed"] == seed
    with xr.open_dataset(out / "result.nc") as ds:
        assert int(ds.attrs["seed"]) == seed


# ---------------------------------------------------------------------------------------------
# Default output folders made from names in files


@pytest.mark.parametrize("bad", ["/some/folder", "../../x", "a/../../x"])
@pytest.mark.parametrize("command", ["run", "simulate"])
def test_a_scenario_name_cannot_choose_a_folder_elsewhere(command, bad, tmp_path, capsys,
                                                         monkeypatch):
    work = tmp_path / "work" / "deep"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    if bad.startswith("/"):
        bad = str(tmp_path / "elsewhere")
    code = main([command, str(tiny(tmp_path, bad))])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and f"name = {bad!r}" in err, err
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path / "x").exists()
    assert not (work / "runs").exists()


def test_a_sweep_name_cannot_choose_a_folder_elsewhere(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(f'name = "{tmp_path / "elsewhere"}"\nscenario = "{tiny(tmp_path)}"\n')
    code = main(["sweep", str(study)])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "sweep: name = " in err, err
    assert not (tmp_path / "elsewhere").exists() and not (tmp_path / "runs").exists()


def test_a_plain_name_with_odd_characters_becomes_one_folder_under_runs(tmp_path, capsys,
                                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["run", str(tiny(tmp_path, "a/b c")), "--strategy", "random", "--no-animation"])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "runs" / "a-b-c-random-plume-0" / "summary.json").is_file()
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["a-b-c-random-plume-0"]


@pytest.mark.parametrize(("name", "safe"), [("paper", "paper"), ("a/b", "a-b"),
                                            (".hidden", "hidden"), ("x y:z", "x-y-z")])
def test_safe_file_name(name, safe):
    assert safe_file_name(name) == safe


@pytest.mark.parametrize("name", ["/abs", "..", "../x", "a/../../x", "~/x", ".", "C:\\x"])
def test_safe_file_name_refuses_escaping_names(name):
    with pytest.raises(ValueError, match="name = "):
        safe_file_name(name)


# ---------------------------------------------------------------------------------------------
# JSON without NaN; compare's one-seed warning and duplicated strategies


def test_write_json_writes_null_for_non_finite_numbers(tmp_path):
    path = write_json(tmp_path / "x.json", {"a": math.nan, "b": [math.inf, 1.5, (-math.inf,)],
                                            "c": np.float64("nan"), "d": np.arange(2),
                                            "e": np.int64(3)})
    assert strict_json(path) == {"a": None, "b": [None, 1.5, [None]], "c": None, "d": [0, 1],
                                 "e": 3}


def test_compare_with_one_seed_writes_valid_json_and_warns(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["compare", str(tiny(tmp_path)), "--strategies", "random,lawnmower",
                 "--seeds", "1", "--workers", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    notes = [line for line in lines(err) if line.startswith("note:")]
    assert len(notes) == 1 and "no confidence interval" in notes[0]
    doc = strict_json(out / "comparison.json")
    paired = doc["paired"]["random - lawnmower"]
    assert paired["t_pvalue"] is None and paired["wilcoxon_pvalue"] is None


def test_compare_refuses_a_duplicated_strategy(tmp_path, capsys):
    code = main(["compare", "--strategies", "proposed,proposed", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "'proposed' given twice" in err
    assert not (tmp_path / "c").exists()


# ---------------------------------------------------------------------------------------------
# Runtime failures: one line, exit status 1 (not 2, which is bad input)


def test_a_failing_episode_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    import fieldseek.experiment.runner

    def boom(*args, **kwargs):
        raise FloatingPointError("the field blew up\nat step 3")

    monkeypatch.setattr(fieldseek.experiment.runner, "run_episode", boom)
    code = main(["run", str(tiny(tmp_path)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and len(lines(err)) == 1, err
    assert "FloatingPointError: the field blew up at step 3" in err
    assert "Traceback" not in err


def test_a_failing_comparison_episode_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    import fieldseek.studies.compare

    def boom(*args, **kwargs):
        raise RuntimeError("a worker process died")

    monkeypatch.setattr(fieldseek.studies.compare, "run_one", boom)
    code = main(["compare", str(tiny(tmp_path)), "--strategies", "random", "--seeds", "2",
                 "--workers", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and len(lines(err)) == 1 and "a worker process died" in err, err


def test_a_lost_sweep_backend_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    from fieldseek.cli import sweep as sweep_cli
    from fieldseek.studies.backends import BackendError, InProcessBackend

    class Lost(InProcessBackend):
        def imap_unordered(self, fn, items):
            raise BackendError("a worker process died (killed, or out of memory)")
            yield  # pragma: no cover

    monkeypatch.setattr(sweep_cli, "make_backend", lambda **kwargs: Lost())
    study = tmp_path / "study.toml"
    study.write_text(f'scenario = "{tiny(tmp_path)}"\nseeds = 2\n')
    code = main(["sweep", str(study), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1 and "a worker process died" in lines(err)[-1], err
    assert "Traceback" not in err
