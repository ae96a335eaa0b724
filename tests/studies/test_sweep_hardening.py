"""Sweeps at their edges: duplicate axes, leftover temporaries, locks, signals, orphaned workers."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SRC = HERE.parent.parent / "src"
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from sweep_fakes import fake_run  # noqa: E402

from fieldseek.cli.commands import main  # noqa: E402
from fieldseek.scenario import ScenarioError  # noqa: E402
from fieldseek.studies.sweep import sweep_from_dict  # noqa: E402
from fieldseek.studies.sweep_runs import RUNS, folder_lock, run_sweep  # noqa: E402

#: Small real episodes (~10 ms each), many of them, for the subprocess tests. The paper's
#: (compiled) reconstruction: these tests are about signals and workers, not the map, and the
#: default plume mapper takes 1-2 s on such an episode, which each test then waits for twice
#: (for the first records, and for the runs in flight to end when it stops the sweep).
SMALL = textwrap.dedent("""
    scenario = "paper"
    seeds = {seeds}
    [overrides]
    "domain.size" = [40, 40]
    "field.sources" = [{{position = [12.0, 25.0]}}, {{position = [30.0, 12.0]}}]
    "robots.start" = [6.0, 6.0]
    "run.steps" = 200
    "estimation.method" = "paper"
""")


def lines(text):
    return [line for line in text.splitlines() if line.strip()]


def env_with_src():
    path = os.pathsep.join(p for p in (str(SRC), str(HERE), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


# ---------------------------------------------------------------------------------------------
# A key given twice


def test_an_axis_given_both_dotted_and_as_a_table_is_refused():
    tree = tomllib.loads(textwrap.dedent("""
        scenario = "paper"
        [axes]
        "robots.count" = [3, 4]
        [axes.robots]
        count = [5, 6]
    """))
    with pytest.raises(ScenarioError) as info:
        sweep_from_dict(tree)
    message = str(info.value)
    assert message.startswith('sweep: axes."robots.count": given twice') and "\n" not in message
    assert '"robots.count"' in message and "[axes.robots] count" in message


def test_an_override_given_twice_is_refused():
    tree = {"scenario": "paper", "overrides": {"run.steps": 10, "run": {"steps": 20}}}
    with pytest.raises(ScenarioError, match=r'sweep: overrides."run.steps": given twice'):
        sweep_from_dict(tree)


def test_distinct_nested_axes_are_still_merged():
    tree = {"scenario": "paper", "axes": {"robots.count": [3, 4],
                                          "robots": {"speed": [1.0, 2.0]}}}
    assert sweep_from_dict(tree).axis_names == ["robots.count", "robots.speed"]


# ---------------------------------------------------------------------------------------------
# Temporaries of a killed sweep


def test_leftover_temporaries_are_removed_on_resume(tmp_path):
    sweep = sweep_from_dict({"scenario": "paper", "seeds": 2})
    out = tmp_path / "out"
    run_sweep(sweep, out, run_fn=fake_run, progress=False)
    runs = out / RUNS
    key = next(iter(sweep.specs())).key
    # the names io.atomic_path gives its temporaries
    leftovers = [runs / f".{key}.k3j9x_2a.tmp.json", runs / f".{key}.q8vz1m.tmp.nc"]
    for path in leftovers:
        path.write_text("half a record")
    keep = runs / "notes.txt"
    keep.write_text("mine")
    outcome = run_sweep(sweep, out, run_fn=fake_run, progress=False)
    assert outcome.skipped == 2
    assert not any(path.exists() for path in leftovers)
    assert keep.read_text() == "mine"


# ---------------------------------------------------------------------------------------------
# The lock comes before the back-end


def test_a_busy_folder_is_refused_before_any_worker_starts(tmp_path, capsys, monkeypatch):
    from fieldseek.cli import sweep as sweep_cli

    def no_backend(**kwargs):
        raise AssertionError("the back-end started before the lock was taken")

    monkeypatch.setattr(sweep_cli, "make_backend", no_backend)
    study = tmp_path / "study.toml"
    study.write_text('scenario = "paper"\nseeds = 2\n')
    out = tmp_path / "out"
    with folder_lock(out):
        code = main(["sweep", str(study), "--workers", "2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and len(lines(err)) == 1 and "another sweep is running" in err, err
    assert not (out / RUNS).exists()


# ---------------------------------------------------------------------------------------------
# Signals: workers die with the driver; Ctrl-C is one line


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.add(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _default_sigint() -> None:
    """In the child: SIGINT's default action, even when the suite was started ignoring it.

    A process started from a non-interactive shell's background job inherits SIGINT ignored,
    and Python then installs no KeyboardInterrupt handler: the Ctrl-C these tests send would
    do nothing.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_records(proc: subprocess.Popen, runs: Path, count: int, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while len(list(runs.glob("*.json"))) < count:
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode() if proc.stderr else "ended")
        assert time.monotonic() < deadline, "the sweep wrote no runs"
        time.sleep(0.05)


def _descendants(pid: int) -> set[int]:
    found, frontier = set(), [pid]
    while frontier:
        children = _children(frontier.pop())
        found |= children
        frontier.extend(children)
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("command", ["sweep", "compare"])
def test_pool_workers_exit_when_the_driver_is_killed(command, tmp_path):
    """The sweep's pool (spawn: workers are the driver's children) and compare's (forkserver:
    they are the fork server's, which lives as long as they do)."""
    study = tmp_path / "study.toml"
    study.write_text(SMALL.format(seeds=3000))
    out = tmp_path / "out"
    args = {"sweep": ["sweep", str(study)],
            "compare": ["compare", "paper", "--seeds", "2000"]}[command]
    proc = subprocess.Popen([sys.executable, "-m", "fieldseek", *args, "--workers", "2",
                             "--out", str(out)], env=env_with_src(), start_new_session=True,
                            preexec_fn=_default_sigint, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        if command == "sweep":
            _wait_for_records(proc, out / RUNS, 2, 90)
        else:  # resource tracker, fork server and two workers
            deadline = time.monotonic() + 90
            while len(_descendants(proc.pid)) < 4:
                assert proc.poll() is None and time.monotonic() < deadline, "no workers"
                time.sleep(0.1)
        started = _descendants(proc.pid)
        assert len(started) >= 3  # two workers (and multiprocessing's helpers)
        os.kill(proc.pid, signal.SIGKILL)  # the driver alone
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while any(_alive(pid) for pid in started) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [pid for pid in started if _alive(pid)]
    finally:
        with contextlib.suppress(ProcessLookupError):  # whatever survived a failed check
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert not left, f"processes {left} outlived their driver"


def _interrupt_sweep(tmp_path: Path, backend: list[str], early: bool) -> tuple[int, str]:
    """Ctrl-C a sweep while its workers start (``early``) or once runs are recorded."""
    study = tmp_path / "study.toml"
    study.write_text(SMALL.format(seeds=3000))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "fieldseek", "sweep", str(study), *backend,
                             "--out", str(out)], env=env_with_src(), start_new_session=True,
                            preexec_fn=_default_sigint, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    assert proc.stderr is not None
    try:
        if early:  # the header is printed once the back-end is up; the pool's workers then
            header = proc.stderr.readline()  # start on the first runs, importing fieldseek
            time.sleep(0.5)
        else:
            header = b""
            _wait_for_records(proc, out / RUNS, 2, 90)
        os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, (header + err).decode()


@pytest.mark.parametrize("early", [True, False], ids=["workers-starting", "running"])
def test_ctrl_c_in_a_pool_sweep_is_one_line(tmp_path, early):
    code, err = _interrupt_sweep(tmp_path, ["--workers", "2"], early)
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert lines(err)[1:] == ["fieldseek: interrupted (every file written so far is whole)"], err


def test_ctrl_c_in_a_dask_local_sweep_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    code, err = _interrupt_sweep(tmp_path, ["--dask-local", "2"], early=False)
    assert code == 130, err
    assert "WARNING" not in err and "Traceback" not in err, err
    assert lines(err)[1:] == ["fieldseek: interrupted (every file written so far is whole)"], err



def test_process_alive_counts_a_zombie_as_ended():
    from fieldseek.studies.backends import process_alive

    assert process_alive(os.getpid())
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while _alive(child.pid) and time.monotonic() < deadline:  # exited, not yet reaped
        time.sleep(0.05)
    assert not process_alive(child.pid)
    child.wait()
    assert not process_alive(child.pid)
