"""Sweeps: grid expansion, keys, bad axes, records, failures, resume, back-ends, CLI, report."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import sweep_fakes  # noqa: E402
from sweep_fakes import FAILING_COUNT, fake_run  # noqa: E402

from fieldseek.scenario import ScenarioError, load_scenario  # noqa: E402
from fieldseek.studies.backends import (  # noqa: E402
    InProcessBackend,
    ProcessPoolBackend,
    make_backend,
)
from fieldseek.studies.report import COLUMNS, TIMING_COLUMNS, build_table  # noqa: E402
from fieldseek.studies.stats import summarize  # noqa: E402
from fieldseek.studies.sweep import (  # noqa: E402
    MANIFEST,
    SweepError,
    load_sweep,
    run_key,
    sweep_from_dict,
)
from fieldseek.studies.sweep_runs import RUNS, _locked, read_record, run_sweep  # noqa: E402

#: A 40 x 40 scenario whose real episodes take ~50 ms.
SMALL = textwrap.dedent("""
    [overrides]
    "domain.size" = [40, 40]
    "field.sources" = [{position = [12.0, 25.0]}, {position = [30.0, 12.0]}]
    "robots.start" = [6.0, 6.0]
    "run.steps" = 30
""")
#: Fields of a record that depend on the machine, not on the results.
TIMING = {"wall_seconds", "steps_per_second", "task_seconds"}


def write_sweep(folder: Path, body: str, name: str = "study.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(body), encoding="utf-8")
    return path


def fake_sweep(seeds: object = 3, counts: tuple[int, ...] = (3, 4),
               diffusions: tuple[float, ...] = (0.05, 0.1)) -> dict:
    return {"scenario": "paper", "seeds": seeds,
            "axes": {"robots.count": list(counts), "field.diffusion": list(diffusions)}}


def run_files(out: Path) -> list[Path]:
    """The run records (a killed writer's hidden temporary is not one; resume removes it)."""
    return sorted(p for p in (out / RUNS).glob("*.json") if not p.name.startswith("."))


def without_timing(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in TIMING}


def records_by_key(out: Path) -> dict[str, dict]:
    return {p.stem: without_timing(json.loads(p.read_text())) for p in run_files(out)}


def table_values(out: Path) -> list[list[str]]:
    """The table's cells except timing columns, as text (so NaN equals NaN), bit for bit."""
    table = build_table(out)
    same = [c for c in table.columns if c not in TIMING_COLUMNS]
    return [[repr(row[c]) for c in same] for row in table.rows]


def cli_main(args: list[str]) -> int:
    from fieldseek.cli import commands as cli_module

    return cli_module.main(args)


# ---------------------------------------------------------------------------------------------
# Grid and keys


def test_grid_is_the_cartesian_product_times_seeds():
    sw = sweep_from_dict(fake_sweep(seeds=3, counts=(3, 4, 6), diffusions=(0.05, 0.2)))
    specs = list(sw.specs())
    assert sw.n_cells == 6 and sw.n_runs == 18 == len(specs)
    cells = [(s.cell["robots.count"], s.cell["field.diffusion"], s.seed) for s in specs]
    assert cells == [(c, d, s) for c in (3, 4, 6) for d in (0.05, 0.2) for s in range(3)]
    assert len({s.key for s in specs}) == 18
    assert [s.cell_index for s in specs] == [i // 3 for i in range(18)]


def test_seeds_as_a_list_and_nested_axis_tables(tmp_path):
    path = write_sweep(tmp_path, """
        scenario = "paper"
        seeds = [4, 9]
        [axes]
        robots.count = [3, 4]
    """)
    sw = load_sweep(path)
    assert sw.seeds == (4, 9) and sw.axis_names == ["robots.count"] and sw.name == "study"
    assert [s.seed for s in sw.specs()] == [4, 9, 4, 9]


def test_key_is_sha256_of_canonical_parameters_and_stable():
    base = load_scenario("paper")
    sw = sweep_from_dict(fake_sweep(seeds=1, counts=(3,), diffusions=(0.05,)))
    (spec,) = sw.specs()
    text = json.dumps({"overrides": {"field.diffusion": 0.05, "robots.count": 3},
                       "scenario": base.raw, "seed": 0}, sort_keys=True, separators=(",", ":"))
    assert spec.key == hashlib.sha256(text.encode()).hexdigest()
    # independent of override order; sensitive to every value and to the seed
    assert run_key(base.raw, {"robots.count": 3, "field.diffusion": 0.05}, 0) == spec.key
    assert run_key(base.raw, {"robots.count": 3, "field.diffusion": 0.05}, 1) != spec.key
    assert run_key(base.raw, {"robots.count": 4, "field.diffusion": 0.05}, 0) != spec.key
    other = base.with_overrides({"robots.speed": 2.0}).raw
    assert run_key(other, {"robots.count": 3, "field.diffusion": 0.05}, 0) != spec.key


def test_relative_scenario_path_is_resolved_against_the_sweep_file(tmp_path):
    sub = tmp_path / "studies"
    sub.mkdir()
    (sub / "mine.toml").write_text(
        'name = "mine"\n[[field.sources]]\nposition = [50.0, 50.0]\n', encoding="utf-8")
    path = write_sweep(sub, 'scenario = "mine.toml"\nseeds = 1\n[axes]\n"robots.count" = [3]\n')
    sw = load_sweep(path)
    assert sw.base.name == "mine" and Path(sw.base_ref) == (sub / "mine.toml").resolve()


@pytest.mark.parametrize(("axes", "named"), [
    ({"robots.cnt": [3, 4]}, "robots.cnt"),
    ({"robots.count": [3, 2]}, "robots.count"),
    ({"field.diffusion": [0.1, -0.1]}, "field.diffusion"),
    ({"bogus.key": [1]}, "bogus.key"),
    ({"planner.strategy": ["proposed", "teleport"]}, "teleport"),
    ({"robots.count": []}, "robots.count"),
    ({"robots.count": 3}, "robots.count"),
    ({"robots.count": [3, 3]}, "repeated"),
    ({"run.seed": [1, 2]}, "run.seed"),
])
def test_bad_axis_is_refused_naming_it(axes, named):
    with pytest.raises(ScenarioError, match=named.replace(".", r"\.")):
        sweep_from_dict({"scenario": "paper", "seeds": 2, "axes": axes})


def test_cells_are_validated_whole():
    # [30, 30] alone is refused (the paper's source at [80, 70] falls outside) but is valid
    # with a source inside; a source at x = 50 is valid alone but not in a 30 x 30 domain
    inside, outside = [{"position": [20.0, 20.0]}], [{"position": [50.0, 20.0]}]
    tree = {"scenario": "paper",
            "axes": {"domain.size": [[30, 30], [60, 60]], "field.sources": [inside]}}
    assert sweep_from_dict(tree).n_cells == 2
    tree["axes"]["field.sources"] = [inside, outside]
    with pytest.raises(ScenarioError, match=r"cell \(domain\.size = \[30, 30\], field\.sources"):
        sweep_from_dict(tree)
    with pytest.raises(ScenarioError, match="also set in"):
        sweep_from_dict({**tree, "overrides": {"field.sources": inside}})


@pytest.mark.parametrize(("tree", "named"), [
    ({"scenario": "paper", "seeds": 0}, "seeds"),
    ({"scenario": "paper", "seeds": [1, 1]}, "seeds"),
    ({"scenario": "paper", "seeds": [-1]}, "seeds"),
    ({"scenario": "paper", "seed": 3}, "seed: unknown key"),
    ({"seeds": 3}, "scenario: missing"),
    ({"scenario": "no-such-scenario"}, "no-such-scenario"),
    ({"scenario": "paper", "overrides": {"robots.count": 1}}, "overrides: robots.count"),
])
def test_bad_sweep_keys_are_refused(tree, named):
    with pytest.raises(ScenarioError, match=named.replace(".", r"\.")):
        sweep_from_dict(tree)


def test_cli_bad_axis_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    path = write_sweep(tmp_path, """
        scenario = "paper"
        seeds = 2
        [axes]
        "robots.count" = [3, 4]
        "field.diffusion" = [0.1, -1.0]
    """)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "field.diffusion" in err and "-1.0" in err
    assert not out.exists()


def test_cli_refuses_two_backends_and_a_bad_scheduler(tmp_path, capsys):
    path = write_sweep(tmp_path, 'scenario = "paper"\nseeds = 1\n')
    assert cli_main(["sweep", str(path), "--workers", "2", "--dask-local", "2"]) == 2
    assert "choose one back-end" in capsys.readouterr().err
    assert cli_main(["sweep", str(path), "--scheduler", "127.0.0.1:1"]) == 2
    assert "tcp://" in capsys.readouterr().err
    assert cli_main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a sweep folder" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Records, failures, resume


def test_records_and_table_match_the_runs(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=4))
    outcome = run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert (outcome.total, outcome.skipped, outcome.completed, outcome.failed) == (16, 0, 16, 0)
    assert len(run_files(tmp_path)) == 16
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    assert manifest["runs"] == 16 and manifest["axes"][0] == ["robots.count", [3, 4]]
    for spec in sw.specs():
        record = read_record(tmp_path / RUNS / f"{spec.key}.json", spec.key)
        assert record is not None and record["status"] == "ok"
        assert record["params"] == spec.cell and record["seed"] == spec.seed
        sc = sw.scenario(spec.cell)
        assert record["check"] == [sc.robots.count, sc.field.diffusion, spec.seed]
        assert record == {**record, **without_timing(fake_run(sc, "proposed", spec.seed)),
                          "status": "ok", "key": spec.key}
    table = build_table(tmp_path)
    assert [(r["robots.count"], r["field.diffusion"]) for r in table.rows] == [
        ("3", "0.05"), ("3", "0.1"), ("4", "0.05"), ("4", "0.1")]
    row = table.rows[2]
    errors = [fake_run(sw.scenario({"robots.count": 4, "field.diffusion": 0.05}), "proposed",
                       s)["final_mapping_error"] for s in range(4)]
    expected = summarize(errors)
    assert row["n"] == 4 and row["failures"] == 0 and row["missing"] == 0
    assert row["final_mapping_error_mean"] == pytest.approx(expected.mean, rel=1e-15)
    assert row["final_mapping_error_std"] == pytest.approx(expected.std, rel=1e-12)
    assert (row["final_mapping_error_ci95_lo"], row["final_mapping_error_ci95_hi"]) == \
        pytest.approx(expected.ci95, rel=1e-12)
    assert row["final_mapping_error_ci95_lo"] < row["final_mapping_error_mean"] \
        < row["final_mapping_error_ci95_hi"]


def test_failing_run_is_recorded_and_the_others_complete(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=2, counts=(3, FAILING_COUNT, 4), diffusions=(0.1,)))
    outcome = run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert outcome.completed == 6 and outcome.failed == 2
    records = [json.loads(p.read_text()) for p in run_files(tmp_path)]
    failed = [r for r in records if r["status"] == "error"]
    assert len(records) == 6 and len(failed) == 2
    for r in failed:
        assert r["params"] == {"robots.count": FAILING_COUNT, "field.diffusion": 0.1}
        assert r["error"] == f"ValueError: boom: robots.count = {FAILING_COUNT}"
        assert "Traceback" in r["traceback"]
    table = build_table(tmp_path)
    assert [(r["robots.count"], r["n"], r["failures"]) for r in table.rows] == [
        ("3", 2, 0), (str(FAILING_COUNT), 0, 2), ("4", 2, 0)]
    assert np.isnan(table.rows[1]["final_mapping_error_mean"])
    # failures are kept on a re-run, and run again on request
    assert run_sweep(sw, tmp_path, run_fn=fake_run, progress=False).completed == 0
    again = run_sweep(sw, tmp_path, run_fn=fake_run, retry_failed=True, progress=False)
    assert (again.completed, again.failed) == (2, 2)


def test_rerun_skips_complete_runs_and_redoes_missing_or_corrupt_ones(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=3))
    run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    first = records_by_key(tmp_path)
    again = run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert (again.skipped, again.completed) == (12, 0)
    files = run_files(tmp_path)
    files[0].unlink()                                            # missing
    files[1].write_text(files[1].read_text()[:40])               # truncated
    files[2].write_text(json.dumps({"status": "running"}))       # not a complete record
    stale = tmp_path / RUNS / f".{files[3].name}.abc123.tmp"     # left by a killed writer
    stale.write_text("{")
    redo = run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert (redo.skipped, redo.completed) == (9, 3)
    assert records_by_key(tmp_path) == first
    assert not list((tmp_path / RUNS).glob("*.tmp"))


class _Saved:
    """A run's output that can be saved, like an EpisodeResult (in-process back-end only)."""

    saves: list[str] = []

    def __init__(self, summary: dict) -> None:
        self._summary = summary

    def summary(self) -> dict:
        return self._summary

    def save(self, path: str) -> None:
        Path(path).write_text("result", encoding="utf-8")
        _Saved.saves.append(Path(path).stem)


def _saved_run(scenario, strategy, seed):
    return _Saved(fake_run(scenario, strategy, seed))


def test_resume_redoes_a_run_whose_saved_result_is_missing(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=2, counts=(3, 4)))
    _Saved.saves = []
    first = run_sweep(sw, tmp_path, run_fn=_saved_run, save_results=True, progress=False)
    assert (first.completed, len(_Saved.saves)) == (8, 8)
    results = sorted((tmp_path / RUNS).glob("*.nc"))
    assert [p.stem for p in results] == [p.stem for p in run_files(tmp_path)]
    results[2].unlink()
    _Saved.saves = []
    again = run_sweep(sw, tmp_path, run_fn=_saved_run, save_results=True, progress=False)
    assert (again.skipped, again.completed) == (7, 1)
    assert _Saved.saves == [results[2].stem] and results[2].is_file()
    # Without --save-results a missing result file does not make a run incomplete.
    results[2].unlink()
    plain = run_sweep(sw, tmp_path, run_fn=_saved_run, progress=False)
    assert (plain.skipped, plain.completed) == (8, 0)


def test_a_record_under_another_runs_name_is_not_taken_as_done(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=2, counts=(3,)))
    run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    first = records_by_key(tmp_path)
    a, b = run_files(tmp_path)[:2]
    b.write_text(a.read_text())  # a whole, valid record, but of run a
    assert read_record(b, b.stem) is None and read_record(b)["key"] == a.stem
    redo = run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert (redo.skipped, redo.completed) == (3, 1)
    assert records_by_key(tmp_path) == first
    assert all(json.loads(p.read_text())["key"] == p.stem for p in run_files(tmp_path))


def test_extending_an_axis_reuses_the_runs_already_done(tmp_path):
    run_sweep(sweep_from_dict(fake_sweep(seeds=2, counts=(3,))), tmp_path, run_fn=fake_run,
              progress=False)
    more = run_sweep(sweep_from_dict(fake_sweep(seeds=2, counts=(3, 4))), tmp_path,
                     run_fn=fake_run, progress=False)
    assert (more.skipped, more.completed) == (4, 4)
    assert [r["robots.count"] for r in build_table(tmp_path).rows] == ["3", "3", "4", "4"]


def test_a_locked_folder_is_refused(tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=1))
    with _locked(tmp_path), pytest.raises(SweepError, match="another sweep"):
        run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    assert not run_files(tmp_path)


@pytest.fixture(scope="module")
def pool() -> Iterator[ProcessPoolBackend]:
    """One pool of 2 workers for the pool tests below (each worker starts by importing
    fieldseek, seconds on a busy machine); each test runs its own items on it."""
    with ProcessPoolBackend(2) as backend:
        yield backend


def test_process_pool_gives_the_same_records_as_in_process(pool, tmp_path):
    sw = sweep_from_dict(fake_sweep(seeds=3, counts=(3, FAILING_COUNT)))
    run_sweep(sw, tmp_path / "a", InProcessBackend(), run_fn=fake_run, progress=False)
    run_sweep(sw, tmp_path / "b", pool, run_fn=fake_run, progress=False)
    a, b = records_by_key(tmp_path / "a"), records_by_key(tmp_path / "b")
    strip = {"traceback"}  # file paths in tracebacks are the same, but be robust
    assert {k: {f: v for f, v in r.items() if f not in strip} for k, r in a.items()} == \
        {k: {f: v for f, v in r.items() if f not in strip} for k, r in b.items()}
    assert table_values(tmp_path / "a") == table_values(tmp_path / "b")


@pytest.mark.parametrize("backend", ["inprocess", "pool"])
def test_backends_pull_items_lazily_and_stream(backend, request):
    pulled = []

    def items():
        for i in range(40):
            pulled.append(i)
            yield i

    # the pool is the module's (its workers may be up already: the bounds hold either way)
    chosen = InProcessBackend() if backend == "inprocess" else request.getfixturevalue("pool")
    stream = chosen.imap_unordered(sweep_fakes.square, items())
    first = next(stream)
    # lazy: at most 2 per worker in flight, refilled for those done before the first yield
    assert len(pulled) <= 2 * 2 * 2
    seen = 1
    rest = []
    for out in stream:
        seen += 1
        assert len(pulled) <= seen + 2 * 2 * 2
        rest.append(out)
    assert sorted(item for item, _, _ in [first, *rest]) == list(range(40))
    assert all(result == item * item and error is None for item, result, error in [first, *rest])


def test_driver_memory_stays_flat(tmp_path):
    import tracemalloc

    def peak(n: int) -> int:
        sw = sweep_from_dict({"scenario": "paper", "seeds": n})
        out = tmp_path / f"{n}-{len(list(tmp_path.iterdir()))}"
        tracemalloc.start()
        try:
            run_sweep(sw, out, run_fn=sweep_fakes.trivial_run, progress=False)
            _, top = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert build_table(out, sw).rows[0]["n"] == n
        return top

    peak(10)  # imports and caches
    # the least of two: CPython's interned-string table (pathlib interns path components)
    # resizes now and then, a one-off few-MB transient that does not grow with the run count
    small, large = min(peak(60), peak(60)), min(peak(600), peak(600))
    assert large < 1.5 * small + 50_000, (small, large)


def test_make_backend_choices():
    assert isinstance(make_backend(), InProcessBackend)
    assert isinstance(make_backend(workers=1), InProcessBackend)
    with pytest.raises(ValueError, match="choose one"):
        make_backend(workers=2, scheduler="tcp://127.0.0.1:1")


def test_sigkill_mid_sweep_then_rerun_leaves_every_run_once(tmp_path):
    sweep_file = write_sweep(tmp_path, """
        scenario = "paper"
        seeds = 6
        [axes]
        "robots.count" = [3, 4]
        "field.diffusion" = [0.05, 0.1]
    """)
    out = tmp_path / "out"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(HERE)!r})
        from sweep_fakes import slow_fake_run
        from fieldseek.studies.backends import make_backend
        from fieldseek.studies.sweep import load_sweep
        from fieldseek.studies.sweep_runs import run_sweep
        with make_backend(workers=int(sys.argv[1])) as backend:
            run_sweep(load_sweep({str(sweep_file)!r}), {str(out)!r}, backend,
                      run_fn=slow_fake_run, progress=False)
    """)
    sw = load_sweep(sweep_file)
    expected = {s.key for s in sw.specs()}
    proc = subprocess.Popen([sys.executable, "-c", script, "2"], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while len(run_files(out)) < 5:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "the sweep wrote no runs"
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool workers
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done_before = {p.stem for p in run_files(out)}
    assert 5 <= len(done_before) < len(expected)
    for path in run_files(out):  # whatever was written is whole
        assert read_record(path, path.stem) is not None
    outcome = run_sweep(load_sweep(sweep_file), out, run_fn=sweep_fakes.fake_run,
                        progress=False)
    assert outcome.skipped == len(done_before)
    assert outcome.completed == len(expected) - len(done_before)
    assert {p.stem for p in run_files(out)} == expected
    assert [p.name for p in (out / RUNS).iterdir()
            if not p.name.endswith(".json") or p.name.startswith(".")] == []
    for spec in sw.specs():
        record = read_record(out / RUNS / f"{spec.key}.json", spec.key)
        assert record is not None and record["status"] == "ok" and record["seed"] == spec.seed


# ---------------------------------------------------------------------------------------------
# The real episode runner, the CLI and the report


def real_sweep_file(folder: Path, seeds: int = 2) -> Path:
    return write_sweep(folder, f"""
        name = "small"
        scenario = "paper"
        seeds = {seeds}
        {SMALL}
        [axes]
        "robots.count" = [3, 4]
        "planner.strategy" = ["proposed", "lawnmower"]
    """)


def test_real_episodes_through_the_cli_and_report(tmp_path, capsys):
    path = real_sweep_file(tmp_path)
    out = tmp_path / "out"
    assert cli_main(["sweep", str(path), "--out", str(out), "--save-results"]) == 0
    printed = capsys.readouterr().out
    assert printed == (out / "table.md").read_text()
    assert "| robots.count | planner.strategy | runs | n |" in printed
    assert "8 of 8 runs recorded, 0 failed." in printed
    lines = (out / "table.csv").read_text().splitlines()
    assert lines[0].split(",") == ["robots.count", "planner.strategy", *COLUMNS]
    assert [ln.split(",")[:4] for ln in lines[1:]] == [
        ["3", "proposed", "2", "2"], ["3", "lawnmower", "2", "2"],
        ["4", "proposed", "2", "2"], ["4", "lawnmower", "2", "2"]]
    table = build_table(out)
    for line, row in zip(lines[1:], table.rows, strict=True):  # full precision, plain numbers
        for text, column in zip(line.split(",")[2:], COLUMNS, strict=True):
            assert float(text) == row[column] and type(row[column]) in (int, float)

    from fieldseek.experiment.result import EpisodeResult
    from fieldseek.experiment.runner import run_episode

    sw = load_sweep(path)
    spec = next(s for s in sw.specs() if s.cell["planner.strategy"] == "lawnmower")
    record = json.loads((out / RUNS / f"{spec.key}.json").read_text())
    direct = run_episode(sw.scenario(spec.cell), strategy="lawnmower", seed=spec.seed).summary()
    assert without_timing(record) == {"status": "ok", "key": spec.key, "params": spec.cell,
                                      **without_timing(direct)}
    saved = EpisodeResult.load(out / RUNS / f"{spec.key}.nc")
    assert saved.strategy == "lawnmower" and saved.seed == spec.seed
    assert float(saved.mapping_error[-1]) == record["final_mapping_error"]

    # the same command again runs nothing and prints the same table
    assert cli_main(["sweep", str(path), "--out", str(out), "--save-results"]) == 0
    captured = capsys.readouterr()
    assert "0 runs done now" in captured.err and "8 already recorded" in captured.err
    assert captured.out == printed

    (out / "table.md").unlink()
    assert cli_main(["report", str(out)]) == 0
    assert capsys.readouterr().out == printed == (out / "table.md").read_text()
    for axis in ("robots.count", "planner.strategy"):
        png = out / "figures" / f"{axis}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert not list(out.rglob("*.tmp"))


def test_report_counts_missing_runs_of_an_interrupted_sweep(tmp_path, capsys):
    sw = sweep_from_dict(fake_sweep(seeds=2, counts=(3,), diffusions=(0.1,)))
    run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    run_files(tmp_path)[0].unlink()
    assert cli_main(["report", str(tmp_path), "--no-figures"]) == 0
    assert "1 of 2 runs recorded" in capsys.readouterr().out
    (row,) = build_table(tmp_path).rows
    assert (row["n"], row["missing"], row["final_mapping_error_std"]) == (1, 1, 0.0)


def test_a_methods_own_option_is_an_axis_by_its_dotted_path():
    # as a dotted key and as nested tables, the same path as --set's
    for axes in ({"planner.informative.detection": [10.0, 30.0],
                  "planner.strategy": ["informative"]},
                 {"planner": {"informative": {"detection": [10.0, 30.0]},
                              "strategy": ["informative"]}}):
        sw = sweep_from_dict({"scenario": "paper", "seeds": 1, "axes": axes})
        detections = sorted(sw.scenario(cell).planner.planner.informative.detection
                            for cell in sw.cells())
        assert detections == [10.0, 30.0]
    with pytest.raises(ScenarioError, match=r"planner\.informative_detection: moved to"):
        sweep_from_dict({"scenario": "paper", "seeds": 1,
                         "axes": {"planner.informative_detection": [10.0, 30.0]}})
