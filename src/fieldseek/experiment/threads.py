"""Threads inside an episode: one BLAS thread, so that parallel runs do not oversubscribe.

An episode's linear algebra is small (the ``plume`` fit's normal equations, a few tens of
unknowns; the ``enkf`` analysis, an ensemble of tens): OpenBLAS's threads cost more in
hand-offs than they gain, and a study runs one episode per core already. Measured on the
8-source plume episode, the default two OpenBLAS threads made it 2.3-2.7x slower (issue 22;
``benchmarks/cost.py`` re-measures it). So :func:`~fieldseek.experiment.runner.run_episode`
runs its loop under :func:`single_threaded_blas`, and every pool worker calls
:func:`pin_worker` first. ``threadpoolctl`` is the tool: numpy and scipy each load their own
OpenBLAS, and only a library's own call can change its thread count once it is loaded.

numba: no kernel of fieldseek is ``parallel=True``, so numba starts no threads of its own;
a plugin's parallel kernel takes ``NUMBA_NUM_THREADS`` or ``numba.set_num_threads``.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
from typing import Any

__all__ = ["BLAS_THREADS", "THREAD_VARIABLES", "pin_worker", "single_threaded_blas"]

#: BLAS threads inside an episode and in a worker process.
BLAS_THREADS = 1
#: The environment variables BLAS and OpenMP libraries read when they load.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@functools.lru_cache(maxsize=1)
def _controller(modules_loaded: int) -> Any:
    """A ``threadpoolctl.ThreadpoolController`` of the libraries loaded now.

    Building one scans the process's shared libraries (~3.6 ms, a third of a 300-step
    ``paper`` episode); it is kept while no Python module has been imported since
    (``modules_loaded`` is ``len(sys.modules)``): a BLAS loads with a module (numpy,
    ``scipy.linalg``).
    """
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def single_threaded_blas() -> contextlib.AbstractContextManager[object]:
    """A context in which every loaded BLAS library runs :data:`BLAS_THREADS` thread.

    Returns
    -------
    contextlib.AbstractContextManager
        A ``threadpoolctl`` limit for the BLAS libraries loaded now (numpy's and, once a
        mapper has imported ``scipy.linalg``, scipy's); the previous counts come back on
        exit. Entering it costs ~15 µs (the controller is kept between episodes).
    """
    limiter: contextlib.AbstractContextManager[object] = _controller(len(sys.modules)).limit(
        limits=BLAS_THREADS, user_api="blas")
    return limiter


def pin_worker() -> None:
    """Pin this worker process's BLAS and OpenMP threads to one, for good.

    Sets :data:`THREAD_VARIABLES` for the libraries the worker loads later (read when a
    library loads) and limits those already loaded (a spawned worker imports its driver's
    main module, often numpy with it, before its initializer runs).
    """
    for name in THREAD_VARIABLES:
        os.environ[name] = str(BLAS_THREADS)
    if "numpy" in sys.modules:  # only then is a BLAS loaded to limit
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=BLAS_THREADS)
