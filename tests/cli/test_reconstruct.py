"""``fieldseek reconstruct``: files written from a result or a CSV; bad files exit 2."""

from __future__ import annotations

import json

import pytest

from fieldseek.cli import main


def test_reconstruct_a_result_and_a_csv(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", "paper", "--steps", "30", "--no-animation", "--out", str(run),
                 "--set", "estimation.method=paper"]) == 0
    out = tmp_path / "rec"
    assert main(["reconstruct", str(run / "result.nc"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    ran = json.loads((run / "summary.json").read_text())
    assert summary["estimation_method"] == "paper"
    assert summary["final_mapping_error"] == pytest.approx(ran["final_mapping_error"],
                                                           rel=1e-12)
    assert (out / "reconstruction.nc").is_file()
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        "reconstruction.png", "reconstruction_error.png"]  # paper: no σ
    assert "30 steps from" in capsys.readouterr().out


@pytest.mark.parametrize(("text", "named"), [
    ("time,robot,x,value\n0,0,1,1\n", "no column 'y'"),
    ("time,robot,x,y,value\n0,0,1,1,0.5\n1,0,1,1,zz\n", "row 3: 'zz'"),
    ("time,robot,x,y,value\n0,0,500,1,0.5\n", "outside the domain"),
])
def test_a_bad_file_exits_2_in_one_line_and_writes_nothing(tmp_path, capsys, text, named):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    out = tmp_path / "out"
    assert main(["reconstruct", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert named in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_field_file_is_refused(tmp_path, capsys):
    sim = tmp_path / "sim"
    assert main(["simulate", "paper", "--steps", "10", "--out", str(sim)]) == 0
    capsys.readouterr()
    assert main(["reconstruct", str(sim / "field.nc"), "--out", str(tmp_path / "o")]) == 2
    assert "field file of `fieldseek simulate`" in capsys.readouterr().err
