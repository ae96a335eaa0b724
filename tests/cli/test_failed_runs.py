"""A sweep or comparison whose runs failed: exit 1, the failed runs named on one line, and the
results of the others still written."""

import json

from fieldseek.cli.commands import main

from .conftest import lines, tiny_scenario


def test_a_sweep_with_failed_runs_exits_1_naming_them(tmp_path, capsys, monkeypatch):
    from fieldseek.studies import sweep_runs

    real = sweep_runs._default_run

    def fails_with_four(scenario, strategy, seed):
        if scenario.robots.count == 4:
            raise FloatingPointError(f"blew up\nwith seed {seed}")
        return real(scenario, strategy, seed)

    monkeypatch.setattr(sweep_runs, "_default_run", fails_with_four)
    (tmp_path / "tiny.toml").write_text(tiny_scenario())
    study = tmp_path / "study.toml"
    study.write_text(f'name = "s"\nscenario = "{tmp_path / "tiny.toml"}"\nseeds = 2\n'
                     '[axes]\n"robots.count" = [3, 4]\n')
    out = tmp_path / "o"
    code = main(["sweep", str(study), "--out", str(out)])
    err = lines(capsys.readouterr().err)
    assert code == 1, err
    last = err[-1]
    assert last.startswith("fieldseek: error: 2 of 4 runs failed: "), last
    assert last.count("FloatingPointError: blew up with seed") == 2, last
    assert "--retry-failed" in last and "Traceback" not in "\n".join(err)
    table = (out / "table.csv").read_text()  # the partial results are written
    assert len(lines(table)) == 3
    records = [json.loads(p.read_text()) for p in (out / "runs").glob("*.json")]
    assert sorted(r["status"] for r in records) == ["error", "error", "ok", "ok"]


def test_a_comparison_with_a_failed_run_writes_the_rest_and_exits_1(tmp_path, capsys,
                                                                     monkeypatch):
    import fieldseek.studies.compare as compare

    real = compare.run_one

    def fails_once(scenario, strategy, seed, method=None, plugins=()):
        if (strategy, seed) == ("random", 1):
            raise RuntimeError("the field blew up")
        return real(scenario, strategy, seed, method, plugins)

    monkeypatch.setattr(compare, "run_one", fails_once)
    (tmp_path / "tiny.toml").write_text(tiny_scenario())
    out = tmp_path / "o"
    code = main(["compare", str(tmp_path / "tiny.toml"), "--strategies", "lawnmower,random",
                 "--seeds", "3", "--workers", "1", "--out", str(out)])
    captured = capsys.readouterr()
    err = lines(captured.err)
    assert code == 1 and len(err) == 1, err
    assert "1 of 6 runs failed" in err[0] and "random seed 1: RuntimeError: the field blew up" \
        in err[0]
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["seeds"] == [0, 2] and doc["seeds_requested"] == [0, 1, 2]
    assert doc["failed"] == [{"arm": "random", "seed": 1,
                              "error": "RuntimeError: the field blew up"}]
    for arm in ("lawnmower", "random"):  # still paired: seed 1 left out of both arms
        assert len(doc["strategies"][arm]["final_mapping_error"]["values"]) == 2
    assert (out / "figures" / "mapping_error.png").is_file()


def test_a_comparison_without_any_complete_seed_writes_nothing(tmp_path, capsys, monkeypatch):
    import fieldseek.studies.compare as compare

    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(compare, "run_one", boom)
    (tmp_path / "tiny.toml").write_text(tiny_scenario())
    out = tmp_path / "o"
    code = main(["compare", str(tmp_path / "tiny.toml"), "--strategies", "random",
                 "--seeds", "7", "--workers", "1", "--out", str(out)])
    err = lines(capsys.readouterr().err)
    assert code == 1 and len(err) == 1, err
    assert "7 of 7 runs failed" in err[0] and "and 2 more" in err[0], err
    assert not (out / "comparison.json").exists()
