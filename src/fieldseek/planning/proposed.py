"""The ``proposed`` planner (seeking + destination selection) and the ``gradient`` ablation.

``proposed`` alternates SEEK (the controller (5) until the source test fires) and EXPLORE
(straight travel at v_c to a destination chosen by Algorithm 1), starting in SEEK. A seek
leg ends on a new source (declared, then a destination is chosen), at a known source (local
maximum within the duplicate radius, or, with ``stop_at_declared``, a gradient pointing at
one), or after ``window`` steps without a significant gradient. A leg ended at a known
source jumps away from it: Algorithm 1 then draws among the candidates not within 90° of the
gradient (or of the nearest declared source, with no significant gradient), the paper being
silent on what follows a known source (see :mod:`~fieldseek.planning.destination`). The
episode ends when ``source_limit`` sources are declared or no unvisited node is left to go
to. In a wind, a declared source is looked for anywhere between where it was declared and
where its plume has drifted (an emitter's maximum stays put): see
:func:`~fieldseek.planning.base.declared_trails`.

``gradient`` is seeking alone: it climbs until its first local maximum, declares it and then
holds there (zero velocity; done if ``source_limit`` is reached). Holding rather than
continuing to climb keeps one declaration per run and a reproducible end state; with a
drifting (advected) plume, continuing to climb would track it instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from fieldseek.field.grid import FloatArray
from fieldseek.options import shared
from fieldseek.planning.base import (
    Command,
    DeclaredSource,
    Observation,
    PlanningContext,
    declared_trails,
    travel_velocity,
)
from fieldseek.planning.destination import DestinationParams, select_destination
from fieldseek.planning.seeking import SeekParams, SeekState, gradient_significance, seek_step

__all__ = ["GradientPlanner", "GradientState", "ProposedPlanner", "ProposedState"]

ARRIVAL_STEPS = 1.0
"""A destination is reached within this many step lengths (speed * dt)."""

EXPLORE_BUDGET_FACTOR = 2.0
"""An EXPLORE leg is abandoned (treated as arrived) after this many times its ideal steps."""


def _limit_reached(count: int, ctx: PlanningContext) -> bool:
    return ctx.source_limit is not None and count >= ctx.source_limit


def _limit_reason(ctx: PlanningContext) -> str:
    return f"planner.source_limit = {ctx.source_limit} sources declared"


#: Why ``proposed`` ends when Algorithm 1 and its fallbacks find nowhere to go.
NOWHERE_TO_GO = ("Algorithm 1 found no unvisited destination the formation can reach (every "
                 "candidate, the grown rings and the nearest unvisited node failed)")


def _uphill_to_declared(obs: Observation, sources: tuple[DeclaredSource, ...],
                        params: SeekParams) -> FloatArray | None:
    """The direction of the declared source a leg ended at.

    ∇ẑ when it is significant (it then aims at one), else toward the nearest declared
    position; None with none declared.
    """
    if gradient_significance(obs.gradient, obs.gradient_cov) >= params.gradient_significance:
        return np.asarray(obs.gradient, dtype=np.float64)
    if not sources:
        return None
    offsets = np.array([s.position for s in sources]) - obs.centre
    return np.asarray(offsets[int(np.argmin(np.hypot(offsets[:, 0], offsets[:, 1])))])


def _declare(peak: FloatArray, obs: Observation) -> DeclaredSource:
    return DeclaredSource(position=np.asarray(peak, dtype=np.float64), step=obs.step,
                          value=float(obs.value))


@dataclass(frozen=True)
class ProposedState:
    """State of :class:`ProposedPlanner`.

    Parameters
    ----------
    mode : {"seek", "explore"}
        Current mode.
    seek : SeekState
        The current seek leg.
    sources : tuple of DeclaredSource
        Sources declared so far.
    destination : ndarray, shape (2,) or None
        Current destination while exploring, domain units.
    explore_left : int
        Steps left before the EXPLORE leg is abandoned.
    done : bool
        True once the planner has ended the episode.
    """

    mode: Literal["seek", "explore"] = "seek"
    seek: SeekState = field(default_factory=SeekState)
    sources: tuple[DeclaredSource, ...] = ()
    destination: FloatArray | None = None
    explore_left: int = 0
    done: bool = False


def _arrived(dest: FloatArray, explore_left: int, obs: Observation,
             ctx: PlanningContext) -> bool:
    """Tell whether an EXPLORE leg has reached ``dest`` or run out of steps."""
    dist = math.hypot(dest[0] - obs.centre[0], dest[1] - obs.centre[1])
    return dist <= ARRIVAL_STEPS * ctx.step_length or explore_left <= 0


def _explore_on(state: ProposedState) -> ProposedState:
    """The state one EXPLORE step later (built directly: ``dataclasses.replace`` costs ~6 µs)."""
    return ProposedState(mode=state.mode, seek=state.seek, sources=state.sources,
                         destination=state.destination, explore_left=state.explore_left - 1)


def _finished(state: ProposedState) -> ProposedState:
    """The same state, marked done."""
    return ProposedState(mode=state.mode, seek=state.seek, sources=state.sources,
                         destination=state.destination, explore_left=state.explore_left,
                         done=True)


@dataclass(frozen=True)
class ProposedPlanner:
    """Gradient seeking (5) with destination selection (Algorithm 1) between sources.

    Parameters
    ----------
    seek : SeekParams
        Controller and source-test hyperparameters.
    destination : DestinationParams
        Algorithm 1 hyperparameters.
    """

    seek: SeekParams = shared(SeekParams)
    destination: DestinationParams = shared(DestinationParams)
    name: str = "proposed"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> ProposedState:
        """Return the initial state (SEEK, nothing declared); ``rng`` is not used."""
        return ProposedState()

    def step(
        self, state: ProposedState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator,
    ) -> tuple[ProposedState, Command]:
        """Advance one step; see the module docstring for the mode logic.

        Parameters
        ----------
        state : ProposedState
            Mode, seek leg, declared sources, destination and EXPLORE budget so far.
        obs : Observation
            This step's observation: centre (domain units), filter estimates ẑ, ∇ẑ and
            its covariance (for seeking) and the visited map (for destination selection).
        ctx : PlanningContext
            Speed, step duration, margin, scope width and source limit.
        rng : numpy.random.Generator
            Source of the destination draw of Algorithm 1 (one uniform per selection);
            not used on steps that choose no destination.

        Returns
        -------
        state : ProposedState
            The next state.
        command : Command
            Velocity (domain units / time), mode, and the destination / source set on the
            step they are chosen / declared.
        """
        if state.done:
            return state, Command(np.zeros(2), state.mode, done=True)
        dest = state.destination if state.mode == "explore" else None
        if dest is not None and not _arrived(dest, state.explore_left, obs, ctx):
            return _explore_on(state), Command(travel_velocity(obs.centre, dest, ctx), "explore")
        here = declared_trails(state.sources, obs.step, ctx)
        leg = state.seek if state.mode == "seek" else SeekState()
        seek_state, v, event, peak = seek_step(leg, obs, here, self.seek, ctx)
        source = _declare(peak, obs) if event == "source" and peak is not None else None
        sources = state.sources if source is None else (*state.sources, source)
        state = ProposedState(mode="seek", seek=seek_state, sources=sources)
        if source is not None and _limit_reached(len(sources), ctx):
            return _finished(state), Command(np.zeros(2), "seek", True, None, source,
                                             _limit_reason(ctx))
        if event == "climb":
            return state, Command(v, "seek", source=source)
        away = (_uphill_to_declared(obs, here, self.seek)
                if event == "revisit" and self.destination.away else None)
        return self._explore(state, obs, ctx, rng, source, away)

    def choose_destination(self, obs: Observation, ctx: PlanningContext,
                           rng: np.random.Generator,
                           away: FloatArray | None = None) -> FloatArray | None:
        """Where to explore next: Algorithm 1 with its fallbacks (a subclass may override).

        Parameters
        ----------
        obs : Observation
            This step's observation (centre and visited map).
        ctx : PlanningContext
            Margin of the shrunk domain.
        rng : numpy.random.Generator
            Source of Algorithm 1's draw.
        away : ndarray, shape (2,), optional
            Direction of a declared source uphill from r_c: no candidate within 90° of it
            (unless none is left).

        Returns
        -------
        ndarray, shape (2,), or None
            The destination, domain units; None when no unvisited node can be reached.
        """
        return select_destination(obs.centre, obs.visited, ctx.margin, self.destination,
                                  rng, away).destination

    def _explore(
        self, state: ProposedState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator, source: DeclaredSource | None,
        away: FloatArray | None = None,
    ) -> tuple[ProposedState, Command]:
        dest = self.choose_destination(obs, ctx, rng, away)
        if dest is None:
            return _finished(state), Command(np.zeros(2), "seek", True, None, source,
                                             NOWHERE_TO_GO)
        ideal = math.hypot(dest[0] - obs.centre[0], dest[1] - obs.centre[1]) / ctx.step_length
        budget = math.ceil(EXPLORE_BUDGET_FACTOR * ideal) + 1
        state = ProposedState(mode="explore", seek=state.seek, sources=state.sources,
                              destination=dest, explore_left=budget - 1)
        v = travel_velocity(obs.centre, dest, ctx)
        return state, Command(v, "explore", destination=dest.copy(), source=source)


@dataclass(frozen=True)
class GradientState:
    """State of :class:`GradientPlanner`.

    Parameters
    ----------
    seek : SeekState
        The (single) seek leg.
    sources : tuple of DeclaredSource
        At most one declared source.
    """

    seek: SeekState = field(default_factory=SeekState)
    sources: tuple[DeclaredSource, ...] = ()


@dataclass(frozen=True)
class GradientPlanner:
    """Gradient seeking alone (the ablation): climb, declare the first maximum, hold.

    Parameters
    ----------
    seek : SeekParams
        Controller and source-test hyperparameters (``stop_at_declared`` is irrelevant).
    """

    seek: SeekParams = shared(SeekParams)
    name: str = "gradient"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> GradientState:
        """Return the initial state; ``rng`` is not used."""
        return GradientState()

    def step(
        self, state: GradientState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator,
    ) -> tuple[GradientState, Command]:
        """Climb by (5) until the first source, then hold (zero velocity, mode "seek").

        Parameters
        ----------
        state : GradientState
            The seek leg and the (at most one) declared source.
        obs : Observation
            This step's observation: centre (domain units) and filter estimates ẑ, ∇ẑ and
            its covariance.
        ctx : PlanningContext
            Speed, step duration, margin, scope width and source limit.
        rng : numpy.random.Generator
            Not used (seeking is deterministic).

        Returns
        -------
        state : GradientState
            The next state.
        command : Command
            Velocity (domain units / time); ``done`` once ``source_limit`` is reached.
        """
        if state.sources:
            done = _limit_reached(len(state.sources), ctx)
            return state, Command(np.zeros(2), "seek", done=done,
                                  reason=_limit_reason(ctx) if done else None)
        seek_state, v, event, peak = seek_step(state.seek, obs, (), self.seek, ctx)
        if event != "source" or peak is None:
            return GradientState(seek=seek_state), Command(v, "seek")
        source = _declare(peak, obs)
        state = GradientState(seek=seek_state, sources=(source,))
        done = _limit_reached(1, ctx)
        return state, Command(np.zeros(2), "seek", done=done, source=source,
                              reason=_limit_reason(ctx) if done else None)
