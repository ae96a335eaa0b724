"""Output folders and named files at their edges: links inside --out, odd files, bad manifests."""

from __future__ import annotations

import json
import os
import sys
import threading
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "studies"
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from sweep_fakes import fake_run  # noqa: E402

from fieldseek.cli.commands import main  # noqa: E402
from fieldseek.experiment.io import (  # noqa: E402
    FileSizeError,
    OutputFolderError,
    check_writable_folder,
    read_small_text,
)
from fieldseek.studies.report import build_table  # noqa: E402
from fieldseek.studies.sweep import sweep_from_dict  # noqa: E402
from fieldseek.studies.sweep_runs import MANIFEST, RUNS, run_sweep  # noqa: E402

TINY_RUN = ["--set", "run.steps=3", "--set", "estimation.method=paper", "--no-animation"]


def one_line_exit_2(code: int, err: str) -> None:
    assert code == 2
    assert len([ln for ln in err.splitlines() if ln.strip()]) == 1, err


def test_a_link_to_a_folder_inside_out_is_refused_and_nothing_is_written_through_it(
        tmp_path, capsys):
    out, elsewhere = tmp_path / "o", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "figures").symlink_to("../elsewhere")
    code = main(["run", "paper", "--out", str(out), *TINY_RUN])
    err = capsys.readouterr().err
    one_line_exit_2(code, err)
    assert "figures" in err and "link" in err
    assert list(elsewhere.iterdir()) == [] and sorted(p.name for p in out.iterdir()) == [
        "figures"]


def test_a_link_deeper_inside_out_and_a_dangling_link_are_refused(tmp_path):
    out = tmp_path / "o"
    (out / "runs" / "deep").mkdir(parents=True)
    (out / "runs" / "deep" / "up").symlink_to(tmp_path)
    with pytest.raises(OutputFolderError, match=r"deep/up: a link to"):
        check_writable_folder(out)
    (out / "runs" / "deep" / "up").unlink()
    (out / "runs" / "gone").symlink_to(tmp_path / "missing")
    with pytest.raises(OutputFolderError, match=r"runs/gone: a link to"):
        check_writable_folder(out)


def test_the_out_folder_itself_may_be_a_link_and_a_link_to_a_file_is_replaced(tmp_path,
                                                                              capsys):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "named").symlink_to(real)
    keep = tmp_path / "keep.json"
    keep.write_text("untouched")
    (real / "summary.json").symlink_to(keep)
    # the folder holds a run's file name: replacing it takes --force (cli/common.staged_output)
    assert main(["run", "paper", "--out", str(tmp_path / "named"), "--force", *TINY_RUN]) == 0
    assert keep.read_text() == "untouched"  # the link was replaced, not written through
    assert not (real / "summary.json").is_symlink()
    assert json.loads((real / "summary.json").read_text())["steps"] == 3


def test_a_sweep_folder_with_a_linked_runs_folder_is_refused(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text('scenario = "paper"\nseeds = 1\n[overrides]\n"run.steps" = 2\n'
                     '"estimation.method" = "paper"\n')
    out, elsewhere = tmp_path / "o", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / RUNS).symlink_to(elsewhere)
    code = main(["sweep", str(study), "--out", str(out), "--workers", "1"])
    one_line_exit_2(code, capsys.readouterr().err)
    assert list(elsewhere.iterdir()) == []


def test_an_empty_out_is_refused_and_a_too_long_name_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_exit_2(main(["run", "paper", "--out", "", *TINY_RUN]), capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []
    code = main(["run", "paper", "--out", str(tmp_path / ("x" * 300)), *TINY_RUN])
    err = capsys.readouterr().err
    one_line_exit_2(code, err)
    assert "name too long" in err.lower()


def test_read_small_text_reads_only_regular_files_of_sane_size(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    done = threading.Event()

    def read():
        with pytest.raises(FileSizeError, match="not a regular file"):
            read_small_text(fifo)
        done.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(10.0)
    assert done.is_set(), "reading a FIFO blocked"
    with pytest.raises(FileSizeError, match="not a regular file"):
        read_small_text("/dev/zero")
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(2_000)  # sparse: no disk needed
    with pytest.raises(FileSizeError, match="2,000 bytes, more than the 1,000"):
        read_small_text(big, limit=1_000)
    assert read_small_text(big, limit=2_000) == "\0" * 2_000


def _sweep_folder(tmp_path: Path) -> Path:
    sw = sweep_from_dict({"scenario": "paper", "seeds": 2, "axes": {"robots.count": [3, 4]}})
    run_sweep(sw, tmp_path, run_fn=fake_run, progress=False)
    return tmp_path


@pytest.mark.parametrize("manifest", ["[]", "{}", '{"name": 5, "scenario": [], "seeds": "x"}',
                                      '{"scenario": "paper", "steps": 40}', "not json",
                                      '"just a string"'])
def test_report_on_a_bad_manifest_is_one_line_exit_2(tmp_path, capsys, manifest):
    out = _sweep_folder(tmp_path)
    (out / MANIFEST).write_text(manifest)
    code = main(["report", str(out), "--no-figures"])
    err = capsys.readouterr().err
    one_line_exit_2(code, err)
    assert MANIFEST in err


def test_report_refuses_a_manifest_that_is_a_fifo_or_declares_an_enormous_grid(tmp_path,
                                                                              capsys):
    out = _sweep_folder(tmp_path)
    data = json.loads((out / MANIFEST).read_text())
    data["axes"] = [[f"robots.count{i}", list(range(100))] for i in range(6)]  # 1e12 cells
    (out / MANIFEST).write_text(json.dumps(data))
    code = main(["report", str(out), "--no-figures"])
    err = capsys.readouterr().err
    one_line_exit_2(code, err)
    assert "runs, more than the" in err
    (out / MANIFEST).unlink()
    os.mkfifo(out / MANIFEST)
    code = main(["report", str(out), "--no-figures"])
    err = capsys.readouterr().err
    one_line_exit_2(code, err)
    assert "not a regular file" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_report_on_a_read_only_sweep_folder_is_one_line_exit_2(tmp_path, capsys):
    out = _sweep_folder(tmp_path)
    out.chmod(0o555)
    try:
        one_line_exit_2(main(["report", str(out), "--no-figures"]), capsys.readouterr().err)
    finally:
        out.chmod(0o755)


@pytest.mark.parametrize("bad", [None, "12.5 e_M", float("inf")])
def test_the_table_counts_honestly_a_record_whose_error_is_not_a_number(tmp_path, bad):
    out = _sweep_folder(tmp_path)
    first = sorted((out / RUNS).glob("*.json"))[0]
    record = json.loads(first.read_text())
    others = [json.loads(p.read_text()) for p in sorted((out / RUNS).glob("*.json"))[1:]]
    cell = record["params"]
    record["final_mapping_error"] = bad
    first.write_text(json.dumps(record) if bad != float("inf") else
                     json.dumps(record).replace("Infinity", "1e999"))
    row = next(r for r in build_table(out).rows
               if r["robots.count"] == str(cell["robots.count"]))
    same = [o for o in others if o["params"] == cell]
    assert (row["runs"], row["n"], row["invalid"]) == (2, 1, 1)
    assert row["final_mapping_error_mean"] == same[0]["final_mapping_error"]


def test_a_mean_is_nan_rather_than_over_fewer_values_than_n(tmp_path):
    out = _sweep_folder(tmp_path)
    first = sorted((out / RUNS).glob("*.json"))[0]
    record = json.loads(first.read_text())
    cell = record["params"]
    first.write_text(json.dumps(record).replace(f'"coverage": {record["coverage"]}',
                                                '"coverage": 1e999'))
    row = next(r for r in build_table(out).rows
               if r["robots.count"] == str(cell["robots.count"]))
    assert row["n"] == 2
    assert row["coverage_mean"] != row["coverage_mean"]  # NaN: one of the two is infinite


def test_the_status_line_says_how_many_records_are_invalid(tmp_path, capsys):
    out = _sweep_folder(tmp_path)
    first = sorted((out / RUNS).glob("*.json"))[0]
    record = json.loads(first.read_text())
    record["final_mapping_error"] = "text"
    first.write_text(json.dumps(record))
    assert main(["report", str(out), "--no-figures"]) == 0
    assert "4 of 4 runs recorded, 0 failed, 1 invalid" in capsys.readouterr().out
