"""A policy as a planner: any ``policy(observation) -> action`` back into studies.

:class:`PolicyPlanner` builds the observation a Gymnasium environment of ``fieldseek.envs``
would hand its agent (the same builder, :class:`~fieldseek.agent.features.
AgentSpec`), asks the policy for an action and turns it into the centre velocity exactly as
the environment does. So ``run_episode(scenario, planner=PolicyPlanner(policy, spec),
seed=s)`` is the episode ``FieldSeek-v0`` runs with ``reset(seed=s)`` and the same policy
(tested), and ``fieldseek compare`` and sweeps can judge a learned policy beside
``proposed`` once it is registered by name (:func:`register_policy`).

The planner ends the episode where the environment terminates it for coverage (no
unvisited node left in Ω shrunk by the formation radius). It declares no sources: a policy
does not say where it thinks they are, so ``sources_found`` of its runs is 0 and
``planner.source_limit`` does not end them (the environment's ``sources_found`` counts the
true sources the centre came near).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fieldseek.agent.features import AgentSpec
from fieldseek.planning.base import Command, Observation, PlanningContext
from fieldseek.planning.registry import register_strategy
from fieldseek.scenario import Scenario

__all__ = ["PolicyPlanner", "register_policy"]

#: ``policy(observation) -> action``: the observation as the environment gives it (a dict of
#: float32 arrays or a flat vector), the action as the environment takes it.
Policy = Callable[[Any], Any]

#: Why a policy's episode ended before its budget.
OMEGA_VISITED = "no unvisited node left in the shrunk domain"


@dataclass(frozen=True)
class PolicyPlanner:
    """A planner that asks a policy for the centre's velocity.

    Parameters
    ----------
    policy : callable
        ``policy(observation) -> action``, as for the environment the spec describes.
    spec : AgentSpec
        The observation and action convention the policy was trained with (e.g.
        ``env.unwrapped.agent_spec``).
    name : str, optional
        Strategy name (default ``"policy"``), also every step's mode.
    """

    policy: Policy
    spec: AgentSpec
    name: str = "policy"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> None:
        """No state (a policy with memory keeps it itself); ``rng`` is not used."""
        return None

    def step(self, state: Any, obs: Observation, ctx: PlanningContext,
             rng: np.random.Generator) -> tuple[Any, Command]:
        """Ask the policy for this step's action.

        Parameters
        ----------
        state : None
            No state.
        obs : Observation
            This step's observation (filter estimates, centre, visited map, the map).
        ctx : PlanningContext
            Not used beyond the episode's facts already in the spec.
        rng : numpy.random.Generator
            Not used (a stochastic policy draws from its own generator).

        Returns
        -------
        state : None
            No state.
        command : Command
            The velocity of the policy's action (domain units / time); ``done`` when Ω is
            visited.
        """
        visited = obs.visited
        if self.spec.omega_visited(visited.kernel_buffers()[0], visited.count):
            return state, Command(np.zeros(2), self.name, done=True, reason=OMEGA_VISITED)
        action = self.policy(self.spec.observe(obs))
        return state, Command(self.spec.velocity(action, obs.centre), self.name)


def register_policy(name: str, policy: Policy, scenario: Scenario | None = None, *,
                    spec: AgentSpec | None = None, **spec_options: Any) -> None:
    """Register a policy as strategy ``name`` (for ``run_episode``, compare and sweeps).

    Parameters
    ----------
    name : str
        Strategy name.
    policy : callable
        ``policy(observation) -> action``.
    scenario : Scenario, optional
        The scenario whose :class:`AgentSpec` the policy was trained with (with
        ``spec_options`` such as ``crop=``); or give ``spec``.
    spec : AgentSpec, optional
        The spec itself.
    **spec_options
        Passed to :meth:`AgentSpec.from_scenario`.

    Notes
    -----
    Registration is per process: worker processes of ``--workers`` do not see it, so run
    such comparisons in-process (``workers=1``) or register in the workers.
    """
    if spec is None:
        if scenario is None:
            raise ValueError("give the scenario the policy was trained on, or its spec")
        spec = AgentSpec.from_scenario(scenario, **spec_options)
    planner = PolicyPlanner(policy, spec, name)
    register_strategy(name, lambda options: planner)
