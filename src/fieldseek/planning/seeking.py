"""Gradient-based source seeking, Eq. (5), and the local-maximum (source) test.

Controller. ṙ_c = v_c ∇ẑ/‖∇ẑ‖ while the gradient estimate is *significant*: its Mahalanobis
norm ``sqrt(gᵀ Σ⁻¹ g)`` under the filter's covariance Σ is at least
``gradient_significance`` (scale-free: a signal-to-noise ratio). Below that the direction is
noise, and the centre coasts on its last significant heading (or holds if it never had
one); coasting carries it through the flat top of a peak until the gradient turns round,
which is what makes the oscillation test below fire. Every command is clamped so that one
step keeps the centre in Ω shrunk by the margin.

Source test. A source is declared when, over the last ``window`` steps of the current seek
leg, both hold:

* the path oscillates: the net displacement is at most ``oscillation_ratio`` times the path
  length (a directed climb has ratio ≈ 1, a constant-speed controller dithering about a
  maximum has ratio ≪ 1; a centre pinned at the boundary, path length 0, also counts, as a
  maximum of the reachable region);
* the concentration has stopped rising: the mean of ẑ over the window's second half exceeds
  that over its first half by at most ``rise_tolerance`` times its magnitude.

Both thresholds are relative (to the step length and to the current concentration), so the
test keeps working as the field diffuses and flattens, where a fixed absolute threshold on ẑ
or ‖∇ẑ‖ fails. Alternatives considered: ‖∇ẑ‖ small relative to its uncertainty alone (fires
in every flat region far from any source); ‖∇ẑ‖·v_c·dt/ẑ small (ill-conditioned where ẑ≈0).
The source position is the mean of the window's centres (the centre of the dither).

Do not climb back. With ``stop_at_declared`` the ascent is abandoned as soon as a
significant and steep gradient points (within ``revisit_angle``) at an already declared
source, or the centre is within ``duplicate_radius`` of one: a diffusing source's basin grows
over much of Ω, and a jump of d seldom leaves it, so without this rule the formation
re-climbs the first source after every jump. A local maximum within ``duplicate_radius``
of a declared source is never declared again. In a wind each declared source is its trail,
the segment from where it was declared to where its plume has drifted since
(:func:`~fieldseek.planning.base.declared_trails`): a plume drifts, an emitter's maximum stays
downwind of it, and the planner cannot tell which it declared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numba
import numpy as np

from fieldseek.checks import between, boolean, integer, real
from fieldseek.field.grid import FloatArray
from fieldseek.options import check_fields, option
from fieldseek.planning.base import DeclaredSource, Observation, PlanningContext, clamp_velocity

__all__ = [
    "SeekEvent",
    "SeekParams",
    "SeekState",
    "gradient_significance",
    "local_maximum",
    "near_declared",
    "points_at_declared",
    "seek_step",
]

SeekEvent = Literal["climb", "source", "duplicate", "revisit", "stall"]
"""What a seek step found: keep climbing, a new source, a known source (local maximum or
gradient pointing at it), or ``window`` steps without a significant gradient."""

DUPLICATE_SCOPE_WIDTHS = 2.0
"""Default ``duplicate_radius`` in units of the view-scope width."""


#: Relative regularisation of a gradient covariance before inverting it.
_EPS = float(np.finfo(np.float64).eps)


#: Longest seek window, steps (the test keeps that many steps of history).
MAX_WINDOW = 100_000


@dataclass(frozen=True)
class SeekParams:
    """Hyperparameters of the seeking controller and the source test.

    Parameters
    ----------
    gradient_significance : float
        Minimum Mahalanobis norm of ∇ẑ for its direction to be trusted (>= 0; 3.0).
    window : int
        Steps of the oscillation / rise test and of the stall rule (>= 4; 12).
    oscillation_ratio : float
        Largest net displacement / path length that counts as oscillating, in (0, 1); 0.35.
    rise_tolerance : float
        Largest relative rise of ẑ over the window that counts as not rising (>= 0; 0.02).
    stop_at_declared : bool
        Abandon the ascent when the gradient points at a declared source (True).
    revisit_angle : float
        Angle tolerance of that rule, degrees, in (0, 180); 20.
    revisit_slope : float
        That rule also needs a steep climb, ``‖∇ẑ‖ v_c dt >= revisit_slope |ẑ|`` (a relative
        rise per step, >= 0; 0.05), so that it fires on a declared source's flank but not
        while dithering on top of a new source, where ∇ẑ points every way.
    duplicate_radius : float or None
        Distance within which a maximum is the same source, domain units (> 0); None means
        ``DUPLICATE_SCOPE_WIDTHS`` times the scope width.
    """

    gradient_significance: float = option(3.0, real(0.0),
                                          "Mahalanobis norm of ∇ẑ needed to trust it")
    window: int = option(12, integer(4, MAX_WINDOW), "steps of the source test and stall rule")
    oscillation_ratio: float = option(0.35, between(0.0, 1.0),
                                      "net / path length that counts as oscillating")
    rise_tolerance: float = option(0.02, real(0.0), "relative rise of ẑ that is not rising")
    stop_at_declared: bool = option(True, boolean(), "abandon an ascent to a declared source")
    revisit_angle: float = option(20.0, between(0.0, 180.0), "angle tolerance of that, degrees")
    revisit_slope: float = option(0.05, real(0.0), "relative rise per step that rule needs")
    duplicate_radius: float | None = option(None, real(0.0, strict=True),
                                            "a maximum this near is the same source, length "
                                            "(absent: 2 scope widths)")

    def __post_init__(self) -> None:
        check_fields(self)

    def radius(self, ctx: PlanningContext) -> float:
        """Return the duplicate radius for this episode, domain units."""
        if self.duplicate_radius is not None:
            return self.duplicate_radius
        return DUPLICATE_SCOPE_WIDTHS * ctx.scope_width


@dataclass(frozen=True)
class SeekState:
    """State of one seek leg.

    Parameters
    ----------
    centres : ndarray, shape (n, 2)
        The last n <= window+1 centres of this leg, domain units.
    values : ndarray, shape (n,)
        ẑ at those centres.
    heading : ndarray, shape (2,)
        Last significant gradient direction (unit vector) or zeros.
    insignificant : int
        Consecutive steps with an insignificant gradient.
    """

    centres: FloatArray = field(default_factory=lambda: np.empty((0, 2)))
    values: FloatArray = field(default_factory=lambda: np.empty(0))
    heading: FloatArray = field(default_factory=lambda: np.zeros(2))
    insignificant: int = 0


def gradient_significance(gradient: FloatArray, cov: FloatArray) -> float:
    """Mahalanobis norm ``sqrt(gᵀ Σ⁻¹ g)`` of a gradient estimate.

    Parameters
    ----------
    gradient : ndarray, shape (2,)
        Gradient estimate.
    cov : ndarray, shape (2, 2)
        Its covariance; a zero matrix means exact (infinite significance unless g = 0).

    Returns
    -------
    float
        Dimensionless signal-to-noise ratio (inf for an exact non-zero gradient).
    """
    # Closed-form 2×2 algebra: this runs every seek step, where numpy's per-call overhead
    # (trace, eye, solve) cost ~20 µs.
    gx, gy = float(gradient[0]), float(gradient[1])
    a, b, d = float(cov[0][0]), 0.5 * (float(cov[0][1]) + float(cov[1][0])), float(cov[1][1])
    scale = a + d
    if not scale > 0:
        return math.inf if (gx != 0.0 or gy != 0.0) else 0.0
    a, d = a + scale * _EPS, d + scale * _EPS  # regularised as Σ + tr(Σ)·eps·I
    det = a * d - b * b
    if not det > 0:
        return math.inf if (gx != 0.0 or gy != 0.0) else 0.0
    return math.sqrt(max((d * gx * gx - 2.0 * b * gx * gy + a * gy * gy) / det, 0.0))


def local_maximum(state: SeekState, params: SeekParams) -> FloatArray | None:
    """Apply the oscillation and rise test to a seek leg's window.

    Parameters
    ----------
    state : SeekState
        The seek leg; its recorded centres (shape (n, 2), domain units) and values ẑ
        (shape (n,), concentration units) form the window.
    params : SeekParams
        ``window``, ``oscillation_ratio`` and ``rise_tolerance`` of the test.

    Returns
    -------
    ndarray, shape (2,) or None
        The mean centre of the window when it passes (the source position estimate),
        domain units; None when it fails or fewer than ``window + 1`` steps are recorded.
    """
    if state.values.size <= params.window:
        return None
    net, path, early, late = _window_stats(state.centres, state.values)
    rising = late - early > params.rise_tolerance * max(abs(late), abs(early))
    if net <= params.oscillation_ratio * path and not rising:
        return np.asarray(state.centres.mean(axis=0))
    return None


@numba.njit(cache=True)
def _window_stats(centres: FloatArray, values: FloatArray) -> tuple[float, float, float, float]:
    """Net displacement, path length, and mean ẑ of the first and second half of a window."""
    n = values.shape[0]
    net = math.hypot(centres[n - 1, 0] - centres[0, 0], centres[n - 1, 1] - centres[0, 1])
    path = 0.0
    for a in range(1, n):
        path += math.hypot(centres[a, 0] - centres[a - 1, 0], centres[a, 1] - centres[a - 1, 1])
    half = n // 2
    early = 0.0
    for a in range(half):
        early += values[a]
    late = 0.0
    for a in range(half, n):
        late += values[a]
    return net, path, early / half, late / (n - half)


def _segment_distance(px: float, py: float, ax: float, ay: float, bx: float,
                      by: float) -> float:
    """Distance from (px, py) to the segment from (ax, ay) to (bx, by)."""
    ux, uy = bx - ax, by - ay
    length2 = ux * ux + uy * uy
    t = 0.0 if length2 == 0.0 else min(max(((px - ax) * ux + (py - ay) * uy) / length2, 0.0),
                                        1.0)
    return math.hypot(ax + t * ux - px, ay + t * uy - py)


def near_declared(point: FloatArray, sources: tuple[DeclaredSource, ...], radius: float) -> bool:
    """Tell whether ``point`` is within ``radius`` of a declared source.

    Parameters
    ----------
    point : ndarray, shape (2,)
        Position to test (a centre or a candidate peak), domain units.
    sources : tuple of DeclaredSource
        Sources declared so far (may be empty); one with an ``origin`` (a trail, see
        :func:`~fieldseek.planning.base.declared_trails`) is the segment from ``origin``
        to ``position``.
    radius : float
        Duplicate radius, domain units.

    Returns
    -------
    bool
        True when the Euclidean distance to some source's position (or trail) is at most
        ``radius``.
    """
    px, py = float(point[0]), float(point[1])
    for s in sources:
        x, y = float(s.position[0]), float(s.position[1])
        if s.origin is None:
            dist = math.hypot(x - px, y - py)
        else:
            dist = _segment_distance(px, py, float(s.origin[0]), float(s.origin[1]), x, y)
        if dist <= radius:
            return True
    return False


def _aims_at(gx: float, gy: float, g_norm: float, tx: float, ty: float,
             cos_tol: float) -> bool:
    """Whether (gx, gy) points within the tolerance at the target offset (tx, ty)."""
    dist = math.hypot(tx, ty)
    return dist > 0 and gx * tx + gy * ty >= cos_tol * dist * g_norm


def points_at_declared(
    centre: FloatArray, gradient: FloatArray, sources: tuple[DeclaredSource, ...], angle: float
) -> bool:
    """Tell whether ``gradient`` points within ``angle`` degrees at a declared source.

    Parameters
    ----------
    centre : ndarray, shape (2,)
        Formation centre r_c the gradient is taken at, domain units.
    gradient : ndarray, shape (2,)
        Gradient estimate ∇ẑ(r_c), concentration units per domain unit (only its direction
        matters).
    sources : tuple of DeclaredSource
        Sources declared so far (may be empty); a trail (``origin`` set) counts at every
        point of its segment.
    angle : float
        Angle tolerance, degrees.

    Returns
    -------
    bool
        True when the angle between ``gradient`` and ``point - centre`` is at most ``angle``
        for some source's point; False for a zero gradient or a source at the centre.
    """
    gx, gy = float(gradient[0]), float(gradient[1])
    g_norm = math.hypot(gx, gy)
    if g_norm == 0.0:
        return False
    cos_tol = math.cos(math.radians(angle))
    cx, cy = float(centre[0]), float(centre[1])
    for s in sources:
        bx, by = float(s.position[0]) - cx, float(s.position[1]) - cy
        if _aims_at(gx, gy, g_norm, bx, by, cos_tol):
            return True
        if s.origin is None:
            continue
        ax, ay = float(s.origin[0]) - cx, float(s.origin[1]) - cy
        if _aims_at(gx, gy, g_norm, ax, ay, cos_tol):
            return True
        # Seen from the centre, the directions to the segment's points sweep the angle from
        # a to b (less than 180°): the gradient aims at the segment when it lies inside it.
        turn = ax * by - ay * bx
        if turn != 0.0 and (ax * gy - ay * gx) * turn > 0.0 and (gx * by - gy * bx) * turn > 0.0:
            return True
    return False


def _push(state: SeekState, obs: Observation, window: int) -> tuple[FloatArray, FloatArray]:
    """The leg's window with this step appended: new (centres, values) buffers.

    A sliding window of at most window+1 entries, copied into a new buffer of fixed size
    (the state is immutable); nothing grows with the length of the leg.
    """
    old = state.values.size
    keep = min(old, window)
    centres = np.empty((keep + 1, 2))
    values = np.empty(keep + 1)
    centres[:keep] = state.centres[old - keep :]
    values[:keep] = state.values[old - keep :]
    centres[keep] = obs.centre
    values[keep] = obs.value
    return centres, values


def _classify(
    state: SeekState, obs: Observation, significant: bool, sources: tuple[DeclaredSource, ...],
    params: SeekParams, ctx: PlanningContext,
) -> tuple[SeekEvent, FloatArray | None]:
    if params.stop_at_declared and sources:
        near = near_declared(obs.centre, sources, params.radius(ctx))
        steep = math.hypot(obs.gradient[0], obs.gradient[1]) * ctx.step_length >= (
            params.revisit_slope * abs(obs.value)
        )
        aims = significant and steep and points_at_declared(
            obs.centre, obs.gradient, sources, params.revisit_angle
        )
        if near or aims:
            return "revisit", None
    if state.insignificant >= params.window:
        return "stall", None
    peak = local_maximum(state, params)
    if peak is None:
        return "climb", None
    if near_declared(peak, sources, params.radius(ctx)):
        return "duplicate", None
    return "source", peak


def seek_step(
    state: SeekState, obs: Observation, sources: tuple[DeclaredSource, ...],
    params: SeekParams, ctx: PlanningContext,
) -> tuple[SeekState, FloatArray, SeekEvent, FloatArray | None]:
    """Advance one seek step: record, test for a source, and command the ascent (5).

    Parameters
    ----------
    state : SeekState
        The seek leg so far.
    obs : Observation
        This step's observation.
    sources : tuple of DeclaredSource
        Sources declared so far.
    params : SeekParams
        Controller and test hyperparameters.
    ctx : PlanningContext
        Speed, step and margin.

    Returns
    -------
    state : SeekState
        The leg with this step recorded.
    velocity : ndarray, shape (2,)
        Ascent velocity (norm <= speed, clamped to the shrunk domain), domain units / time.
    event : SeekEvent
        What the step found; anything but ``"climb"`` ends the leg for ``proposed``.
    peak : ndarray, shape (2,) or None
        Position of a new source when ``event == "source"``, domain units.
    """
    significant = gradient_significance(obs.gradient, obs.gradient_cov) >= (
        params.gradient_significance
    )
    centres, values = _push(state, obs, params.window)
    if significant:
        gx, gy = float(obs.gradient[0]), float(obs.gradient[1])
        norm = math.hypot(gx, gy)
        state = SeekState(centres, values, np.array([gx / norm, gy / norm]), 0)
    else:
        state = SeekState(centres, values, state.heading, state.insignificant + 1)
    event, peak = _classify(state, obs, significant, sources, params, ctx)
    velocity = clamp_velocity(state.heading * ctx.speed, obs.centre, ctx)
    return state, velocity, event, peak
