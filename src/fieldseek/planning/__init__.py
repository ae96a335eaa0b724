"""Path planning for the formation centre: source seeking, Algorithm 1 and baselines.

A planner is a frozen dataclass whose fields are its options, with ``init(ctx, rng) ->
state`` and ``step(state, obs, ctx, rng) -> (state, Command)``; build one by name with
:func:`build_planner`, or construct its class.
"""

from fieldseek.planning.base import (
    Command,
    DeclaredSource,
    Observation,
    Planner,
    PlanningContext,
    clamp_velocity,
    travel_velocity,
)
from fieldseek.planning.baselines import LawnmowerPlanner, RandomPlanner, lawnmower_waypoints
from fieldseek.planning.destination import (
    DestinationChoice,
    DestinationParams,
    first_visited_along,
    nearest_unvisited,
    select_destination,
)
from fieldseek.planning.proposed import GradientPlanner, ProposedPlanner
from fieldseek.planning.registry import (
    STRATEGIES,
    available_strategies,
    build_planner,
    register_strategy,
)
from fieldseek.planning.seeking import SeekParams, gradient_significance, local_maximum
from fieldseek.planning.visited import VisitedMap

__all__ = [
    "Command",
    "DeclaredSource",
    "DestinationChoice",
    "DestinationParams",
    "GradientPlanner",
    "LawnmowerPlanner",
    "Observation",
    "Planner",
    "PlanningContext",
    "ProposedPlanner",
    "RandomPlanner",
    "SeekParams",
    "STRATEGIES",
    "VisitedMap",
    "available_strategies",
    "build_planner",
    "clamp_velocity",
    "first_visited_along",
    "gradient_significance",
    "lawnmower_waypoints",
    "local_maximum",
    "nearest_unvisited",
    "register_strategy",
    "select_destination",
    "travel_velocity",
]
