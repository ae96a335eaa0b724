"""The ``informative`` planner: seek as the paper does, explore where the map is uncertain.

Seeking is ``proposed``'s (gradient ascent (5), the local-maximum test, the no-climb-back
rule). Exploration replaces Algorithm 1's "away from the visited area" by what the mapper
expects to learn on the way: each candidate destination c (rings of several radii around r_c)
is scored by the *rate* at which travelling there sweeps posterior uncertainty,

    score(c) = Σ_{r on the swept strip r_c → c} σ(r) Δ² / (steps to reach c),

where σ is the mapper's per-node standard deviation (``Observation.map.std``), raised on nodes
never inside Γ to at least ``unseen`` × the map's peak |ẑ| (a plume not found yet: a mapper's σ
only speaks of what it models, and a source model is silent about sources it has not met),
and the strip is as wide as the view-scope. For a Gaussian error the expected |z − ẑ| of a node is
√(2/π) σ, so the numerator is proportional to the mapping error the strip is expected to
remove once observed; dividing by the travel time makes a short leg into an uncertain region
beat a long one through a known one. The best candidate is taken (the draw is deterministic;
``temperature`` > 0 softens it into a softmax over score / max score).

With a mapper that has no uncertainty model (``paper``: σ is NaN) the planner falls back to
Algorithm 1, so ``informative`` with ``paper`` is ``proposed``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fieldseek.field.grid import FloatArray, sample_bilinear
from fieldseek.planning.base import Observation, PlanningContext
from fieldseek.planning.destination import softmax
from fieldseek.planning.proposed import ProposedPlanner

__all__ = ["InformativeParams", "InformativePlanner", "strip_scores"]

#: Samples across the swept strip (its width is the view-scope's).
STRIP_SAMPLES = 5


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
        σ assumed at least on never-visited nodes, as a fraction of the map's peak |ẑ|.
    """

    radii: tuple[float, ...] = (0.5, 1.0, 1.5)
    candidates: int = 36
    temperature: float = 0.0
    unseen: float = 0.1

    def __post_init__(self) -> None:
        if not self.radii or min(self.radii) <= 0.0:
            raise ValueError(f"informative radii must be positive, got {self.radii}")
        if self.candidates < 1:
            raise ValueError(f"informative_candidates must be >= 1, got {self.candidates}")
        if self.temperature < 0.0:
            raise ValueError(f"informative_temperature must be >= 0, got {self.temperature}")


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


@dataclass(frozen=True)
class InformativePlanner(ProposedPlanner):
    """``proposed``'s seeking with destinations chosen where the mapper is uncertain.

    Parameters
    ----------
    informative : InformativeParams
        Candidate rings and the draw.
    """

    informative: InformativeParams = field(default_factory=InformativeParams)
    name: str = "informative"

    def choose_destination(self, obs: Observation, ctx: PlanningContext,
                           rng: np.random.Generator) -> FloatArray | None:
        """The candidate that sweeps the most σ per step; Algorithm 1 without a σ map.

        Parameters
        ----------
        obs : Observation
            This step's observation; ``obs.map.std`` is read.
        ctx : PlanningContext
            Grid, speed, margin and scope width.
        rng : numpy.random.Generator
            Used by the softmax draw (``temperature`` > 0) and by the fallback.

        Returns
        -------
        ndarray, shape (2,), or None
            The destination (domain units), or None when there is nowhere to go.
        """
        std = None if obs.map is None else obs.map.std
        if std is None or not np.isfinite(std).all():
            return super().choose_destination(obs, ctx, rng)
        cands = self._ring(obs.centre, ctx)
        if len(cands) == 0:
            return super().choose_destination(obs, ctx, rng)
        floor = self.informative.unseen * float(np.abs(obs.map.mean).max())
        if floor > 0.0:
            std = np.where(obs.visited.mask, std, np.maximum(std, floor))
        score = strip_scores(std, ctx, obs.centre, cands)
        if not np.any(score > 0.0):
            return super().choose_destination(obs, ctx, rng)
        if self.informative.temperature == 0.0:
            return cands[int(np.argmax(score))].copy()
        p = softmax(score / score.max(), self.informative.temperature)
        return cands[int(np.searchsorted(np.cumsum(p), rng.random() * p.sum()))].copy()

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
