"""fieldseek: multi-robot source seeking and real-time reconstruction of advection-diffusion fields.

The public API::

    import fieldseek as fs
    sc = fs.load_scenario("paper")
    z = fs.simulate_field(sc, steps=200)
    res = fs.run_episode(sc, strategy="proposed", seed=0)
    res.save("run.nc")

The names below are imported when first used (PEP 562), so that ``import fieldseek`` costs
about what ``import numpy`` does: the episode core loads numpy, numba and scipy's linear
algebra; xarray, pandas, ``scipy.optimize``, matplotlib and Dask load only with the code that
needs them (writing a result, matching sources, plotting, a Dask sweep).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from fieldseek._version import __version__
from fieldseek.errors import EpisodeError, ScenarioError

if TYPE_CHECKING:
    from fieldseek.estimation.registry import available_mappers, build_mapper, register_mapper
    from fieldseek.experiment.reconstruct import Reconstruction, reconstruct
    from fieldseek.experiment.result import EpisodeResult
    from fieldseek.experiment.runner import run_episode
    from fieldseek.planning.registry import (
        available_strategies,
        build_planner,
        register_strategy,
    )
    from fieldseek.scenario import Scenario, builtin_scenarios, load_scenario
    from fieldseek.truth import simulate_field

#: Where each public name lives (imported on first access).
_LAZY = {
    "available_mappers": "fieldseek.estimation.registry",
    "build_mapper": "fieldseek.estimation.registry",
    "register_mapper": "fieldseek.estimation.registry",
    "EpisodeResult": "fieldseek.experiment.result",
    "Reconstruction": "fieldseek.experiment.reconstruct",
    "reconstruct": "fieldseek.experiment.reconstruct",
    "run_episode": "fieldseek.experiment.runner",
    "available_strategies": "fieldseek.planning.registry",
    "build_planner": "fieldseek.planning.registry",
    "register_strategy": "fieldseek.planning.registry",
    "Scenario": "fieldseek.scenario",
    "builtin_scenarios": "fieldseek.scenario",
    "load_scenario": "fieldseek.scenario",
    "simulate_field": "fieldseek.truth",
}

__all__ = [
    "EpisodeError", "EpisodeResult", "Reconstruction", "Scenario", "ScenarioError",
    "__version__",
    "available_mappers", "available_strategies", "build_mapper", "build_planner",
    "builtin_scenarios", "load_scenario", "register_mapper", "register_strategy",
    "reconstruct", "run_episode", "simulate_field",
]


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access (PEP 562).

    Parameters
    ----------
    name : str
        An attribute of the package.

    Returns
    -------
    object
        The public object of that name.

    Raises
    ------
    AttributeError
        For a name the package does not export.
    """
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'fieldseek' has no attribute {name!r}")
    return getattr(importlib.import_module(where), name)


def __dir__() -> list[str]:
    """The package's public names and its modules' attributes."""
    return sorted({*globals(), *__all__})
