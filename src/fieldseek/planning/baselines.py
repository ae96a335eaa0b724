"""Baseline planners: the lawn-mower (boustrophedon) sweep and random waypoints.

Both follow a *reference point* that the planner advances by at most one step length
(speed * dt) per step along straight segments, stopping exactly on each waypoint; the
command is the velocity that brings the centre onto the reference, clamped to the speed and
the shrunk domain. With exact tracking the centre is the reference; a lagging formation
controller simply chases it, so waypoint arrival never depends on a position tolerance.
A segment of length L therefore takes ``ceil(L / (speed * dt))`` steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fieldseek.checks import boolean, choice
from fieldseek.field.grid import FloatArray
from fieldseek.options import check_fields, option
from fieldseek.planning.base import Command, Observation, PlanningContext, clamp_velocity

__all__ = [
    "LawnmowerPlanner",
    "LawnmowerState",
    "RandomPlanner",
    "RandomState",
    "lawnmower_waypoints",
    "path_steps",
]


LANDING_TOLERANCE = 1e-9
"""Relative slack on the step length when landing on a waypoint (absorbs round-off, so that
a segment of exactly n step lengths takes n steps)."""


def _advance(reference: FloatArray, target: FloatArray, step: float) -> FloatArray:
    """Move ``reference`` toward ``target`` by at most ``step`` (landing on it exactly)."""
    # Scalar arithmetic: this runs every step, where numpy's per-call overhead dominates.
    dx, dy = float(target[0]) - float(reference[0]), float(target[1]) - float(reference[1])
    dist = math.hypot(dx, dy)
    if dist <= step * (1.0 + LANDING_TOLERANCE):
        return np.array(target, dtype=np.float64)
    scale = step / dist
    return np.array([reference[0] + dx * scale, reference[1] + dy * scale])


def _same_point(a: FloatArray, b: FloatArray) -> bool:
    """Tell whether two points are exactly equal (a cheap ``np.array_equal`` for shape (2,))."""
    return bool(a[0] == b[0] and a[1] == b[1])


def _command(reference: FloatArray, obs: Observation, ctx: PlanningContext) -> FloatArray:
    """Velocity bringing the centre onto the reference point (clamped)."""
    c, dt = obs.centre, ctx.dt
    return clamp_velocity(((reference[0] - c[0]) / dt, (reference[1] - c[1]) / dt), c, ctx)


def _levels(lo: float, hi: float, first: float, spacing: float) -> FloatArray:
    """Lane coordinates from the ``first`` end of [lo, hi] to the other, ``spacing`` apart."""
    span = hi - lo
    count = math.ceil(span / spacing - 1e-9) + 1 if span > 0 else 1
    offsets = np.minimum(np.arange(count) * spacing, span)
    return lo + offsets if first == lo else hi - offsets


def lawnmower_waypoints(
    ctx: PlanningContext, direction: Literal["x", "y"] = "x"
) -> FloatArray:
    """Waypoints of the boustrophedon sweep of Ω shrunk by the margin.

    The sweep starts at the corner of the shrunk domain nearest to ``ctx.start`` (the first
    waypoint is the start itself), runs lanes parallel to ``direction`` spaced
    ``ctx.scope_width`` apart (the last lane on the far side exactly) and turns on the
    boundary of the shrunk domain.

    Parameters
    ----------
    ctx : PlanningContext
        Grid, margin, start and scope width.
    direction : {"x", "y"}
        Axis the lanes run along.

    Returns
    -------
    ndarray, shape (M, 2)
        Waypoints, domain units, beginning with the start (no two consecutive equal).
    """
    lx, ly = ctx.grid.extent
    m = ctx.margin
    start = ctx.grid.clip(np.asarray(ctx.start, dtype=np.float64), m)
    x0 = m if start[0] - m <= lx - m - start[0] else lx - m
    y0 = m if start[1] - m <= ly - m - start[1] else ly - m
    x1 = lx - m if x0 == m else m
    y1 = ly - m if y0 == m else m
    if direction == "x":
        lanes, ends = _levels(m, ly - m, y0, ctx.scope_width), (x0, x1)
    else:
        lanes, ends = _levels(m, lx - m, x0, ctx.scope_width), (y0, y1)
    points = [start]
    for k, lane in enumerate(lanes):
        a, b = ends if k % 2 == 0 else ends[::-1]
        pair = [(a, lane), (b, lane)] if direction == "x" else [(lane, a), (lane, b)]
        points.extend(np.array(p, dtype=np.float64) for p in pair)
    wp = np.asarray(points)
    keep = np.ones(len(wp), dtype=np.bool_)
    tiny = LANDING_TOLERANCE * ctx.grid.spacing
    keep[1:] = np.any(np.abs(np.diff(wp, axis=0)) > tiny, axis=1)  # drop zero-length segments
    return wp[keep]


def path_steps(waypoints: FloatArray, step: float) -> int:
    """Count the steps to follow a polyline: ``sum(ceil(L_i / step))``, at least 1 a segment."""
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    tol = LANDING_TOLERANCE
    return int(sum(max(1, math.ceil(length / step - tol)) for length in lengths if length > 0))


@dataclass(frozen=True)
class LawnmowerState:
    """State of :class:`LawnmowerPlanner`.

    Parameters
    ----------
    waypoints : ndarray, shape (M, 2)
        The sweep, domain units.
    index : int
        Index of the waypoint being travelled to.
    reference : ndarray, shape (2,)
        Reference point, domain units.
    """

    waypoints: FloatArray
    index: int
    reference: FloatArray


@dataclass(frozen=True)
class LawnmowerPlanner:
    """Boustrophedon sweep, mode ``"lawnmower"``.

    Parameters
    ----------
    direction : {"x", "y"}
        Axis the lanes run along (``[planner.lawnmower] direction``).
    repeat : bool
        When the sweep is complete: False holds there with ``done=True``; True retraces it
        backwards, and so on forever (``[planner.lawnmower] repeat``).
    """

    direction: Literal["x", "y"] = option("x", choice("x", "y"), "axis the lanes run along")
    repeat: bool = option(False, boolean(), "retrace the sweep instead of ending")
    name: str = "lawnmower"

    def __post_init__(self) -> None:
        check_fields(self)

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> LawnmowerState:
        """Build the sweep; ``rng`` is not used."""
        wp = lawnmower_waypoints(ctx, self.direction)
        return LawnmowerState(waypoints=wp, index=min(1, len(wp) - 1), reference=wp[0].copy())

    def step(
        self, state: LawnmowerState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator,
    ) -> tuple[LawnmowerState, Command]:
        """Advance the reference one step along the sweep and command it.

        Parameters
        ----------
        state : LawnmowerState
            Sweep waypoints, index of the waypoint being travelled to and reference point.
        obs : Observation
            This step's observation; only ``obs.centre`` (domain units) is used.
        ctx : PlanningContext
            Speed and step duration (the reference advances at most ``speed * dt``, domain
            units) and the margin the command is clamped to.
        rng : numpy.random.Generator
            Not used (the sweep is deterministic).

        Returns
        -------
        state : LawnmowerState
            The next state.
        command : Command
            Velocity (domain units / time), mode ``"lawnmower"``, ``done`` once complete
            (unless repeating).
        """
        wp, idx = state.waypoints, state.index
        if _same_point(state.reference, wp[idx]) and idx == len(wp) - 1:
            if not self.repeat:
                return state, Command(_command(state.reference, obs, ctx), self.name, True,
                                      reason="the lawn-mower sweep is complete")
            wp, idx = wp[::-1].copy(), min(1, len(wp) - 1)
        ref = _advance(state.reference, wp[idx], ctx.step_length)
        if _same_point(ref, wp[idx]) and idx < len(wp) - 1:
            idx += 1
        state = LawnmowerState(waypoints=wp, index=idx, reference=ref)
        return state, Command(_command(ref, obs, ctx), self.name)


@dataclass(frozen=True)
class RandomState:
    """State of :class:`RandomPlanner`.

    Parameters
    ----------
    waypoint : ndarray, shape (2,)
        Current waypoint, domain units.
    reference : ndarray, shape (2,)
        Reference point, domain units.
    """

    waypoint: FloatArray
    reference: FloatArray


@dataclass(frozen=True)
class RandomPlanner:
    """Random waypoints drawn uniformly in Ω shrunk by the margin, travelled at v_c.

    Each waypoint costs two uniforms from the injected generator; mode ``"random"``; the
    planner never ends the episode.
    """

    name: str = "random"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> RandomState:
        """Draw the first waypoint."""
        start = ctx.grid.clip(np.asarray(ctx.start, dtype=np.float64), ctx.margin)
        return RandomState(waypoint=self._draw(ctx, rng), reference=start)

    def step(
        self, state: RandomState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator,
    ) -> tuple[RandomState, Command]:
        """Advance toward the waypoint; draw the next one on arrival.

        Parameters
        ----------
        state : RandomState
            Current waypoint and reference point.
        obs : Observation
            This step's observation; only ``obs.centre`` (domain units) is used.
        ctx : PlanningContext
            Grid and margin (where waypoints are drawn), speed and step duration (the
            reference advances at most ``speed * dt``, domain units).
        rng : numpy.random.Generator
            Source of the next waypoint: two uniforms, drawn only on the step after the
            reference reached the current waypoint.

        Returns
        -------
        state : RandomState
            The next state.
        command : Command
            Velocity (domain units / time), mode ``"random"``.
        """
        waypoint = state.waypoint
        if _same_point(state.reference, waypoint):
            waypoint = self._draw(ctx, rng)
        ref = _advance(state.reference, waypoint, ctx.step_length)
        return RandomState(waypoint=waypoint, reference=ref), Command(
            _command(ref, obs, ctx), self.name
        )

    @staticmethod
    def _draw(ctx: PlanningContext, rng: np.random.Generator) -> FloatArray:
        lx, ly = ctx.grid.extent
        m = ctx.margin
        return np.asarray(rng.uniform((m, m), (lx - m, ly - m)), dtype=np.float64)
