"""Fake run functions for the sweep tests (importable by worker processes by module name).

The tests put this folder on ``sys.path``; spawned pool workers and Dask LocalCluster workers
inherit it, so functions here pickle by reference.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

#: ``robots.count`` for which :func:`fake_run` raises.
FAILING_COUNT = 5


def fake_run(scenario: Any, strategy: str, seed: int) -> dict[str, Any]:
    """A summary that depends only on the seed and the parameters; raises for one count."""
    count = scenario.robots.count
    if count == FAILING_COUNT:
        raise ValueError(f"boom: robots.count = {count}")
    rng = np.random.default_rng([seed, count, round(scenario.field.diffusion * 1e6),
                                 sum(map(ord, strategy))])
    error = 100.0 * count + float(rng.normal(0.0, 10.0))
    return {
        "scenario": scenario.name, "strategy": strategy, "seed": seed,
        "steps": scenario.run.steps, "final_mapping_error": error,
        "final_normalized_error": error / 1000.0, "coverage": float(rng.uniform()),
        "sources_found": int(rng.integers(0, 3)), "source_errors": [float(rng.uniform())],
        "wall_seconds": 0.001, "steps_per_second": float(rng.uniform(1e3, 2e3)),
        "path_length": float(rng.uniform(0, 50)),
        "check": [count, scenario.field.diffusion, seed],
    }


def slow_fake_run(scenario: Any, strategy: str, seed: int) -> dict[str, Any]:
    """:func:`fake_run` after a pause of 0.15 s (for the kill-and-resume test)."""
    time.sleep(0.15)
    return fake_run(scenario, strategy, seed)


def square(x: int) -> int:
    """For the back-end tests."""
    return x * x


def trivial_run(scenario: Any, strategy: str, seed: int) -> dict[str, Any]:
    """A run that does no work (for the driver-memory test)."""
    return {"scenario": scenario.name, "strategy": strategy, "seed": seed, "steps": 0,
            "final_mapping_error": float(seed), "final_normalized_error": 0.0,
            "coverage": 0.0, "sources_found": 0, "source_errors": [], "wall_seconds": 0.0,
            "steps_per_second": 0.0, "path_length": 0.0}
