"""One BLAS thread inside an episode and in every worker."""

import subprocess
import sys

from threadpoolctl import threadpool_info

import fieldseek as fs


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


class _Probe:
    """The scenario's planner, noting the BLAS thread counts at every step."""

    name = "probe"

    def __init__(self, inner):
        self.inner, self.seen = inner, []

    def init(self, ctx, rng):
        return self.inner.init(ctx, rng)

    def step(self, state, obs, ctx, rng):
        self.seen.append(_blas_threads())
        return self.inner.step(state, obs, ctx, rng)


def test_an_episode_runs_one_blas_thread_and_restores_the_count_after(small_scenario):
    import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS, as a mapper loads it)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"):  # as on a machine of 2+ cores
        before = _blas_threads()
        probe = _Probe(small_scenario.planner.planner)
        fs.run_episode(small_scenario, seed=0, steps=5, planner=probe)
        assert probe.seen and all(counts and set(counts) == {1} for counts in probe.seen)
        assert _blas_threads() == before


def test_a_pool_worker_pins_its_blas_and_openmp_threads():
    probe = ("import numpy, os\n"
             "from fieldseek.studies.backends import worker_setup\n"
             "from threadpoolctl import threadpool_info\n"
             "worker_setup()\n"
             "import scipy.linalg\n"  # loaded after the pin: the environment holds it
             "print(sorted({i['num_threads'] for i in threadpool_info()}),"
             " os.environ['OMP_NUM_THREADS'])")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, env={**__import__("os").environ,
                                          "OPENBLAS_NUM_THREADS": "2"})
    assert out.stdout.split() == ["[1]", "1"]
