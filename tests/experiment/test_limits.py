"""Resource limits: the memory estimate, the checks, and the CLI refusing before it allocates."""

import json
import textwrap

import pytest

import fieldseek as fs
from fieldseek.cli.commands import main
from fieldseek.experiment import limits
from fieldseek.field.simulation import snapshot_steps

GIB = 2**30


@pytest.fixture
def eight_gib(monkeypatch):
    """A machine with 8 GiB available (the limit is then 4 GiB), whatever this one has."""
    monkeypatch.setattr(limits, "available_memory", lambda: 8 * GIB)


def lines(text):
    return [line for line in text.splitlines() if line.strip()]


@pytest.mark.parametrize(("steps", "every"), [(0, 1), (1, 1), (300, 10), (301, 10), (7, 3),
                                              (9, 3), (5, 100)])
def test_snapshot_count_matches_the_runner_marks(steps, every):
    assert limits.snapshot_count(steps, every) == len(snapshot_steps(steps, every))


def test_episode_estimate_covers_what_an_episode_holds(small_scenario):
    res = fs.run_episode(small_scenario)
    held = (res.truth_snapshots.nbytes + res.estimate_snapshots.nbytes + res.robots.nbytes
            + res.mapping_error.nbytes * 15)
    assert res.std_snapshots is None  # the paper mapper has no σ
    estimate = limits.episode_bytes(small_scenario)
    assert held < estimate < held * 10


def test_episode_estimate_scales_with_the_grid_and_the_budget():
    paper = fs.load_scenario("paper")
    big = paper.with_overrides({"domain.size": [5000, 5000]})
    assert limits.episode_bytes(big) > 3 * 31 * 5000 * 5000 * 8  # three 6 GiB stacks
    assert limits.episode_bytes(paper, 1_000_000) > 3 * 100_001 * 100 * 100 * 8
    assert limits.episode_bytes(paper, 1_000_000) > 15 * 1_000_001 * 8


def test_check_memory_refuses_with_one_line_saying_need_and_limit():
    limits.check_memory(10 * 2**20, "small", limit=GIB)
    with pytest.raises(limits.ResourceLimitError) as info:
        limits.check_memory(18 * GIB, "run --steps 5", limit=4 * GIB, hint="fewer steps")
    message = str(info.value)
    assert message.startswith("run --steps 5: needs about 18.0 GiB")
    assert "limit of 4.0 GiB" in message and "fewer steps" in message and "\n" not in message
    assert isinstance(info.value, fs.ScenarioError)  # the CLI's exit status 2


def test_the_default_limit_is_a_fraction_of_the_available_memory(eight_gib):
    assert limits.memory_limit() == 4 * GIB
    with pytest.raises(limits.ResourceLimitError, match="50% of the memory available"):
        limits.check_memory(5 * GIB, "x")


def test_worker_count_is_capped_at_the_tasks_and_warns_above_the_cpus(monkeypatch):
    monkeypatch.setattr(limits.os, "cpu_count", lambda: 2)
    assert limits.worker_count(2, 100) == (2, "")
    assert limits.worker_count(2, 1) == (1, "")
    used, note = limits.worker_count(1000, 6)
    assert used == 6 and "--workers 1000" in note and "2 CPUs" in note and "\n" not in note


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["run", "paper", "--steps", "1000000"], "--steps 1000000"),
        (["simulate", "paper", "--steps", "1000000000"], "simulate: 1000000000 steps"),
        (["compare", "paper", "--seeds", "1000000000"], "--seeds"),
    ],
)
def test_cli_refuses_oversized_requests_before_allocating(args, named, tmp_path, capsys,
                                                          eight_gib):
    out = tmp_path / "out"
    code = main([*args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and named in err, err
    assert not out.exists()


def test_cli_refuses_a_huge_domain_naming_the_memory(tmp_path, capsys, eight_gib):
    path = tmp_path / "big.toml"
    path.write_text('name = "big"\n[domain]\nsize = [5000, 5000]\n'
                    '[[field.sources]]\nposition = [20.0, 30.0]\n')
    for command in ("run", "simulate"):
        code = main([command, str(path), "--out", str(tmp_path / "out")])
        err = capsys.readouterr().err
        assert code == 2 and len(lines(err)) == 1, err
        assert "domain.size = [5000, 5000]" in err and "GiB" in err and "limit" in err
    code = main(["compare", str(path), "--seeds", "2", "--out", str(tmp_path / "out")])
    assert code == 2 and "GiB" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sweep_seed_counts_and_grids_are_capped(tmp_path, capsys):
    from fieldseek.studies.sweep import sweep_from_dict

    with pytest.raises(fs.ScenarioError, match=r"seeds = 1000000000000: at most"):
        sweep_from_dict({"scenario": "paper", "seeds": 10**12})
    with pytest.raises(fs.ScenarioError, match="seeds"):
        sweep_from_dict({"scenario": "paper", "seeds": [2**63]})
    with pytest.raises(fs.ScenarioError, match="runs, more than"):
        sweep_from_dict({"scenario": "paper", "seeds": 100_000,
                         "axes": {"robots.count": list(range(3, 14))}})
    study = tmp_path / "s.toml"
    study.write_text('scenario = "paper"\nseeds = 1000000000000\n')
    code = main(["sweep", str(study), "--out", str(tmp_path / "out")])
    assert code == 2 and "seeds" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sweep_refuses_cells_that_do_not_fit_on_the_workers(tmp_path, capsys, eight_gib):
    study = tmp_path / "s.toml"
    study.write_text(textwrap.dedent("""
        scenario = "paper"
        seeds = 2
        [axes]
        "domain.size" = [[100, 100], [2000, 2000]]
    """))
    code = main(["sweep", str(study), "--workers", "2", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "2 episode(s) at once" in err, err
    assert not (tmp_path / "out").exists()


def test_sweep_workers_are_capped_at_the_runs_with_one_note(tmp_path, capsys, monkeypatch):
    from fieldseek.cli import sweep as sweep_cli
    from fieldseek.studies.backends import InProcessBackend

    asked = {}

    def fake_backend(**kwargs):
        asked.update(kwargs)
        return InProcessBackend()

    monkeypatch.setattr(sweep_cli, "make_backend", fake_backend)
    monkeypatch.setattr(limits.os, "cpu_count", lambda: 2)
    study = tmp_path / "s.toml"
    study.write_text(textwrap.dedent("""
        scenario = "paper"
        seeds = 3
        [overrides]
        "domain.size" = [30, 30]
        "field.sources" = [{position = [12.0, 20.0]}]
        "robots.start" = [6.0, 6.0]
        "run.steps" = 5
    """))
    out = tmp_path / "out"
    code = main(["sweep", str(study), "--workers", "1000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0 and asked["workers"] == 3
    notes = [line for line in lines(err) if line.startswith("note:")]
    assert notes == ["note: --workers 1000 is more than the 2 CPUs of this machine; "
                     "starting 3 (one per task)"]
    assert len(json.loads((out / "sweep.json").read_text())["seeds"]) == 3


def test_run_episode_refuses_what_would_not_fit_before_allocating():
    import fieldseek as fs
    from fieldseek.experiment import limits
    from fieldseek.experiment.limits import ResourceLimitError
    from fieldseek.experiment.step_kernels import COLUMNS

    assert len(COLUMNS) == limits.TABLE_COLUMNS  # the estimate follows the runner's table
    with pytest.raises(ResourceLimitError, match="needs about .* of memory"):
        fs.run_episode(fs.load_scenario("paper"), steps=10**9)
