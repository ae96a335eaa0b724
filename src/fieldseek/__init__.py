"""fieldseek: multi-robot source seeking and real-time reconstruction of advection-diffusion fields.

The public API::

    import fieldseek as fs
    sc = fs.load_scenario("paper")
    z = fs.simulate_field(sc, steps=200)
"""

from fieldseek.field.simulation import simulate_field
from fieldseek.scenario import Scenario, ScenarioError, builtin_scenarios, load_scenario

__version__ = "0.1.0"

__all__ = [
    "Scenario", "ScenarioError", "__version__", "builtin_scenarios", "load_scenario",
    "simulate_field",
]
