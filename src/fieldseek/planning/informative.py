"""The ``informative`` planner: seek as the paper does, explore where the map is uncertain.

Seeking is ``proposed``'s (gradient ascent (5), the local-maximum test, the no-climb-back
rule). Exploration replaces Algorithm 1's "away from the visited area" by what the team
expects to learn on the way: each candidate destination c (rings of several radii around r_c)
is scored by the *rate* at which travelling there is expected to remove mapping error,

    score(c) = [ √(2/π) Σ_{strip r_c → c} σ Δ²  +  λ M̄ G(c) / |Ω| ] / (steps to reach c).

The first term is the error the mapper expects to remove where it models the field: σ is its
per-node standard deviation (``Observation.map.std``), summed over a strip as wide as Γ (for
a Gaussian error the expected |z − ẑ| of a node is √(2/π) σ). The second is the error of a
source *not yet found*, of which a source model's σ says nothing: G(c) is the prior area of
such a source the leg would newly rule in or out at the detection range R
(:mod:`~fieldseek.planning.search_cover`, its cover carried in the planner's state), λ the
expected number of sources not yet found in Ω a priori (``prior``) and M̄ the mass a source
carries, estimated as the map's Σ|ẑ| Δ² per known source (a source missed is an error of its
mass). Until the mapper reports a source the search term alone decides: σ then speaks only
of the noise along the path, and there is no mass to weigh a discovery by. Dividing by the
travel time makes a short leg into an unknown region beat a long one through a known one.
The best candidate is taken (``temperature`` > 0 softens it into a softmax over score / max
score).

Three rules spend fewer steps on what is known or idle (all on by default: ``adopt``,
``interrupt``, ``patience``):

* a source the mapper reports (``Observation.map.sources``: the ``plume`` mapper reports
  those its gate trusts) and that no declaration is near is declared at the mapper's estimate
  (one per step) once it has settled, the map peaks at it and map and filter agree at r_c;
  not while the formation, seeking, already stands within a scope width of it (the seeking's
  own test then ends at the field's maximum within ``window`` steps). The no-climb-back rule
  then ends a seek leg aimed at it: the climb would only confirm a source the map holds.
* an EXPLORE leg ends, for seeking, when the gradient turns significant and aims at no
  declared source after it has been weak on the leg: a plume not yet found, noticed on the
  way (a gradient the leg starts in is the plume it leaves; ending the leg for it makes a
  cycle between choosing a leg and climbing back).
* after an EXPLORE leg the paper's seeking holds still until its gradient is significant,
  ``window`` steps at most (the stall rule). With the mapper's uncertainty to go by,
  ``informative`` waits ``patience`` steps instead before choosing the next destination.

With a mapper that has no uncertainty model (``paper``: σ is NaN) none of this applies: the
planner is ``proposed`` step for step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fieldseek.checks import boolean, integer, positive_list, real
from fieldseek.estimation.mapper import known_std
from fieldseek.field.grid import FloatArray, sample_bilinear
from fieldseek.options import check_fields, group, option
from fieldseek.planning.base import (
    Command,
    DeclaredSource,
    Observation,
    PlanningContext,
    declared_trails,
)
from fieldseek.planning.destination import softmax
from fieldseek.planning.proposed import ProposedPlanner, ProposedState
from fieldseek.planning.search_cover import (
    cover_shape,
    initial_cover,
    leg_gains,
    mark_cover,
    two_leg_gains,
)
from fieldseek.planning.seeking import gradient_significance, near_declared, points_at_declared

__all__ = ["CoveredObservation", "InformativeParams", "InformativePlanner", "InformativeState",
           "strip_scores"]

#: Samples across the swept strip (its width is the view-scope's).
STRIP_SAMPLES = 5
#: A reported source is settled while it stays within this many grid spacings of where it
#: stood ``settle`` steps before (the fit's centre of a source seen well moves by hundredths
#: of a spacing a step; one still being climbed to, by tenths).
SETTLE_SPACINGS = 1.0
#: An adopted source must lie within this many grid spacings of the map's local maximum
#: (a node of the maximum is at most √2/2 spacings from it, and a fitted plume's peak may sit
#: on a neighbouring node).
PEAK_SPACINGS = 2.0
#: Largest disagreement of map and filter at r_c, in their joint σ, for adopting a source
#: (a Gaussian disagreement exceeds 3 σ with probability 0.3 %).
AGREE_SIGMAS = 3.0
#: An EXPLORE leg is ended for a gradient this many times seeking's significance: at 3 a
#: leg of 100 steps fires on noise about once (the χ²₂ tail e^{-4.5} is 1.1 % a step) and the
#: formation then coasts ``window`` steps after nothing; at 6 (e^{-18}) it does not, and a
#: plume's gradient grows past 6 a few steps after it passes 3.
INTERRUPT_FACTOR = 1.5
#: Candidates (the best by one leg) whose second leg the look-ahead scores: a second leg
#: costs ~13 first legs' work, and a leg far down the one-leg ranking seldom wins by its
#: second (12 of ~100 keeps one selection ~2 ms on the paper grid).
LOOKAHEAD_POOL = 12
#: Expected |z − ẑ| of a Gaussian error of standard deviation σ, over σ.
ABS_PER_SIGMA = math.sqrt(2.0 / math.pi)


#: Most candidates per ring and second-leg directions (each costs per decision, in Python).
MAX_RING_CANDIDATES = 10_000
MAX_LOOKAHEAD = 360
#: Most candidate rings, and the largest ring as a fraction of d (a ring far beyond the
#: domain only adds candidates the walls clip back).
MAX_RINGS = 16
MAX_RING_FRACTION = 100.0


@dataclass(frozen=True)
class InformativeParams:
    """Hyperparameters of the uncertainty-driven destination choice.

    Parameters
    ----------
    radii : tuple of float
        Radii of the candidate rings, as fractions of Algorithm 1's d
        (``destination_distance``); several radii let a short leg into an uncertain region
        compete with a long one.
    candidates : int
        Candidates per ring (evenly spaced angles).
    temperature : float
        0: take the best-scoring candidate; > 0: draw from softmax(score / max score / T).
    unseen : float
        σ assumed at least on never-visited nodes, as a fraction of the map's peak |ẑ|
        (0: off; the detection cover below is the better model of a plume not yet found).
    detection : float
        Detection radius R, domain units: a reading notices a source this far away with
        probability 1/e. Default 20: the built-in plumes (amplitude 3-10, width 6-8) stand
        6 noise σ (the ``plume`` mapper's add threshold) above noise 0.05 out to 15-23 units.
    prior : float
        λ, the expected number of sources not yet found in Ω before any reading
        (dimensionless, ≥ 0; 0 drops the discovery term). Default 1: "one more may be out
        there" is what a team that does not know the count should assume.
    wall : float
        The prior of a source not yet found falls linearly to zero within ``wall ·
        detection`` of the walls (≥ 0; 0: uniform), where a source would be seen or held at
        zero by the wall.
    lookahead : int
        Directions of a second leg (length d) scored after each candidate: a leg is worth
        what it sweeps and what it leads to (0: one leg; default 12, every 30°).
    adopt : bool
        Declare the mapper's reported sources and stop climbing to them.
    interrupt : bool
        End an EXPLORE leg for seeking when the gradient turns significant (``INTERRUPT_FACTOR``
        × seeking's threshold) and aims at no declared source (a plume not yet found,
        noticed on the way).
    settle : int
        A reported source is adopted once its estimate has stayed within ``SETTLE_SPACINGS``
        grid spacings for this many consecutive steps (≥ 1; default 5: the ``plume`` gate
        trusts a source while the fit still moves it by several units a step, and a
        declaration is final).
    patience : int
        Steps to hold for a significant gradient after an EXPLORE leg before choosing the
        next destination (≥ 0; default 2: the filter needs a couple of readings at a new
        place, where the paper's stall rule waits ``window`` = 12).
    """

    radii: tuple[float, ...] = option((0.5, 1.0, 1.5),
                                      positive_list(MAX_RING_FRACTION, MAX_RINGS),
                                      "candidate rings, fractions of d")
    candidates: int = option(36, integer(1, MAX_RING_CANDIDATES), "candidates per ring")
    temperature: float = option(0.0, real(0.0), "0 takes the best candidate; > 0 draws")
    unseen: float = option(0.0, real(0.0), "σ floor off Γ's trail, × peak |ẑ|")
    detection: float = option(20.0, real(0.0, strict=True), "detection radius R, length")
    prior: float = option(1.0, real(0.0), "sources not yet found expected in Ω")
    wall: float = option(1.0, real(0.0), "prior taper at the walls, × R")
    lookahead: int = option(12, integer(0, MAX_LOOKAHEAD), "second-leg directions (0: one leg)")
    adopt: bool = option(True, boolean(), "declare the mapper's settled sources")
    interrupt: bool = option(True, boolean(), "a new plume's gradient ends an EXPLORE leg")
    settle: int = option(5, integer(1), "steps a mapped source must stay put")
    patience: int = option(2, integer(0), "steps to wait for a gradient on arrival")

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class InformativeState:
    """State of :class:`InformativePlanner`.

    Parameters
    ----------
    inner : ProposedState
        ``proposed``'s state (mode, seek leg, declared sources, destination).
    cover : ndarray, shape (mx, my)
        Detection cover c on the planning grid (plume frame), in [0, 1]; a new array each
        step (never written once in a state).
    mapped : ndarray, shape (S, 2)
        The mapper's reported sources at the previous step, plume frame, domain units.
    anchors : ndarray, shape (S, 2)
        Where each of them has stayed since its streak began, plume frame, domain units.
    steady : ndarray of int, shape (S,)
        Steps in each streak.
    quiet : bool
        The gradient has been below the interrupt's significance at some step of the current
        EXPLORE leg: a strong gradient after that is a plume noticed on the way, not the one
        the leg set out from.
    """

    inner: ProposedState
    cover: FloatArray
    mapped: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    anchors: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    steady: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    quiet: bool = False


@dataclass(frozen=True)
class CoveredObservation(Observation):
    """An observation with the planner's detection cover, for :meth:`choose_destination`.

    Parameters
    ----------
    cover : ndarray, shape (mx, my), optional
        Detection cover after this step's readings (None: no discovery term).
    shift : ndarray, shape (2,), optional
        Domain point to plume frame: ``−v t``, domain units.
    """

    cover: FloatArray | None = None
    shift: FloatArray = field(default_factory=lambda: np.zeros(2))


def strip_scores(std: FloatArray, ctx: PlanningContext, centre: FloatArray,
                 targets: FloatArray) -> FloatArray:
    """The uncertainty each straight leg sweeps per step of travel.

    Parameters
    ----------
    std : ndarray, shape (nx, ny)
        The mapper's per-node standard deviation, concentration units.
    ctx : PlanningContext
        Grid, speed, step and the view-scope's width.
    centre : ndarray, shape (2,)
        Start of every leg r_c, domain units.
    targets : ndarray, shape (C, 2)
        Leg ends, domain units.

    Returns
    -------
    ndarray, shape (C,)
        Σ σ Δ² over the strip of each leg, over its travel steps (concentration · area per
        step); 0 for a leg of zero length.
    """
    c = np.asarray(centre, dtype=np.float64)
    legs = np.asarray(targets, dtype=np.float64).reshape(-1, 2) - c
    length = np.hypot(legs[:, 0], legs[:, 1])
    spacing = ctx.grid.spacing
    along = max(int(math.ceil(float(length.max(initial=0.0)) / spacing)), 1)
    t = (np.arange(along) + 1.0) / along  # (J,) fractions of each leg
    unit = legs / np.maximum(length, 1e-12)[:, None]
    normal = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
    across = np.linspace(-0.5, 0.5, STRIP_SAMPLES) * ctx.scope_width
    pts = (c + legs[:, None, None, :] * t[None, :, None, None]
           + normal[:, None, None, :] * across[None, None, :, None])  # (C, J, M, 2)
    sigma = sample_bilinear(std, ctx.grid, pts.reshape(-1, 2)).reshape(pts.shape[:3])
    # Each sample stands for (leg length / J) x (width / M) of area.
    area = (length / along)[:, None, None] * (ctx.scope_width / STRIP_SAMPLES)
    gain = (sigma * area).sum(axis=(1, 2))
    steps = np.maximum(length / ctx.step_length, 1.0)
    return np.where(length > 0.0, gain / steps, 0.0)


def _map_peaks_at(mean: FloatArray, ctx: PlanningContext, pos: FloatArray,
                  radius: float) -> bool:
    """Whether the map's highest node within ``radius`` of ``pos`` is at ``pos``.

    A source model that describes a plume of another shape by several sources reports
    components that are not the field's maximum; only one the map peaks at is adopted.
    """
    g = ctx.grid
    i, j = pos / g.spacing
    r = radius / g.spacing
    i0, i1 = max(int(math.floor(i - r)), 0), min(int(math.ceil(i + r)), g.nx - 1)
    j0, j1 = max(int(math.floor(j - r)), 0), min(int(math.ceil(j + r)), g.ny - 1)
    if i1 < i0 or j1 < j0:
        return False
    window = mean[i0:i1 + 1, j0:j1 + 1]
    a, b = np.unravel_index(int(np.argmax(window)), window.shape)
    return math.hypot(i0 + a - i, j0 + b - j) <= PEAK_SPACINGS


def _standing_on(obs: Observation, ctx: PlanningContext, pos: FloatArray,
                 inner: ProposedState) -> bool:
    """Whether the formation, seeking, is within a scope width of ``pos``.

    There the seeking's own test ends the leg within ``window`` steps at the field's maximum,
    which a source model of the wrong shape misplaces by several units.
    """
    return inner.mode == "seek" and math.hypot(
        float(pos[0] - obs.centre[0]), float(pos[1] - obs.centre[1])) <= ctx.scope_width


def _has_sigma(obs: Observation) -> bool:
    """Whether the mapper gives a finite σ map (``paper``'s is NaN)."""
    std = None if obs.map is None else getattr(obs.map, "std", None)
    return std is not None and bool(np.isfinite(std).all())


def _map_agrees(obs: Observation, ctx: PlanningContext) -> bool:
    """Whether the map and the filter agree on ẑ(r_c) within ``AGREE_SIGMAS`` joint σ.

    A source model that cannot describe the plume it fits (another shape) reports sources
    where the plume is not; where the formation reads, its filter then disagrees with the map.
    """
    here = np.asarray(obs.centre, dtype=np.float64)[None, :]
    z = float(sample_bilinear(obs.map.mean, ctx.grid, here)[0])
    s = float(sample_bilinear(obs.map.std, ctx.grid, here)[0])
    sd = math.hypot(s, obs.value_std if math.isfinite(obs.value_std) else 0.0)
    return abs(z - obs.value) <= AGREE_SIGMAS * sd


def _with_sources(s: ProposedState, sources: tuple[DeclaredSource, ...],
                  done: bool) -> ProposedState:
    return ProposedState(mode=s.mode, seek=s.seek, sources=sources, destination=s.destination,
                         explore_left=s.explore_left, done=s.done or done)


@dataclass(frozen=True)
class InformativePlanner(ProposedPlanner):
    """``proposed``'s seeking with destinations chosen where the mapper is uncertain.

    Parameters
    ----------
    informative : InformativeParams
        Candidate rings, the discovery model and the draw.
    """

    informative: InformativeParams = group(InformativeParams)
    name: str = "informative"

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> InformativeState:  # type: ignore[override]
        """Return the initial state: ``proposed``'s, and nothing covered; ``rng`` unused."""
        return InformativeState(ProposedState(), initial_cover(ctx.grid.extent,
                                                               self.informative.detection,
                                                               self.informative.wall))

    def step(  # type: ignore[override]
        self, state: InformativeState, obs: Observation, ctx: PlanningContext,
        rng: np.random.Generator,
    ) -> tuple[InformativeState, Command]:
        """Advance one step: mark the cover, run ``proposed``'s step, adopt mapped sources.

        Parameters
        ----------
        state : InformativeState
            ``proposed``'s state and the detection cover so far.
        obs : Observation
            This step's observation (centre, filter estimates, visited map, the mapper's
            state).
        ctx : PlanningContext
            Speed, step, margin, scope width, wind and source limit.
        rng : numpy.random.Generator
            Used by the softmax draw (``temperature`` > 0) and by the fallback.

        Returns
        -------
        state : InformativeState
            The next state.
        command : Command
            As ``proposed``'s, with ``source`` set on the step a mapped source is adopted.
        """
        p = self.informative
        if not _has_sigma(obs):  # Algorithm 1 and the paper's seeking, as ``proposed``
            inner, cmd = super().step(state.inner, obs, ctx, rng)
            return InformativeState(inner, state.cover, state.mapped, state.anchors,
                                    state.steady, state.quiet), cmd
        _, cell = cover_shape(ctx.grid.extent, p.detection)
        shift = -np.asarray(ctx.advection, dtype=np.float64) * (obs.step * ctx.dt)
        cover = state.cover.copy()
        mark_cover(cover, cell, float(obs.centre[0] + shift[0]), float(obs.centre[1] + shift[1]),
                   p.detection)
        seen = CoveredObservation(obs.step, obs.centre, obs.value, obs.gradient,
                                  obs.gradient_cov, obs.visited, obs.map, obs.value_std,
                                  cover=cover, shift=shift)
        inner = state.inner
        strong = gradient_significance(obs.gradient, obs.gradient_cov) >= (
            INTERRUPT_FACTOR * self.seek.gradient_significance)
        # A plume is new on this leg once the gradient has been weak on it at least once.
        quiet = state.quiet or not strong
        if (p.interrupt and inner.mode == "explore" and strong and state.quiet
                and self._aims_elsewhere(inner, obs, ctx)):
            inner = ProposedState(mode="seek", sources=inner.sources)
        inner, cmd = super().step(inner, seen, ctx, rng)
        if (not cmd.done and inner.mode == "seek" and cmd.source is None
                and inner.seek.insignificant > p.patience and not inner.seek.heading.any()):
            # Holding still for a gradient that does not come: explore now.
            inner, cmd = self._explore(inner, seen, ctx, rng, None)
        if cmd.destination is not None:  # a new leg: its start's gradient is not news
            quiet = not strong
        mapped, anchors, steady = self._settled(state, obs, ctx)
        if p.adopt and not cmd.done and cmd.source is None:
            inner, cmd = self._adopt(inner, cmd, obs, ctx, mapped - shift, steady)
        return InformativeState(inner, cover, mapped, anchors, steady, quiet), cmd

    def _aims_elsewhere(self, inner: ProposedState, obs: Observation,
                        ctx: PlanningContext) -> bool:
        """Whether the centre is far from, and the gradient aims at none of, the declared."""
        here = declared_trails(inner.sources, obs.step, ctx)
        return not (near_declared(obs.centre, here, self.seek.radius(ctx)) or points_at_declared(
            obs.centre, obs.gradient, here, self.seek.revisit_angle))

    def _settled(self, state: InformativeState, obs: Observation,
                 ctx: PlanningContext) -> tuple[FloatArray, FloatArray, np.ndarray]:
        """The mapper's sources now, where each has stayed since, and for how many steps.

        Positions are compared in the plume frame (``x − v t``), where an initial plume in a
        wind stands still; a source is the same as the nearest one of the last step, and its
        streak restarts once it is more than ``SETTLE_SPACINGS`` spacings from where the
        streak began.
        """
        reported = None if obs.map is None else getattr(obs.map, "sources", None)
        if reported is None or len(reported) == 0:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
        shift = -np.asarray(ctx.advection, dtype=np.float64) * (obs.step * ctx.dt)
        now = np.asarray(reported, dtype=np.float64).reshape(-1, 2) + shift
        anchor = now.copy()
        steady = np.ones(len(now), dtype=np.int64)
        if len(state.mapped):
            d = np.hypot(*(now[:, None, :] - state.mapped[None, :, :]).transpose(2, 0, 1))
            near = d.argmin(axis=1)
            moved = np.hypot(*(now - state.anchors[near]).T)
            still = moved <= SETTLE_SPACINGS * ctx.grid.spacing
            anchor = np.where(still[:, None], state.anchors[near], now)
            steady = np.where(still, state.steady[near] + 1, 1)
        return now, anchor, steady

    def _adopt(self, inner: ProposedState, cmd: Command, obs: Observation,
               ctx: PlanningContext, mapped: FloatArray,
               steady: np.ndarray) -> tuple[ProposedState, Command]:
        """Declare the first settled mapped source no declaration is near (one a step)."""
        if not _map_agrees(obs, ctx):
            return inner, cmd
        here = declared_trails(inner.sources, obs.step, ctx)
        radius = self.seek.radius(ctx)
        for pos, n in zip(mapped, steady, strict=True):
            if (n < self.informative.settle or near_declared(pos, here, radius)
                    or _standing_on(obs, ctx, pos, inner)
                    or not _map_peaks_at(obs.map.mean, ctx, pos, radius)):
                continue
            value = float(sample_bilinear(obs.map.mean, ctx.grid, pos[None, :])[0])
            new = DeclaredSource(position=pos.copy(), step=obs.step, value=value)
            sources = (*inner.sources, new)
            done = ctx.source_limit is not None and len(sources) >= ctx.source_limit
            reason = f"planner.source_limit = {ctx.source_limit} sources declared"
            cmd = Command(np.zeros(2) if done else cmd.velocity, cmd.mode, done,
                          cmd.destination, new, reason if done else None)
            return _with_sources(inner, sources, done), cmd
        return inner, cmd

    def choose_destination(self, obs: Observation, ctx: PlanningContext,
                           rng: np.random.Generator,
                           away: FloatArray | None = None) -> FloatArray | None:
        """The candidate that removes the most expected error per step; Algorithm 1 without σ.

        Parameters
        ----------
        obs : Observation
            This step's observation; ``obs.map.std`` is read, and the detection cover when
            ``obs`` is a :class:`CoveredObservation`.
        ctx : PlanningContext
            Grid, speed, margin and scope width.
        rng : numpy.random.Generator
            Used by the softmax draw (``temperature`` > 0) and by the fallback.
        away : ndarray, shape (2,), optional
            Direction of a declared source uphill from r_c, for Algorithm 1 when it decides
            (the scores already discount what the map knows).

        Returns
        -------
        ndarray, shape (2,), or None
            The destination (domain units), or None when there is nowhere to go.
        """
        if not _has_sigma(obs):
            return super().choose_destination(obs, ctx, rng, away)
        std = obs.map.std
        cands = self._ring(obs.centre, ctx)
        if len(cands) == 0:
            return super().choose_destination(obs, ctx, rng, away)
        p = self.informative
        mean = obs.map.mean
        cover: FloatArray | None = getattr(obs, "cover", None)
        searching = cover is not None and p.prior > 0.0
        if searching:
            # The search term is this planner's model of sources not yet found: the
            # mapper's own share for them (``unseen_std``) would count them twice.
            std = known_std(obs.map, std)
        floor = p.unseen * float(np.abs(mean).max())
        if floor > 0.0:
            std = np.where(obs.visited.mask, std, np.maximum(std, floor))
        if cover is None or not searching:
            score = ABS_PER_SIGMA * strip_scores(std, ctx, obs.centre, cands)
        elif len(obs.map.sources) == 0:
            # Nothing found yet: σ speaks only of noise along the path, and there is no mass
            # to weigh a discovery by; the search alone decides.
            score = self._discovery(obs, cover, ctx, cands, 1.0, np.zeros(len(cands)))
        else:
            spacing = ctx.grid.spacing
            mass = float(np.abs(mean).sum()) * spacing * spacing / len(obs.map.sources)
            sigma = ABS_PER_SIGMA * strip_scores(std, ctx, obs.centre, cands)
            score = self._discovery(obs, cover, ctx, cands, mass, sigma)
        if not np.any(score > 0.0):
            return super().choose_destination(obs, ctx, rng, away)
        if p.temperature == 0.0:
            return cands[int(np.argmax(score))].copy()
        w = softmax(score / score.max(), p.temperature)
        return cands[int(np.searchsorted(np.cumsum(w), rng.random() * w.sum()))].copy()

    def _discovery(self, obs: Observation, cover: FloatArray, ctx: PlanningContext,
                   cands: FloatArray, mass: float, sigma: FloatArray) -> FloatArray:
        """``sigma`` plus λ M̄ G / |Ω| per travel step, shape (C,), (units of ``mass``) / step.

        The second leg of the look-ahead is scored for the ``LOOKAHEAD_POOL`` candidates
        best by one leg only (the look-ahead can only raise a score).
        """
        p = self.informative
        _, cell = cover_shape(ctx.grid.extent, p.detection)
        shift = np.asarray(getattr(obs, "shift", np.zeros(2)), dtype=np.float64)
        lx, ly = ctx.grid.extent
        scale = p.prior * mass / (lx * ly)
        gain = leg_gains(cover, cell, obs.centre + shift, cands + shift, p.detection)
        legs = cands - obs.centre
        score = sigma + scale * gain / np.maximum(np.hypot(legs[:, 0], legs[:, 1])
                                                  / ctx.step_length, 1.0)
        if p.lookahead > 0:
            pool = np.argsort(-score)[:LOOKAHEAD_POOL]
            angles = 2.0 * np.pi * np.arange(p.lookahead) / p.lookahead
            turns = self.destination.distance * np.stack([np.cos(angles), np.sin(angles)], 1)
            hx, hy = ctx.upper
            m = ctx.margin
            box = (m + shift[0], hx + shift[0], m + shift[1], hy + shift[1])
            rate = two_leg_gains(cover, cell, obs.centre + shift, cands[pool] + shift, turns,
                                 box, p.detection, ctx.step_length)
            score[pool] = sigma[pool] + scale * rate
        return np.asarray(score)

    def _ring(self, centre: FloatArray, ctx: PlanningContext) -> FloatArray:
        """Candidates on every ring that lie in Ω shrunk by the margin, shape (C, 2)."""
        k = self.informative.candidates
        angles = 2.0 * np.pi * np.arange(k) / k
        unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        radii = np.asarray(self.informative.radii) * self.destination.distance
        cands = (np.asarray(centre, dtype=np.float64)
                 + (radii[:, None, None] * unit[None, :, :]).reshape(-1, 2))
        hx, hy = ctx.upper
        m = ctx.margin
        keep = ((cands[:, 0] >= m) & (cands[:, 0] <= hx) & (cands[:, 1] >= m)
                & (cands[:, 1] <= hy))
        return cands[keep]
