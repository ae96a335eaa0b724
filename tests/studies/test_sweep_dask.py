"""Sweeps on Dask: a LocalCluster, and a cluster started outside the process."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from sweep_fakes import FAILING_COUNT, fake_run  # noqa: E402
from test_sweep import SMALL, cli_main, records_by_key, table_values  # noqa: E402
from test_sweep_hardening import env_with_src  # noqa: E402

from fieldseek.studies import backends  # noqa: E402
from fieldseek.studies.backends import Backend, BackendError, DaskBackend  # noqa: E402
from fieldseek.studies.sweep import load_sweep, sweep_from_dict  # noqa: E402
from fieldseek.studies.sweep_runs import RUNS, run_sweep  # noqa: E402

DASK = Path(sys.executable).with_name("dask")


def small_sweep(folder: Path) -> Path:
    path = folder / "small.toml"
    path.write_text(textwrap.dedent(f"""
        name = "small"
        scenario = "paper"
        seeds = 2
        {SMALL}
        [axes]
        "robots.count" = [3, 4]
        "planner.strategy" = ["proposed", "random"]
    """), encoding="utf-8")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def small_in_process(tmp_path_factory) -> tuple[Path, Path]:
    """The small sweep's file, and the folder of its in-process run (what every Dask run of
    it must give); run once for the tests of this module."""
    folder = tmp_path_factory.mktemp("small")
    path = small_sweep(folder)
    run_sweep(load_sweep(path), folder / "inproc", progress=False)
    return path, folder / "inproc"


@pytest.fixture(scope="module")
def local_cluster() -> Iterator[DaskBackend]:
    """One ``DaskBackend(local=2)`` for the LocalCluster tests: a cluster takes seconds to
    start and to stop; each test still runs its own sweeps on it."""
    with DaskBackend(local=2) as backend:
        yield backend


class _Borrowed(Backend):
    """The module's cluster lent to the command line: the command's ``with`` leaves it open."""

    def __init__(self, backend: DaskBackend) -> None:
        self.backend, self.description = backend, backend.description
        self.closed = False

    def imap_unordered(self, fn, items):
        return self.backend.imap_unordered(fn, items)

    def close(self) -> None:
        self.closed = True


def test_unreachable_scheduler_is_one_clear_error():
    with pytest.raises(BackendError, match="cannot reach tcp://127.0.0.1"):
        DaskBackend(scheduler=f"tcp://127.0.0.1:{free_port()}", timeout=1.0)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """Stop a process group we started: SIGTERM, then SIGKILL after 10 s."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_external_cluster_via_scheduler_option(small_in_process, tmp_path, capsys):
    path, in_process = small_in_process
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs: list[subprocess.Popen[bytes]] = []
    # They run in another folder: a relative PYTHONPATH would resolve there, and the
    # worker would import whatever fieldseek is installed instead of the code under test.
    env = env_with_src()
    try:
        with open(logs / "scheduler.log", "wb") as log:
            procs.append(subprocess.Popen(
                [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                 "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT,
                start_new_session=True, cwd=tmp_path, env=env))
        deadline = time.monotonic() + 30
        while True:  # wait until the scheduler listens
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert procs[0].poll() is None, (logs / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        with open(logs / "worker.log", "wb") as log:
            procs.append(subprocess.Popen(
                [str(DASK), "worker", address, "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT,
                start_new_session=True, cwd=tmp_path, env=env))
        code = cli_main(["sweep", str(path), "--out", str(tmp_path / "ext"),
                         "--scheduler", address])
        captured = capsys.readouterr()
        assert code == 0, captured.err
        assert f"dask scheduler {address}" in captured.err
        assert "8 of 8 runs recorded, 0 failed." in captured.out
    finally:
        for proc in reversed(procs):
            _stop(proc)
    assert all(proc.poll() is not None for proc in procs)
    assert table_values(tmp_path / "ext") == table_values(in_process)
    assert len(list((tmp_path / "ext" / RUNS).glob("*.json"))) == 8


def test_local_cluster_gives_the_same_table_as_in_process(small_in_process, local_cluster,
                                                          tmp_path, capsys, monkeypatch):
    """``--dask-local 2`` through the command line; the LocalCluster the command asks for
    (make_backend's own call, checked) is the module's."""
    path, in_process = small_in_process
    asked: list[dict] = []
    lent: list[_Borrowed] = []

    def module_cluster(**kwargs):
        asked.append(kwargs)
        lent.append(_Borrowed(local_cluster))
        return lent[-1]

    monkeypatch.setattr(backends, "DaskBackend", module_cluster)
    assert cli_main(["sweep", str(path), "--out", str(tmp_path / "dask"),
                     "--dask-local", "2"]) == 0
    assert asked == [{"local": 2}] and lent[0].closed
    captured = capsys.readouterr()
    assert "dask LocalCluster (2 workers)" in captured.err
    assert "8 of 8 runs recorded, 0 failed." in captured.out
    assert table_values(tmp_path / "dask") == table_values(in_process)
    assert records_by_key(tmp_path / "dask") == records_by_key(in_process)


def test_local_cluster_records_failures_and_streams_many_runs(local_cluster, tmp_path):
    sw = sweep_from_dict({"scenario": "paper", "seeds": 10,
                          "axes": {"robots.count": [3, FAILING_COUNT, 4]}})
    backend = local_cluster
    assert backend.client.scheduler.address.startswith("tcp://127.0.0.1:")
    assert backend.client.dashboard_link is None or "127.0.0.1" in backend.client.dashboard_link
    outcome = run_sweep(sw, tmp_path, backend, run_fn=fake_run, progress=False)
    assert (outcome.completed, outcome.failed) == (30, 10)
    run_sweep(sw, tmp_path / "ref", run_fn=fake_run, progress=False)
    strip = {"traceback"}
    a, b = records_by_key(tmp_path), records_by_key(tmp_path / "ref")
    assert {k: {f: v for f, v in r.items() if f not in strip} for k, r in a.items()} == \
        {k: {f: v for f, v in r.items() if f not in strip} for k, r in b.items()}


#: The port Dask's HTTP server takes by default (the dashboard's).
DASK_DEFAULT_HTTP_PORT = 8787


@contextlib.contextmanager
def port_taken(port: int) -> Iterator[None]:
    """Hold ``port`` on every interface (when another process holds it, it is taken anyway)."""
    with socket.socket() as s:
        with contextlib.suppress(OSError):
            s.bind(("0.0.0.0", port))
            s.listen()
        yield


@pytest.mark.slow
def test_dask_local_is_quiet_with_port_8787_taken_and_leaves_no_scratch(tmp_path):
    """--dask-local: no Dask warning on stderr (port 8787 busy, workers stopping), exit 0, and
    no dask-scratch-space left in $TMPDIR."""
    path = tmp_path / "one.toml"
    path.write_text(textwrap.dedent(f"""
        name = "one"
        scenario = "paper"
        seeds = 1
        {SMALL}
        [axes]
        "robots.count" = [3, 4]
    """), encoding="utf-8")
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    with port_taken(DASK_DEFAULT_HTTP_PORT):
        proc = subprocess.run([sys.executable, "-m", "fieldseek", "sweep", str(path), "--out",
                               str(tmp_path / "o"), "--dask-local", "2"],
                              env={**env_with_src(), "TMPDIR": str(scratch)},
                              capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    err = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(err) == 2 and err[0].startswith("sweep one: ") and "2 runs done now" in err[1], \
        proc.stderr
    assert not any(word in proc.stderr for word in ("arning", "distributed", "8787", "nanny"))
    assert list(scratch.iterdir()) == []
