"""Scenarios: frozen dataclasses read from TOML and validated at the boundary.

A scenario file has the sections ``[domain]``, ``[field]`` (with ``[[field.sources]]``),
``[robots]``, ``[planner]``, ``[estimation]`` and ``[run]`` (DESIGN.md §4); a method's own
options are a subtable named after it (``[planner.informative]``, ``[estimation.plume]``).
Every key has a type, a default and a valid range declared once, as a field of the dataclass
that uses it (:mod:`fieldseek.options`); a bad key or value raises :class:`ScenarioError`
with one line naming it, e.g. ``robots.count = 2: must be an integer >= 3 and <= 10000``.

Modules: ``config`` (the sections' dataclasses), ``schema`` (:class:`Scenario`, and a key
tree into one, checked once), ``files`` (built-ins, files and the ``base`` chain),
``keys`` (the key listing generated from the classes).
"""

from fieldseek.errors import ScenarioError
from fieldseek.scenario.config import (
    MAX_SEED,
    MIN_ACTIVE_ROBOTS,
    DomainConfig,
    EstimationConfig,
    FieldConfig,
    PlannerConfig,
    RobotsConfig,
    RunConfig,
    SourceConfig,
)
from fieldseek.scenario.files import (
    builtin_scenarios,
    load_scenario,
    scenario_summary,
    scenario_template,
)
from fieldseek.scenario.schema import MOVED, Scenario, scenario_from_dict

__all__ = ["MAX_SEED", "MIN_ACTIVE_ROBOTS", "MOVED", "DomainConfig", "EstimationConfig",
           "FieldConfig", "PlannerConfig", "RobotsConfig", "RunConfig", "Scenario",
           "ScenarioError", "SourceConfig", "builtin_scenarios", "load_scenario",
           "scenario_from_dict", "scenario_summary", "scenario_template"]
