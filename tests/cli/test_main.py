import json
import subprocess
import sys

import pytest

from fieldseek.cli.commands import main

SMALL = ["--steps", "40"]


def run_cli(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_run_writes_every_file(tmp_path, capsys):
    out = tmp_path / "r"
    code, stdout, _ = run_cli(["run", "paper", "--seed", "1", *SMALL, "--out", str(out)], capsys)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "strategy", "seed", "steps", "final_mapping_error",
                "final_normalized_error", "coverage", "sources_found", "source_errors",
                "wall_seconds", "steps_per_second"):
        assert key in summary, key
    assert summary["steps"] == 40 and summary["seed"] == 1
    for name in ("trajectory.png", "concentration.png", "mapping_error.png", "animation.gif"):
        assert (out / "figures" / name).stat().st_size > 1000, name
    assert (out / "result.nc").stat().st_size > 0
    assert not list(out.rglob(".*tmp*")), "temporary files left behind"
    assert "final mapping error" in stdout


def test_compare_writes_comparison_and_figure(tmp_path, capsys):
    out = tmp_path / "c"
    # 40 of the paper's 300 steps (what is checked is the files' contents and shapes, not
    # how far the episodes get): the mean curve has one value per step, 0 to 40.
    code, stdout, _ = run_cli(["compare", "paper", "--strategies", "proposed,random",
                               "--seeds", "2", "--workers", "1", "--set", "run.steps=40",
                               "--out", str(out)], capsys)
    assert code == 0
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["seeds"] == [0, 1]
    entry = doc["strategies"]["random"]["final_mapping_error"]
    assert len(entry["values"]) == 2 and entry["ci95"][0] <= entry["mean"] <= entry["ci95"][1]
    assert len(doc["strategies"]["proposed"]["mean_curve"]) == 41
    assert "proposed - random" in doc["paired"]
    assert (out / "figures" / "mapping_error.png").stat().st_size > 1000


def test_set_overrides_scenario_keys_and_is_recorded(tmp_path, capsys):
    out = tmp_path / "r"
    code, stdout, _ = run_cli(["run", "paper", "--set", "run.steps=12", "--set",
                               "robots.count=6", "--set", 'estimation.method="paper"',
                               "--set", "planner.strategy=random", "--no-animation",
                               "--out", str(out)], capsys)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 12 and summary["strategy"] == "random"
    assert summary["estimation_method"] == "paper"
    assert summary["overrides"] == ["run.steps=12", "robots.count=6",
                                    'estimation.method="paper"', "planner.strategy=random"]
    assert "paper / random / paper / seed 0: 12 steps" in stdout


@pytest.mark.parametrize(("text", "key", "value"), [
    ("run.steps=12", "run.steps", 12),
    ("field.advection=[0.1, -0.05]", "field.advection", [0.1, -0.05]),
    ('estimation.method="enkf"', "estimation.method", "enkf"),
    ("estimation.method=enkf", "estimation.method", "enkf"),
    ("planner.confidence = 0.02", "planner.confidence", 0.02),
    ("robots.sensing=true", "robots.sensing", True),
])
def test_parse_override_reads_toml_values(text, key, value):
    from fieldseek.cli.common import parse_override

    assert parse_override(text) == (key, value)


def test_simulate_writes_netcdf_and_strip(tmp_path, capsys):
    out = tmp_path / "s"
    code, _, _ = run_cli(["simulate", "advection", "--steps", "30", "--every", "10",
                          "--out", str(out)], capsys)
    assert code == 0
    import xarray as xr
    with xr.open_dataset(out / "field.nc") as ds:
        assert ds["concentration"].shape == (4, 100, 100)
    assert (out / "figures" / "snapshots.png").exists()


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["run", "no-such-scenario"], "no-such-scenario"),
        (["run", "--strategy", "teleport"], "teleport"),
        (["run", "--strategy", "teleport"], "for --strategy:"),
        (["run", "--strategy", "proposed,random"], "give one strategy"),
        (["run", "--seed", "-1"], "--seed"),
        (["run", "--steps", "abc"], "--steps"),
        (["compare", "--strategies", "proposed,nope"], "nope"),
        (["compare", "--seeds", "0"], "--seeds"),
        (["simulate", "--steps", "-3"], "--steps"),
        (["frobnicate"], "frobnicate"),
        (["run", "--bogus"], "--bogus"),
        (["run", "--set", "robots.count"], "--set"),
        (["run", "--set", "=3"], "--set"),
        (["run", "--set", "robots..count=3"], "--set"),
        (["run", "--set", "robots.cont=6"], "robots.cont"),
        (["compare", "--set", "robots.count=2"], "robots.count = 2"),
        (["simulate", "--set", "field.diffusion=-1"], "field.diffusion"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, named, capsys, tmp_path):
    code, stdout, stderr = run_cli([*args, "--out", str(tmp_path / "x")]
                                   if args[0] != "frobnicate" else args, capsys)
    assert code == 2
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert named in lines[0]
    assert not (tmp_path / "x").exists()


def test_bad_scenario_file_exits_2_naming_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\n[robots]\ncount = 2\n')
    code, _, stderr = run_cli(["run", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert stderr.strip().count("\n") == 0 and "robots.count = 2" in stderr
    assert not (tmp_path / "o").exists()


def test_console_script_exit_status_and_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fieldseek", "run", "nope"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


def test_ctrl_c_exits_130_with_one_line(tmp_path):
    # A real SIGINT to a long run: status 130 and one line, no traceback, no partial files.
    import os
    import signal
    import time

    code = ("import sys, fieldseek.experiment.runner as r\n"
            "real = r.run_episode\n"
            "def slow(*a, **k):\n"
            "    print('started', flush=True)\n"
            "    return real(*a, **k)\n"
            "r.run_episode = slow\n"
            "import fieldseek.cli.commands as c\n"
            "sys.exit(c.main(sys.argv[1:]))\n")
    out = tmp_path / "r"
    long = tmp_path / "long.toml"  # ~20 s of steps, few snapshots: within the memory check
    long.write_text('[[field.sources]]\nposition = [20.0, 30.0]\n[run]\nrecord_every = 100000\n')
    proc = subprocess.Popen([sys.executable, "-c", code, "run", str(long), "--steps", "500000",
                             "--out", str(out), "--no-animation"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ},
                            # SIGINT's default in the child, even under a shell that ignores it
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "started"
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert not (out / "summary.json").exists()


def test_scenarios_prints_each_description_up_to_a_whole_sentence(capsys):
    from fieldseek.cli.commands import main

    assert main(["scenarios"]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert rows["advection"].rstrip().endswith("grad z).")  # the comment's two lines, whole
    assert rows["paper"].rstrip().endswith("of the paper.")  # not its next sentence
