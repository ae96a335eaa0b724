"""Execution back-ends behind one interface: in-process, a process pool, and Dask.

Every back-end maps a function over an iterable of items and yields ``(item, result, error)``
as results complete (not in submission order). Items are pulled lazily and at most a few per
worker are in flight, so the driver's memory stays flat however long the iterable is.

``error`` is not None only when the back-end itself lost the item (a Dask task that killed its
workers, or a task that could not be unpickled on a worker); exceptions raised inside a run are
caught by :func:`fieldseek.studies.sweep_runs.execute_run` and come back as ordinary results. A
failure that loses every pending item (a process pool whose worker died, a scheduler that went
away) raises :class:`BackendError`.

Randomness comes from each run's own seed, so every back-end gives the same results bit for bit.

Examples
--------
>>> with make_backend(workers=2) as backend:                       # doctest: +SKIP
...     for item, result, error in backend.imap_unordered(fn, items):
...         ...
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import shutil
import signal
import tempfile
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType
from typing import Any, TypeVar

__all__ = [
    "Backend",
    "BackendError",
    "DaskBackend",
    "InProcessBackend",
    "ProcessPoolBackend",
    "make_backend",
]

T = TypeVar("T")
R = TypeVar("R")

#: Items kept in flight per worker (enough to hide the driver's latency, few enough to stay flat).
IN_FLIGHT_PER_WORKER = 2


class BackendError(RuntimeError):
    """The back-end failed as a whole (workers or scheduler lost); pending items are lost."""


#: How often a worker checks that the process that started it is still alive, s.
PARENT_POLL_SECONDS = 0.5


def process_alive(pid: int) -> bool:
    """Tell whether process ``pid`` exists and is not a zombie.

    Parameters
    ----------
    pid : int
        A process id.

    Returns
    -------
    bool
        False once the process has ended (a zombie waiting to be reaped counts as ended, read
        from ``/proc`` where there is one).
    """
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def _exit_when_gone(pid: int) -> None:
    """Watchdog loop: end this process as soon as process ``pid`` has ended."""
    while True:
        if not process_alive(pid):
            os._exit(1)
        time.sleep(PARENT_POLL_SECONDS)


def watch_parent(driver: int | None = None) -> None:
    """Make this (worker) process exit when its driver dies.

    A daemon thread checks every :data:`PARENT_POLL_SECONDS` that the driver is alive: once it
    is gone (killed with SIGKILL, say) the worker exits at once, so no worker outlives its
    driver by more than a fraction of a second and the driver's semaphores in ``/dev/shm``
    are released by its resource tracker. Portable across POSIX systems, and unaffected by
    which thread of the driver started the worker (unlike ``prctl(PR_SET_PDEATHSIG)``, which
    fires when that thread ends).

    Parameters
    ----------
    driver : int, optional
        The driver's process id. Default: the parent process, which is the driver for the
        ``spawn`` start method; a ``forkserver`` worker's parent is the fork server, which
        lives as long as its workers do, so pass the driver's pid there.
    """
    pid = os.getppid() if driver is None else driver
    if pid <= 1:  # already orphaned (or started by init): nothing to watch
        return
    threading.Thread(target=_exit_when_gone, args=(pid,), name="fieldseek-driver-watch",
                     daemon=True).start()


def worker_setup(plugins: tuple[str, ...] = (), driver: int | None = None) -> None:
    """Initializer of every pool worker: watch the driver, ignore Ctrl-C, one BLAS thread.

    Ctrl-C in a terminal sends SIGINT to the whole process group; the driver handles it (it
    stops the pool and prints one line), so the workers ignore it instead of each printing a
    traceback.

    Parameters
    ----------
    plugins : tuple of str, optional
        Plugin modules to import (:func:`fieldseek.plugins.load_plugins`); a module that fails
        here fails again, with its message, in each run that needs it.
    driver : int, optional
        The driver's process id (default: the parent; see :func:`watch_parent`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(driver)
    from fieldseek.experiment.threads import pin_worker

    pin_worker()  # one BLAS thread per worker: the pool already uses every core
    if plugins:
        from fieldseek.plugins import PluginError, load_plugins

        with contextlib.suppress(PluginError):
            load_plugins(plugins)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this process for the block (in the main thread only).

    Processes started inside the block inherit the ignored disposition (Python keeps an
    inherited SIG_IGN), so Ctrl-C later reaches only the driver.

    Yields
    ------
    None
        While SIGINT is ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class Backend(ABC):
    """Runs a function over items somewhere and streams the results back as they complete.

    Use as a context manager, or call :meth:`close`.
    """

    #: Short description for messages, e.g. ``"process pool (2 workers)"``.
    description: str = "backend"

    @abstractmethod
    def imap_unordered(self, fn: Callable[[T], R],
                       items: Iterable[T]) -> Iterator[tuple[T, R | None, BaseException | None]]:
        """Apply ``fn`` to every item; yield ``(item, fn(item), None)`` as each completes.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function of one item.
        items : iterable
            Pulled lazily; each item must be picklable for out-of-process back-ends.

        Yields
        ------
        tuple of (item, result or None, exception or None)
            ``(item, None, exc)`` when the back-end lost that item.

        Raises
        ------
        BackendError
            When the back-end failed as a whole.
        """

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the workers (idempotent)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class InProcessBackend(Backend):
    """Run every item in the calling process, one after another."""

    description = "in-process"

    def imap_unordered(self, fn: Callable[[T], R],
                       items: Iterable[T]) -> Iterator[tuple[T, R | None, BaseException | None]]:
        """Apply ``fn`` to each item in turn (see :meth:`Backend.imap_unordered`)."""
        for item in items:
            yield item, fn(item), None


class ProcessPoolBackend(Backend):
    """A local pool of worker processes (``concurrent.futures``).

    Parameters
    ----------
    workers : int
        Number of worker processes, >= 1.
    context : {"spawn", "forkserver"}, optional
        Start method (default ``"spawn"``: no state is inherited from the driver). Scripts using
        it need the ``if __name__ == "__main__":`` guard.
    initializer : callable, optional
        Called once in each worker at start (e.g. to warm caches), after
        :func:`worker_setup`.
    plugins : tuple of str, optional
        Plugin modules each worker imports at start (:func:`worker_setup`).

    Notes
    -----
    Every worker exits when the driver dies, even by SIGKILL (:func:`watch_parent`), and
    ignores SIGINT (the driver handles Ctrl-C).
    """

    def __init__(self, workers: int, context: str = "spawn",
                 initializer: Callable[[], object] | None = None,
                 plugins: tuple[str, ...] = ()) -> None:
        if workers < 1:
            raise ValueError(f"workers = {workers}: must be >= 1")
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context = {context!r}: must be 'spawn' or 'forkserver'")
        self.workers = workers
        self.description = f"process pool ({workers} worker{'s' * (workers > 1)}, {context})"
        self._executor: ProcessPoolExecutor | None = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context(context),
            initializer=_pool_initializer, initargs=(tuple(plugins), initializer, os.getpid()))

    def imap_unordered(self, fn: Callable[[T], R],
                       items: Iterable[T]) -> Iterator[tuple[T, R | None, BaseException | None]]:
        """Apply ``fn`` in the pool (see :meth:`Backend.imap_unordered`)."""
        if self._executor is None:
            raise BackendError("the process pool is closed")
        executor = self._executor
        source = iter(items)
        limit = IN_FLIGHT_PER_WORKER * self.workers
        pending: dict[Future[R], T] = {}
        submitted = 0

        def fill() -> None:
            nonlocal submitted
            while len(pending) < limit:
                try:
                    item = next(source)
                except StopIteration:
                    return
                # the pool starts a worker in each of the first submits: one started while
                # SIGINT is ignored ignores it from its first instruction (see sigint_ignored)
                starting = submitted < self.workers
                try:
                    with sigint_ignored() if starting else contextlib.nullcontext():
                        pending[executor.submit(fn, item)] = item
                except BrokenProcessPool as err:
                    raise BackendError(f"a worker process died ({err})") from None
                submitted += 1

        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            finished = [(future, pending.pop(future)) for future in done]
            for future, _item in finished:
                if isinstance(future.exception(), BrokenProcessPool):
                    raise BackendError("a worker process died (killed, or out of memory)")
            fill()
            for future, item in finished:
                error = future.exception()
                if error is None:
                    yield item, future.result(), None
                else:
                    yield item, None, error

    def close(self) -> None:
        """Shut the pool down, cancelling items not yet started."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


def _pool_initializer(plugins: tuple[str, ...], initializer: Callable[[], object] | None,
                      driver: int) -> None:
    worker_setup(plugins, driver)
    if initializer is not None:
        initializer()


#: Dask settings for the workers of a ``LocalCluster`` this module starts (the dashboard is off,
#: so the statistical profiler and the frequent monitors only take the GIL from the runs).
LOCAL_WORKER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.gil.enabled": False,
}


#: ``dashboard_address`` of a local cluster's scheduler: any free port on loopback.
FREE_LOOPBACK_PORT = "127.0.0.1:0"
#: Prefix of the temporary folder a local cluster's workers use as ``local_directory``.
SCRATCH_PREFIX = "fieldseek-dask-"
#: Level of the ``distributed`` loggers in the workers a local cluster starts (read by
#: distributed when a worker process imports it; warnings of a stopping cluster are noise).
WORKER_LOG_LEVEL = "error"


@contextlib.contextmanager
def _quiet_worker_start() -> Iterator[None]:
    """Worker processes started inside log ``distributed`` only from :data:`WORKER_LOG_LEVEL`.

    The level goes through the environment (``DASK_LOGGING__DISTRIBUTED``), which the nannies'
    processes inherit and read when they import distributed; it is restored on exit.
    """
    name = "DASK_LOGGING__DISTRIBUTED"
    before = os.environ.get(name)
    os.environ[name] = WORKER_LOG_LEVEL
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = before


#: The loggers :func:`quiet_dask_logs` silences.
DASK_LOGGERS = ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                "distributed.client", "distributed.core", "tornado", "asyncio")


class DaskBackend(Backend):
    """A Dask ``distributed`` cluster: a new local one, or an existing one by address.

    Parameters
    ----------
    local : int, optional
        Start a ``LocalCluster`` of this many single-threaded worker processes on loopback
        (host 127.0.0.1, dashboard off, :data:`LOCAL_WORKER_CONFIG`); it is shut down by
        :meth:`close`.
    scheduler : str, optional
        Address of a running scheduler, e.g. ``"tcp://127.0.0.1:8786"``. Its workers must be
        able to import fieldseek (and the run function), and share the output folder's file
        system when results are saved.
    timeout : float, optional
        Seconds to wait for the connection, s.

    Raises
    ------
    BackendError
        When the cluster cannot be started or reached.
    """

    def __init__(self, *, local: int | None = None, scheduler: str | None = None,
                 timeout: float = 30.0) -> None:
        if (local is None) == (scheduler is None):
            raise ValueError("give exactly one of local= and scheduler=")
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - dask is in the dev and dask extras
            raise BackendError("the Dask back-end needs dask[distributed] "
                               "(pip install 'fieldseek[dask]')") from None
        self._cluster: Any = None
        self._client: Any = None
        self._scratch: str | None = None
        try:
            if local is not None:
                if local < 1:
                    raise ValueError(f"local = {local}: must be >= 1")
                import dask

                # the nannies pass the config on; the worker processes they start inherit
                # the ignored SIGINT, so Ctrl-C reaches only the driver
                # the scheduler's HTTP server (no dashboard) on a free loopback port: with
                # dashboard_address=None it takes 8787 and warns when that port is busy; the
                # scheduler's and workers' scratch space in a folder close() removes
                self._scratch = tempfile.mkdtemp(prefix=SCRATCH_PREFIX)
                with dask.config.set({**LOCAL_WORKER_CONFIG,
                                      "temporary-directory": self._scratch}), \
                        sigint_ignored(), _quiet_worker_start():
                    self._cluster = LocalCluster(n_workers=local, threads_per_worker=1,
                                                 processes=True, host="127.0.0.1",
                                                 dashboard_address=FREE_LOOPBACK_PORT,
                                                 scheduler_kwargs={"dashboard": False},
                                                 scheduler_port=0,
                                                 local_directory=self._scratch)
                self._client = Client(self._cluster, timeout=timeout)
                # the workers' own logs would print warnings and tracebacks when the driver
                # stops them mid-run (Ctrl-C); every run's error is in its record, and a lost
                # cluster is one BackendError line, so they log only CRITICAL messages
                self._client.run(quiet_dask_logs)
                self.description = f"dask LocalCluster ({local} workers)"
            else:
                self._client = Client(scheduler, timeout=timeout)
                self.description = f"dask scheduler {scheduler}"
        except (OSError, TimeoutError) as err:
            self.close()
            where = scheduler if scheduler is not None else "a LocalCluster"
            raise BackendError(f"cannot reach {where}: {err}") from None

    @property
    def client(self) -> Any:
        """The ``distributed.Client``."""
        return self._client

    def _threads(self) -> int:
        try:
            return max(1, sum(self._client.nthreads().values()))
        except Exception:  # noqa: BLE001 - only sizes the in-flight window
            return os.cpu_count() or 1

    def imap_unordered(self, fn: Callable[[T], R],
                       items: Iterable[T]) -> Iterator[tuple[T, R | None, BaseException | None]]:
        """Submit items to the cluster (see :meth:`Backend.imap_unordered`)."""
        from concurrent.futures import CancelledError

        from distributed import as_completed
        from distributed.comm.core import CommClosedError

        client = self._client
        source = iter(items)
        pending: dict[Any, T] = {}
        futures = as_completed()

        def submit_next() -> None:
            try:
                item = next(source)
            except StopIteration:
                return
            future = client.submit(fn, item, pure=False)
            pending[future.key] = item
            futures.add(future)

        for _ in range(max(4, IN_FLIGHT_PER_WORKER * self._threads())):
            submit_next()
        for future in futures:
            item = pending.pop(future.key)
            submit_next()
            try:
                result = future.result()
            except (CancelledError, CommClosedError, OSError) as err:
                raise BackendError(f"lost the Dask cluster ({type(err).__name__}: {err})") from None
            except Exception as err:  # noqa: BLE001 - the cluster lost this one item
                yield item, None, err
            else:
                yield item, result, None
            finally:
                future.release()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt | BackendError):
            quiet_dask_logs()  # closing a cluster mid-run logs warnings nobody needs then
        self.close()

    def close(self) -> None:
        """Close the client, and the local cluster if this back-end started it."""
        client = getattr(self, "_client", None)
        if client is not None:
            client.close()
            self._client = None
        if self._cluster is not None:
            levels = quiet_dask_logs()  # the nannies' farewells as the workers stop
            try:
                self._cluster.close()
            finally:
                self._cluster = None
                restore_log_levels(levels)
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
            self._scratch = None


def quiet_dask_logs() -> dict[str, int]:
    """Silence the ``distributed`` loggers of this process below CRITICAL (idempotent).

    ``asyncio`` too: a gather the client abandons when it closes mid-run is reported as "Task
    exception was never retrieved" (with its traceback) when its task is collected.

    Returns
    -------
    dict of str to int
        Each logger's level before (for :func:`restore_log_levels`).
    """
    import logging

    levels = {}
    for name in DASK_LOGGERS:
        logger = logging.getLogger(name)
        levels[name] = logger.level
        logger.setLevel(logging.CRITICAL)
    return levels


def restore_log_levels(levels: dict[str, int]) -> None:
    """Set the loggers back to the levels :func:`quiet_dask_logs` returned.

    Parameters
    ----------
    levels : dict of str to int
        Logger name -> level.
    """
    import logging

    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


def make_backend(*, workers: int | None = None, dask_local: int | None = None,
                 scheduler: str | None = None, plugins: tuple[str, ...] = ()) -> Backend:
    """The back-end chosen by at most one of the options (in-process when none is given).

    Parameters
    ----------
    workers : int, optional
        A local process pool of this many workers (1: in-process).
    dask_local : int, optional
        A new Dask ``LocalCluster`` of this many workers.
    scheduler : str, optional
        An existing Dask scheduler's address, ``tcp://HOST:PORT``.
    plugins : tuple of str, optional
        Plugin modules a process pool's workers import at start (every back-end's tasks also
        carry them, see :class:`fieldseek.studies.sweep_runs.RunTask`).

    Returns
    -------
    Backend
        The back-end (close it, or use it as a context manager).

    Raises
    ------
    ValueError
        When more than one option is given, or a count is below 1.
    BackendError
        When a Dask cluster cannot be started or reached.
    """
    given = [name for name, value in (("workers", workers), ("dask_local", dask_local),
                                      ("scheduler", scheduler)) if value is not None]
    if len(given) > 1:
        raise ValueError(f"choose one back-end, not {' and '.join(given)}")
    if dask_local is not None:
        return DaskBackend(local=dask_local)
    if scheduler is not None:
        return DaskBackend(scheduler=scheduler)
    if workers is not None and workers > 1:
        return ProcessPoolBackend(workers, plugins=plugins)
    if workers is not None and workers < 1:
        raise ValueError(f"workers = {workers}: must be >= 1")
    return InProcessBackend()
