"""fieldseek: multi-robot source seeking and real-time reconstruction of advection-diffusion fields.

The public API::

    import fieldseek as fs
    sc = fs.load_scenario("paper")
    z = fs.simulate_field(sc, steps=200)
    res = fs.run_episode(sc, strategy="proposed", seed=0)
    res.save("run.nc")
"""

from fieldseek._version import __version__
from fieldseek.errors import EpisodeError
from fieldseek.estimation.registry import available_mappers, build_mapper, register_mapper
from fieldseek.experiment.reconstruct import Reconstruction, reconstruct
from fieldseek.experiment.result import EpisodeResult
from fieldseek.experiment.runner import run_episode
from fieldseek.planning.registry import available_strategies, build_planner, register_strategy
from fieldseek.scenario import Scenario, ScenarioError, builtin_scenarios, load_scenario
from fieldseek.truth import simulate_field

__all__ = [
    "EpisodeError", "EpisodeResult", "Reconstruction", "Scenario", "ScenarioError",
    "__version__",
    "available_mappers", "available_strategies", "build_mapper", "build_planner",
    "builtin_scenarios", "load_scenario", "register_mapper", "register_strategy",
    "reconstruct", "run_episode", "simulate_field",
]
