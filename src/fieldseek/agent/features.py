"""The agent's interface: observation features, action → velocity, and the planner-level ends.

One implementation serves the Gymnasium environments (:mod:`fieldseek.envs`) and the
:class:`~fieldseek.agent.policy.PolicyPlanner` that brings a trained policy back into
``run_episode``, ``fieldseek compare`` and sweeps, so a policy sees in a study exactly what it
saw in training. Nothing here imports Gymnasium.

Observation (``AgentSpec.layout = "dict"``; ``"flat"`` concatenates the same values in this
order into one float32 vector of length ``8 + 2 c²``), all float32 and bounded:

``"filter"``, shape (6,)
    ``[ẑ_c / s, ∂ẑ_c/∂x · L / s, ∂ẑ_c/∂y · L / s, σ(ẑ_c) / s, σ(∂x) · L / s, σ(∂y) · L / s]``:
    the cooperative filter's value and gradient at the formation centre and their standard
    deviations, with ``s`` the value scale (concentration units; default the peak of the
    initial field) and ``L`` the gradient length (domain units; default the formation
    radius). Each is clipped to ``[-clip, clip]`` (the standard deviations to ``[0, clip]``).
``"position"``, shape (2,)
    The centre ``r_c`` over the domain's extent, in ``[0, 1]``.
``"map"``, shape (c, c)
    Egocentric crop of the reconstruction ẑ over ``s``, clipped to ``[-clip, clip]``:
    ``map[a, b]`` is node ``(i_c − h + a, j_c − h + b)`` with ``(i_c, j_c)`` the node nearest
    to ``r_c`` and ``h = (c − 1) / 2``, so the first axis runs along x and the second along y
    (as the grid's arrays); 0 outside Ω.
``"visited"``, shape (c, c)
    The same crop of the visited map: 1 visited, 0 not yet, −1 outside Ω.

Actions: a continuous action ``a ∈ [-1, 1]²`` is the centre velocity as a fraction of v_c
(scaled onto the unit disk when ``|a| > 1``); a discrete action is an index into
:data:`COMPASS` (stay, then E, NE, N, NW, W, SW, S, SE at full speed). The velocity is then
limited as :func:`fieldseek.planning.base.clamp_velocity` does (one step keeps the centre in
Ω shrunk by the formation radius); :func:`action_velocity_kernel` is its compiled form.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numba
import numpy as np

from fieldseek.checks import MAX_REAL
from fieldseek.field.grid import BoolArray, FloatArray, Grid
from fieldseek.truth import initial_field

if TYPE_CHECKING:
    from fieldseek.planning.base import Observation
    from fieldseek.scenario import Scenario

__all__ = [
    "COMPASS",
    "FILTER_FEATURES",
    "AgentSpec",
    "SourceTracker",
    "action_velocity_kernel",
    "features_into",
    "features_kernel",
    "omega_visited_kernel",
    "source_visits_kernel",
]

#: Names of the six ``"filter"`` features, in order.
FILTER_FEATURES = ("value", "gradient_x", "gradient_y", "value_std", "gradient_std_x",
                   "gradient_std_y")

_D = 1.0 / math.sqrt(2.0)
#: Unit velocities of the nine discrete actions: stay, E, NE, N, NW, W, SW, S, SE.
COMPASS = np.array([[0.0, 0.0], [1.0, 0.0], [_D, _D], [0.0, 1.0], [-_D, _D], [-1.0, 0.0],
                    [-_D, -_D], [0.0, -1.0], [_D, -_D]])
COMPASS.flags.writeable = False

#: Indices of the packed filter scalars handed to :func:`features_kernel`.
(P_VALUE, P_GRAD_X, P_GRAD_Y, P_VALUE_STD, P_GRAD_VAR_X, P_GRAD_VAR_Y, P_CENTRE_X,
 P_CENTRE_Y) = range(8)
#: Indices of :attr:`AgentSpec.floats`.
(F_SPACING, F_EXTENT_X, F_EXTENT_Y, F_VALUE_SCALE, F_GRADIENT_LENGTH, F_CLIP, F_SPEED, F_DT,
 F_MARGIN) = range(9)

Layout = Literal["dict", "flat"]
ActionKind = Literal["continuous", "discrete"]


@numba.njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:
    if v != v:  # NaN (e.g. a filter with nothing to go on): the neutral value
        return 0.0
    return min(max(v, lo), hi)


@numba.njit(cache=True)
def features_into(packed: FloatArray, mean: FloatArray, visited: BoolArray, crop: int,
                  floats: FloatArray, filt: np.ndarray, pos: np.ndarray, cmap: np.ndarray,
                  cvis: np.ndarray) -> None:
    """Write one observation (the dict layout of the module docstring) into four arrays.

    Parameters
    ----------
    packed : ndarray, shape (8,)
        ``[ẑ_c, ∂x ẑ_c, ∂y ẑ_c, σ(ẑ_c), var(∂x), var(∂y), x_c, y_c]`` (concentration units,
        per domain unit, their squares, domain units).
    mean : ndarray, shape (nx, ny)
        The reconstruction ẑ.
    visited : ndarray of bool, shape (nx, ny)
        The visited flags.
    crop : int
        Side c of the crops, nodes (odd).
    floats : ndarray, shape (9,)
        :attr:`AgentSpec.floats`.
    filt, pos : ndarray of float32, shapes (6,) and (2,)
        Receive the ``"filter"`` and ``"position"`` entries.
    cmap, cvis : ndarray of float32, shape (c, c)
        Receive the ``"map"`` and ``"visited"`` crops.
    """
    s = floats[F_VALUE_SCALE]
    gl = floats[F_GRADIENT_LENGTH] / s
    c = floats[F_CLIP]
    filt[0] = _clip(packed[P_VALUE] / s, -c, c)
    filt[1] = _clip(packed[P_GRAD_X] * gl, -c, c)
    filt[2] = _clip(packed[P_GRAD_Y] * gl, -c, c)
    filt[3] = _clip(packed[P_VALUE_STD] / s, 0.0, c)
    filt[4] = _clip(np.sqrt(packed[P_GRAD_VAR_X]) * gl, 0.0, c)
    filt[5] = _clip(np.sqrt(packed[P_GRAD_VAR_Y]) * gl, 0.0, c)
    cx, cy = packed[P_CENTRE_X], packed[P_CENTRE_Y]
    pos[0] = _clip(cx / floats[F_EXTENT_X], 0.0, 1.0)
    pos[1] = _clip(cy / floats[F_EXTENT_Y], 0.0, 1.0)
    nx, ny = mean.shape
    spacing = floats[F_SPACING]
    ic = int(math.floor(cx / spacing + 0.5))
    jc = int(math.floor(cy / spacing + 0.5))
    h = (crop - 1) // 2
    for a in range(crop):
        i = ic - h + a
        for b in range(crop):
            j = jc - h + b
            if 0 <= i < nx and 0 <= j < ny:
                cmap[a, b] = _clip(mean[i, j] / s, -c, c)
                cvis[a, b] = 1.0 if visited[i, j] else 0.0
            else:
                cmap[a, b] = 0.0
                cvis[a, b] = -1.0


@numba.njit(cache=True)
def features_kernel(packed: FloatArray, mean: FloatArray, visited: BoolArray, crop: int,
                    floats: FloatArray, out: np.ndarray) -> None:
    """Write one observation in the flat layout (:func:`features_into`, concatenated).

    Parameters
    ----------
    packed : ndarray, shape (8,)
        As :func:`features_into`.
    mean : ndarray, shape (nx, ny)
        The reconstruction ẑ.
    visited : ndarray of bool, shape (nx, ny)
        The visited flags.
    crop : int
        Side c of the crops, nodes (odd).
    floats : ndarray, shape (9,)
        :attr:`AgentSpec.floats`.
    out : ndarray of float32, shape (8 + 2 c²,)
        Receives ``filter | position | map | visited`` (the crops row-major).
    """
    n = crop * crop
    features_into(packed, mean, visited, crop, floats, out[0:6], out[6:8],
                  out[8 : 8 + n].reshape((crop, crop)),
                  out[8 + n : 8 + 2 * n].reshape((crop, crop)))


@numba.njit(cache=True)
def action_velocity_kernel(ax: float, ay: float, cx: float, cy: float,
                           floats: FloatArray) -> tuple[float, float]:
    """The centre velocity of a continuous action (the compiled rule of the module docstring).

    Parameters
    ----------
    ax, ay : float
        The action, a fraction of v_c per axis (a norm above 1 is scaled down to 1).
    cx, cy : float
        The centre, domain units.
    floats : ndarray, shape (9,)
        :attr:`AgentSpec.floats` (speed, dt, margin, extent).

    Returns
    -------
    vx, vy : float
        The velocity, domain units per unit time; ``|v| ≤ v_c`` and one step of it keeps the
        centre in Ω shrunk by the margin (as :func:`~fieldseek.planning.base.clamp_velocity`).
    """
    norm = math.sqrt(ax * ax + ay * ay)
    if norm > 1.0:
        ax, ay = ax / norm, ay / norm
    speed, dt, m = floats[F_SPEED], floats[F_DT], floats[F_MARGIN]
    hx, hy = floats[F_EXTENT_X] - m, floats[F_EXTENT_Y] - m
    tx = min(max(cx + ax * speed * dt, m), hx)
    ty = min(max(cy + ay * speed * dt, m), hy)
    ux, uy = (tx - cx) / dt, (ty - cy) / dt
    n = math.sqrt(ux * ux + uy * uy)
    if n > speed:
        ux, uy = ux * (speed / n), uy * (speed / n)
    return ux, uy


@numba.njit(cache=True)
def omega_visited_kernel(mask: BoolArray, count: int, box: np.ndarray) -> bool:
    """Whether every node of Ω shrunk by the margin is visited (the planners' "nothing left").

    Parameters
    ----------
    mask : ndarray of bool, shape (nx, ny)
        Visited flags.
    count : int
        Number of visited nodes (an O(1) pre-test: the box cannot be full before).
    box : ndarray of int64, shape (5,)
        ``[lo_i, hi_i, lo_j, hi_j, node count of the box]`` (:attr:`AgentSpec.box`).

    Returns
    -------
    bool
        True when no unvisited node is left in the box.
    """
    if box[4] <= 0:
        return True
    if count < box[4]:
        return False
    for i in range(box[0], box[1] + 1):
        for j in range(box[2], box[3] + 1):
            if not mask[i, j]:
                return False
    return True


@numba.njit(cache=True)
def source_visits_kernel(cx: float, cy: float, t: float, starts: FloatArray,
                         velocities: FloatArray, wind: FloatArray, radius: float,
                         found: np.ndarray) -> int:
    """Mark the true sources within ``radius`` of the centre; return how many are new.

    A true source is where :attr:`fieldseek.experiment.result.EpisodeResult.source_match`
    puts it at time ``t``: the segment from ``start + velocity t`` to ``start + wind t`` (a
    point for a drifting plume, the wake for an emitter).

    Parameters
    ----------
    cx, cy : float
        The centre, domain units.
    t : float
        Time of the step, time units.
    starts, velocities : ndarray, shape (Q, 2)
        True sources at step 0 and their velocities (``EpisodeResult.true_sources``,
        ``true_source_velocity``).
    wind : ndarray, shape (2,)
        The field's wind, domain units per unit time.
    radius : float
        Found radius, domain units (one view-scope width).
    found : ndarray of uint8, shape (Q,)
        Flags of the sources found so far, updated in place.

    Returns
    -------
    int
        Sources found at this step for the first time.
    """
    new = 0
    for q in range(starts.shape[0]):
        if found[q]:
            continue
        ax = starts[q, 0] + velocities[q, 0] * t
        ay = starts[q, 1] + velocities[q, 1] * t
        bx = ax + (wind[0] - velocities[q, 0]) * t
        by = ay + (wind[1] - velocities[q, 1]) * t
        dx, dy = bx - ax, by - ay
        px, py = cx - ax, cy - ay
        length2 = dx * dx + dy * dy
        s = min(max((px * dx + py * dy) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        ex, ey = px - s * dx, py - s * dy
        if math.sqrt(ex * ex + ey * ey) <= radius:
            found[q] = 1
            new += 1
    return new


@dataclass(frozen=True)
class AgentSpec:
    """How an agent sees an episode and how its actions become centre velocities.

    Build it with :meth:`from_scenario`; the scales are fixed with the spec (a policy's
    inputs mean the same whatever scenario it is later run on).

    Parameters
    ----------
    grid : Grid
        The node grid of Ω.
    speed : float
        v_c, domain units per unit time.
    dt : float
        Step length, time units.
    margin : float
        The centre keeps this distance from ∂Ω (the formation radius), domain units.
    crop : int
        Side of the egocentric crops, nodes (odd, ≥ 1).
    value_scale : float
        ``s`` of the module docstring, concentration units (> 0).
    gradient_length : float
        ``L`` of the module docstring, domain units (> 0).
    clip : float, optional
        Bound of the scaled features (default 10).
    layout : {"dict", "flat"}, optional
        Observation layout (default ``"dict"``).
    action : {"continuous", "discrete"}, optional
        Action kind (default ``"continuous"``).
    """

    grid: Grid
    speed: float
    dt: float
    margin: float
    crop: int
    value_scale: float
    gradient_length: float
    clip: float = 10.0
    layout: Layout = "dict"
    action: ActionKind = "continuous"

    def __post_init__(self) -> None:
        widest = 2 * max(self.grid.shape) + 1  # covers the whole grid from any node
        if isinstance(self.crop, bool) or not isinstance(self.crop, numbers.Integral):
            raise TypeError(f"crop = {self.crop!r}: must be an integer")
        if self.crop < 1 or self.crop % 2 != 1 or self.crop > widest:
            raise ValueError(f"crop = {self.crop}: must be an odd number of nodes >= 1 and "
                             f"<= {widest} (twice the grid's longest side, plus 1)")
        object.__setattr__(self, "crop", int(self.crop))
        for key in ("value_scale", "gradient_length"):
            value = getattr(self, key)
            if not (math.isfinite(value) and 0.0 < value <= MAX_REAL):
                raise ValueError(f"{key} = {value!r}: must be a finite number > 0 and <= "
                                 f"{MAX_REAL:g}")
        if not self.clip > 0.0:
            raise ValueError(f"clip = {self.clip}: must be positive")
        if self.layout not in ("dict", "flat"):
            raise ValueError(f"observation layout {self.layout!r}: expected 'dict' or 'flat'")
        if self.action not in ("continuous", "discrete"):
            raise ValueError(f"action {self.action!r}: expected 'continuous' or 'discrete'")
        lx, ly = self.grid.extent
        floats = np.array([self.grid.spacing, lx, ly, self.value_scale, self.gradient_length,
                           self.clip, self.speed, self.dt, self.margin], dtype=np.float64)
        object.__setattr__(self, "floats", floats)
        object.__setattr__(self, "box", _shrunk_box(self.grid, self.margin))

    floats: FloatArray = field(init=False, repr=False, compare=False)
    """The spec's scalars packed for the kernels, shape (9,)."""
    box: np.ndarray = field(init=False, repr=False, compare=False)
    """``[lo_i, hi_i, lo_j, hi_j, count]`` of the nodes of Ω shrunk by the margin."""

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, crop: int = 15,
                      value_scale: float | None = None, gradient_length: float | None = None,
                      clip: float = 10.0, layout: Layout = "dict",
                      action: ActionKind = "continuous") -> AgentSpec:
        """The spec of a scenario.

        Parameters
        ----------
        scenario : Scenario
            The scenario (its grid, v_c, dt and formation radius).
        crop : int, optional
            Side of the crops, nodes (default 15).
        value_scale : float, optional
            Concentration scale (default: the initial field's peak |z|, or 1 if it is zero).
        gradient_length : float, optional
            Gradient length, domain units (default: the formation radius).
        clip : float, optional
            Bound of the scaled features.
        layout : {"dict", "flat"}, optional
            Observation layout.
        action : {"continuous", "discrete"}, optional
            Action kind.

        Returns
        -------
        AgentSpec
            The spec.
        """
        if value_scale is None:
            peak = float(np.abs(initial_field(scenario)).max())
            value_scale = peak if peak > 0.0 else 1.0
        radius = scenario.robots.formation_radius
        return cls(grid=scenario.grid, speed=scenario.robots.speed, dt=scenario.field.dt,
                   margin=radius, crop=crop, value_scale=float(value_scale),
                   gradient_length=float(radius if gradient_length is None
                                         else gradient_length),
                   clip=float(clip), layout=layout, action=action)

    @property
    def size(self) -> int:
        """Length of the flat observation, ``8 + 2 c²``."""
        return 8 + 2 * self.crop * self.crop

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the flat observation (float32, shape (:attr:`size`,))."""
        c, n = self.clip, self.crop * self.crop
        low = np.concatenate([[-c, -c, -c, 0.0, 0.0, 0.0, 0.0, 0.0], np.full(n, -c),
                              np.full(n, -1.0)]).astype(np.float32)
        high = np.concatenate([np.full(6, c), [1.0, 1.0], np.full(n, c),
                               np.full(n, 1.0)]).astype(np.float32)
        return low, high

    def split(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """The dict layout as views of a flat observation (or a batch of them).

        Parameters
        ----------
        flat : ndarray, shape (..., size)
            Flat observations.

        Returns
        -------
        dict
            ``{"filter": (..., 6), "position": (..., 2), "map": (..., c, c),
            "visited": (..., c, c)}``, views of ``flat``.
        """
        c = self.crop
        lead = flat.shape[:-1]
        n = c * c
        return {"filter": flat[..., 0:6], "position": flat[..., 6:8],
                "map": flat[..., 8 : 8 + n].reshape(*lead, c, c),
                "visited": flat[..., 8 + n : 8 + 2 * n].reshape(*lead, c, c)}

    @staticmethod
    def pack(obs: Observation) -> FloatArray:
        """The filter scalars of a planner's observation as :func:`features_into` takes them."""
        cov = obs.gradient_cov
        return np.array([obs.value, obs.gradient[0], obs.gradient[1], obs.value_std,
                         cov[0, 0], cov[1, 1], obs.centre[0], obs.centre[1]])

    def features(self, obs: Observation) -> np.ndarray:
        """The flat observation of a planner's :class:`~fieldseek.planning.base.Observation`.

        Parameters
        ----------
        obs : Observation
            What the runner hands a planner (its ``map`` must have a ``mean``).

        Returns
        -------
        ndarray of float32, shape (:attr:`size`,)
            A new array.
        """
        out = np.empty(self.size, dtype=np.float32)
        features_kernel(self.pack(obs), obs.map.mean, obs.visited.kernel_buffers()[0],
                        self.crop, self.floats, out)
        return out

    def observe(self, obs: Observation) -> Any:
        """The observation of ``obs`` in this spec's layout (new arrays).

        Parameters
        ----------
        obs : Observation
            What the runner hands a planner.

        Returns
        -------
        dict or ndarray
            The dict of four float32 arrays, or the flat vector (:meth:`features`).
        """
        if self.layout == "flat":
            return self.features(obs)
        c = self.crop
        out = {"filter": np.empty(6, np.float32), "position": np.empty(2, np.float32),
               "map": np.empty((c, c), np.float32), "visited": np.empty((c, c), np.float32)}
        features_into(self.pack(obs), obs.map.mean, obs.visited.kernel_buffers()[0], c,
                      self.floats, out["filter"], out["position"], out["map"], out["visited"])
        return out

    def unit_action(self, action: Any) -> tuple[float, float]:
        """A continuous or discrete action as a fraction of v_c per axis.

        Parameters
        ----------
        action : array_like of shape (2,), or int
            The action (an index into :data:`COMPASS` when :attr:`action` is discrete).

        Returns
        -------
        ax, ay : float
            Finite fractions of v_c.

        Raises
        ------
        ValueError
            For an action of the wrong shape, a non-finite one, or an index out of range.
        TypeError
            For a discrete action that is not one integer, or values that are not real.
        """
        if self.action == "discrete":
            a = np.asarray(action)
            if a.shape != () or a.dtype.kind not in "iu":
                raise TypeError(f"discrete action {action!r}: must be one integer "
                                f"0..{len(COMPASS) - 1}")
            index = int(a)
            if not 0 <= index < len(COMPASS):
                raise ValueError(f"discrete action {index}: expected 0..{len(COMPASS) - 1}")
            return float(COMPASS[index, 0]), float(COMPASS[index, 1])
        if not (isinstance(action, np.ndarray) and action.shape == (2,)
                and action.dtype.kind == "f"):
            action = np.asarray(action)
            if action.dtype.kind not in "biuf":
                raise TypeError(f"action {action!r}: must hold real numbers "
                                f"(got {action.dtype})")
            if action.shape != (2,):
                raise ValueError(f"action of shape {action.shape}: expected shape (2,)")
        ax, ay = float(action[0]), float(action[1])
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ValueError(f"non-finite action {[ax, ay]}")
        return ax, ay

    def velocity(self, action: Any, centre: FloatArray) -> FloatArray:
        """The centre velocity of an action (:func:`action_velocity_kernel`).

        Parameters
        ----------
        action : array_like of shape (2,), or int
            The action.
        centre : ndarray, shape (2,)
            The centre, domain units.

        Returns
        -------
        ndarray, shape (2,)
            Velocity, domain units per unit time.
        """
        ax, ay = self.unit_action(action)
        vx, vy = action_velocity_kernel(ax, ay, float(centre[0]), float(centre[1]),
                                        self.floats)
        return np.array([vx, vy])

    def omega_visited(self, mask: BoolArray, count: int) -> bool:
        """Whether no unvisited node is left in Ω shrunk by the margin.

        Parameters
        ----------
        mask : ndarray of bool, shape (nx, ny)
            Visited flags.
        count : int
            Number of visited nodes.

        Returns
        -------
        bool
            :func:`omega_visited_kernel` of the spec's box.
        """
        return bool(omega_visited_kernel(mask, count, self.box))


def _shrunk_box(grid: Grid, margin: float) -> np.ndarray:
    """The node box of Ω shrunk by ``margin``, as :func:`nearest_unvisited` draws it."""
    lx, ly = grid.extent
    eps = 1e-9
    lo_i = lo_j = math.ceil(margin / grid.spacing - eps)
    hi_i = min(math.floor((lx - margin) / grid.spacing + eps), grid.nx - 1)
    hi_j = min(math.floor((ly - margin) / grid.spacing + eps), grid.ny - 1)
    count = max(hi_i - lo_i + 1, 0) * max(hi_j - lo_j + 1, 0)
    return np.array([lo_i, hi_i, lo_j, hi_j, count], dtype=np.int64)


class SourceTracker:
    """True sources the formation centre has come within the found radius of.

    The agent declares nothing, so a true source counts as *found* when the centre comes
    within one view-scope width (``SOURCE_FOUND_SCOPE_WIDTHS × 2 × formation radius``, the
    radius the runner's metrics match declarations with) of where the metrics put it at that
    step (:func:`source_visits_kernel`).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its sources, wind, dt and formation radius).
    """

    def __init__(self, scenario: Scenario) -> None:
        from fieldseek.experiment.result import SOURCE_FOUND_SCOPE_WIDTHS

        pos = scenario.source_positions().astype(np.float64).reshape(-1, 2)
        wind = np.asarray(scenario.field.advection, dtype=np.float64)
        vel = np.zeros_like(pos)
        for n, src in enumerate(scenario.field.sources):
            if src.emission == 0.0:
                vel[n] = wind
        self.starts, self.velocities, self.wind = pos, vel, wind
        self.dt = scenario.field.dt
        self.radius = SOURCE_FOUND_SCOPE_WIDTHS * 2.0 * scenario.robots.formation_radius
        self.found = np.zeros(pos.shape[0], dtype=np.uint8)
        self.count = 0
        """Number of true sources found so far."""

    def reset(self) -> None:
        """Forget every source found."""
        self.found[:] = 0
        self.count = 0

    def visit(self, centre: FloatArray, step: int) -> int:
        """Mark the sources near ``centre`` at ``step``; return how many are new.

        Parameters
        ----------
        centre : ndarray, shape (2,)
            The formation centre, domain units.
        step : int
            The step index.

        Returns
        -------
        int
            Newly found sources.
        """
        if self.count == self.found.size:
            return 0
        new = int(source_visits_kernel(float(centre[0]), float(centre[1]), step * self.dt,
                                       self.starts, self.velocities, self.wind, self.radius,
                                       self.found))
        self.count += new
        return new
