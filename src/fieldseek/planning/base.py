"""The planner interface: episode context, observation, command and the ``Planner`` protocol.

A planner is a small frozen dataclass of hyperparameters (so a parameter sweep is a list of
objects). Its state is created by :meth:`Planner.init` and threaded explicitly through
:meth:`Planner.step` (DAPPER / Gymnasium functional style): the planner object itself never
changes, and the same state, observation and generator give the same command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from fieldseek.field.grid import FloatArray, Grid

if TYPE_CHECKING:
    from fieldseek.planning.visited import VisitedMap

__all__ = [
    "Command",
    "DeclaredSource",
    "Observation",
    "Planner",
    "PlanningContext",
    "clamp_velocity",
    "declared_trails",
    "drifted",
    "travel_velocity",
]


@dataclass(frozen=True)
class PlanningContext:
    """Static facts of an episode.

    Parameters
    ----------
    grid : Grid
        The node grid of Ω.
    speed : float
        Formation-centre speed v_c of Eq. (5), domain units per unit time.
    dt : float
        Duration of one step of the loop, time units.
    margin : float
        The centre must stay in Ω shrunk by this distance (at least the formation radius),
        domain units.
    start : ndarray, shape (2,)
        Initial formation centre ``[x, y]``, domain units.
    scope_width : float
        Width of the view-scope Γ across its direction of travel, domain units (the
        lawn-mower lane spacing).
    source_limit : int or None
        Stop once this many sources are declared (None: never).
    advection : ndarray, shape (2,), optional
        The field's wind v, domain units per unit time (zero by default). Plumes drift with
        it, so a declared source is looked for at ``position + v (t - t_declared)``, and,
        since an emitting source's maximum stays put, anywhere on the way there
        (:func:`declared_trails`).
    """

    grid: Grid
    speed: float
    dt: float
    margin: float
    start: FloatArray
    scope_width: float
    source_limit: int | None
    advection: FloatArray = field(default_factory=lambda: np.zeros(2))
    step_length: float = field(init=False)
    """Largest distance the centre travels in one step, ``speed * dt``, domain units."""
    upper: tuple[float, float] = field(init=False, repr=False)
    """Upper corner ``(Lx − margin, Ly − margin)`` of the shrunk domain, domain units."""

    def __post_init__(self) -> None:
        # Derived once: planners read them every step.
        lx, ly = self.grid.extent
        object.__setattr__(self, "step_length", self.speed * self.dt)
        object.__setattr__(self, "upper", (lx - self.margin, ly - self.margin))


@dataclass(frozen=True)
class Observation:
    """What the planner sees at step k (read-only).

    Parameters
    ----------
    step : int
        Step index k.
    centre : ndarray, shape (2,)
        Formation centre r_c^k (mean of the robots' positions), domain units.
    value : float
        Filter estimate ẑ(r_c), concentration units.
    gradient : ndarray, shape (2,)
        Filter estimate ∇ẑ(r_c), concentration units per domain unit.
    gradient_cov : ndarray, shape (2, 2)
        Covariance of ``gradient`` from the filter, (concentration / domain unit)².
    visited : VisitedMap
        Nodes covered by Γ so far; maintained by the runner, only read by the planner.
    map : MapState, optional
        The mapper's state after this step's readings (its ``mean``, per-node ``std``,
        ``diffusion``, ``advection`` and ``sources``); read-only for the planner. None when
        the planner is driven without a mapper.
    value_std : float, optional
        Standard deviation of ``value`` from the filter, concentration units (NaN when the
        planner is driven without a filter).
    """

    step: int
    centre: FloatArray
    value: float
    gradient: FloatArray
    gradient_cov: FloatArray
    visited: VisitedMap
    map: Any = None
    value_std: float = math.nan


@dataclass(frozen=True)
class DeclaredSource:
    """A source declared by a planner.

    Parameters
    ----------
    position : ndarray, shape (2,)
        Estimated source position ``[x, y]``, domain units.
    step : int
        Step at which it was declared.
    value : float
        Estimated concentration there at that step, concentration units.
    origin : ndarray, shape (2,), optional
        Set by :func:`declared_trails` only: where the source was declared, ``position``
        then being where the wind has carried it since. The planner's tests treat the
        source as the whole segment from ``origin`` to ``position``.
    """

    position: FloatArray
    step: int
    value: float
    origin: FloatArray | None = None


def drifted(sources: tuple[DeclaredSource, ...], step: int,
            ctx: PlanningContext) -> tuple[DeclaredSource, ...]:
    """Declared sources moved with the wind to where their plumes are at ``step``.

    Parameters
    ----------
    sources : tuple of DeclaredSource
        Sources as declared.
    step : int
        The current step.
    ctx : PlanningContext
        Supplies the wind ``advection`` and ``dt``.

    Returns
    -------
    tuple of DeclaredSource
        The same sources, each at ``position + v (step - s.step) dt`` (the input itself when
        there is no wind).
    """
    if not sources:
        return sources
    v = np.asarray(ctx.advection, dtype=np.float64)
    if v[0] == 0.0 and v[1] == 0.0:
        return sources
    return tuple(DeclaredSource(s.position + v * ((step - s.step) * ctx.dt), s.step, s.value)
                 for s in sources)


def declared_trails(sources: tuple[DeclaredSource, ...], step: int,
                    ctx: PlanningContext) -> tuple[DeclaredSource, ...]:
    """Where a declared source's maximum may be at ``step``: anywhere on its drift path.

    A declared maximum is either an initial plume, which drifts with the wind, or the
    plume of an emitting source, whose maximum stays at a fixed point downwind of it and
    may, while the plume builds up, still move downwind of where it was first declared.
    The planner does not know which, so it treats each declared source as the segment from
    where it was declared to where the wind has carried it since (its *trail*): a maximum
    near the trail is the same source, and a gradient pointing at it points at a known
    source.

    Parameters
    ----------
    sources : tuple of DeclaredSource
        Sources as declared.
    step : int
        The current step.
    ctx : PlanningContext
        Supplies the wind ``advection`` and ``dt``.

    Returns
    -------
    tuple of DeclaredSource
        Each source at its drifted position (:func:`drifted`) with ``origin`` set to where
        it was declared; the input itself when there is no wind (the trail is a point).
    """
    moved = drifted(sources, step, ctx)
    if moved is sources:
        return sources
    return tuple(DeclaredSource(m.position, s.step, s.value, s.position)
                 for m, s in zip(moved, sources, strict=True))


@dataclass(frozen=True)
class Command:
    """What the planner asks of the formation controller for the next step.

    Parameters
    ----------
    velocity : ndarray, shape (2,)
        Commanded centre velocity, domain units per unit time; its norm is at most the
        speed and one step of it keeps the centre in Ω shrunk by the margin.
    mode : str
        ``"seek"``, ``"explore"`` or the baseline's name (``"lawnmower"``, ``"random"``).
    done : bool, optional
        True when the planner wants the episode to end (Ω visited, source limit reached).
    destination : ndarray, shape (2,), optional
        Set on the step a destination is chosen, domain units.
    source : DeclaredSource, optional
        Set on the step a source is declared.
    reason : str, optional
        With ``done``: why the planner ends the episode, in a few words (recorded as the
        result's ``end_reason`` and printed by the command line).
    """

    velocity: FloatArray
    mode: str
    done: bool = False
    destination: FloatArray | None = None
    source: DeclaredSource | None = None
    reason: str | None = None


class Planner(Protocol):
    """A path planner for the formation centre (functional: state passed explicitly).

    ``name`` is read-only (a frozen dataclass field satisfies it).
    """

    @property
    def name(self) -> str:
        """Strategy name, also the ``mode`` string of a baseline."""
        ...

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> Any:
        """Return the planner's initial state for an episode."""
        ...

    def step(
        self, state: Any, obs: Observation, ctx: PlanningContext, rng: np.random.Generator
    ) -> tuple[Any, Command]:
        """Return the next state and the command for this step.

        Parameters
        ----------
        state : Any
            The planner's state after the previous step (from :meth:`init` on step 0);
            never modified in place.
        obs : Observation
            What the planner sees at this step (centre, filter estimates, visited map).
        ctx : PlanningContext
            Static facts of the episode (grid, speed, step duration, margin, source limit).
        rng : numpy.random.Generator
            Injected source of randomness; planners that draw nothing ignore it.

        Returns
        -------
        state : Any
            The next state.
        command : Command
            Velocity (domain units / time), mode, and ``done`` / destination / source when
            they apply at this step.
        """
        ...


def clamp_velocity(velocity: FloatArray | tuple[float, float], centre: FloatArray,
                   ctx: PlanningContext) -> FloatArray:
    """Limit a velocity to the speed and to one step that stays in Ω shrunk by the margin.

    Parameters
    ----------
    velocity : ndarray, shape (2,), or a pair of floats
        Desired velocity, domain units per unit time.
    centre : ndarray, shape (2,)
        Current centre, domain units.
    ctx : PlanningContext
        Speed, step and margin.

    Returns
    -------
    ndarray, shape (2,)
        The velocity after projecting ``centre + velocity * dt`` onto the shrunk domain and
        scaling its norm down to at most ``ctx.speed``.
    """
    # Scalar arithmetic: this runs every step, where numpy's per-call overhead dominates.
    hx, hy = ctx.upper
    m, dt = ctx.margin, ctx.dt
    cx, cy = float(centre[0]), float(centre[1])
    tx = min(max(cx + float(velocity[0]) * dt, m), hx)
    ty = min(max(cy + float(velocity[1]) * dt, m), hy)
    ux, uy = (tx - cx) / dt, (ty - cy) / dt
    norm = math.hypot(ux, uy)
    if norm > ctx.speed:
        ux, uy = ux * (ctx.speed / norm), uy * (ctx.speed / norm)
    return np.array([ux, uy])


def travel_velocity(centre: FloatArray, target: FloatArray, ctx: PlanningContext) -> FloatArray:
    """Velocity that moves the centre straight toward a target at speed v_c.

    Parameters
    ----------
    centre, target : ndarray, shape (2,)
        Current centre and target, domain units.
    ctx : PlanningContext
        Speed, step and margin.

    Returns
    -------
    ndarray, shape (2,)
        Velocity of norm ``ctx.speed``, or less on the last step so that the centre lands
        on the target, clamped by :func:`clamp_velocity`.
    """
    dx, dy = float(target[0]) - float(centre[0]), float(target[1]) - float(centre[1])
    dist = math.hypot(dx, dy)
    scale = 1.0 / ctx.dt if dist <= ctx.step_length else ctx.speed / dist
    return clamp_velocity((dx * scale, dy * scale), centre, ctx)
