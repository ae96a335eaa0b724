"""An analytic closed loop for planners, without the Kalman filter or the PDE (ablations).

The truth is an analytic sum of diffusing Gaussian plumes in free space (no boundary, no
advection): plume s has variance ``σ0² + 2θt`` and peak ``A σ0² / (σ0² + 2θt)`` (mass
conserved). The observation is the truth at the centre plus Gaussian noise (gradient noise
with the covariance reported to the planner), the centre moves by ``velocity * dt`` (exact
tracking), and the view-scope Γ is the diamond of four robots at ``radius`` on the axes
around the centre (the finite-difference stencil of the paper's Fig. 2).

It isolates a planner's decisions from the estimation: ``benchmarks/ablation_planner.py``
ablates the seeking rules with it and ``tests/planning`` checks planner invariants on it. The
real loop is :mod:`fieldseek.experiment.runner`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fieldseek.field.grid import FloatArray, Grid
from fieldseek.planning.base import Command, Observation, Planner, PlanningContext
from fieldseek.planning.visited import VisitedMap


@dataclass(frozen=True)
class GaussianPlumes:
    """Diffusing Gaussian plumes.

    Parameters
    ----------
    positions : ndarray, shape (S, 2)
        Plume centres, domain units.
    amplitude : float
        Initial peak, concentration units.
    width : float
        Initial standard deviation σ0, domain units.
    diffusion : float
        θ, domain units² per unit time.
    """

    positions: FloatArray
    amplitude: float = 10.0
    width: float = 8.0
    diffusion: float = 0.1

    def _terms(self, point: FloatArray, t: float) -> tuple[FloatArray, FloatArray, float]:
        var = self.width**2 + 2.0 * self.diffusion * t
        diff = self.positions - point
        vals = self.amplitude * self.width**2 / var * np.exp(-np.sum(diff**2, axis=1) / (2 * var))
        return vals, diff, var

    def value(self, point: FloatArray, t: float) -> float:
        """Concentration at ``point`` (shape (2,)) and time ``t``."""
        vals, _, _ = self._terms(point, t)
        return float(vals.sum())

    def gradient(self, point: FloatArray, t: float) -> FloatArray:
        """Gradient, shape (2,), concentration units per domain unit."""
        vals, diff, var = self._terms(point, t)
        return np.asarray((vals[:, None] * diff).sum(axis=0) / var)


@dataclass(frozen=True)
class HarnessConfig:
    """One harness episode's setting (defaults: the paper's field of Sec. IV).

    Parameters
    ----------
    grid : Grid
        Domain.
    plumes : GaussianPlumes
        Truth.
    start : ndarray, shape (2,)
        Initial centre, domain units.
    radius : float
        Formation radius (also the margin; scope width ``2 * radius``), domain units.
    speed, dt : float
        v_c and step duration.
    steps : int
        Maximum steps.
    gradient_noise, value_noise : float
        Standard deviations of the observation noise.
    source_limit : int or None
        Passed in the context.
    """

    grid: Grid = field(default_factory=lambda: Grid(100, 100, 1.0))
    plumes: GaussianPlumes = field(
        default_factory=lambda: GaussianPlumes(np.array([[20.0, 30.0], [80.0, 70.0]]))
    )
    start: FloatArray = field(default_factory=lambda: np.array([10.0, 10.0]))
    radius: float = 3.0
    speed: float = 1.0
    dt: float = 1.0
    steps: int = 400
    gradient_noise: float = 0.02
    value_noise: float = 0.025
    source_limit: int | None = 2

    def context(self) -> PlanningContext:
        """Return the planning context of this setting."""
        return PlanningContext(self.grid, self.speed, self.dt, self.radius, self.start,
                               2.0 * self.radius, self.source_limit)


@dataclass(frozen=True)
class HarnessRun:
    """Record of one harness episode.

    Parameters
    ----------
    centres : ndarray, shape (K+1, 2)
        Centre at each step, domain units.
    commands : list of Command
        The K commands.
    visited : VisitedMap
        Final visited map.
    """

    centres: FloatArray
    commands: list[Command]
    visited: VisitedMap

    @property
    def sources(self) -> FloatArray:
        """Declared source positions, shape (S, 2)."""
        found = [c.source.position for c in self.commands if c.source is not None]
        return np.array(found).reshape(-1, 2)

    @property
    def destinations(self) -> FloatArray:
        """Chosen destinations, shape (M, 2)."""
        found = [c.destination for c in self.commands if c.destination is not None]
        return np.array(found).reshape(-1, 2)


def diamond(centre: FloatArray, radius: float) -> FloatArray:
    """Four robots at ``radius`` along ±x and ±y of ``centre``, shape (4, 2)."""
    offsets = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]) * radius
    return np.asarray(centre + offsets)


def run(planner: Planner, config: HarnessConfig, seed: int) -> HarnessRun:
    """Run one closed-loop episode.

    Parameters
    ----------
    planner : Planner
        The planner under test.
    config : HarnessConfig
        The setting.
    seed : int
        Seeds the one generator used for both the noise and the planner.

    Returns
    -------
    HarnessRun
        Trajectory, commands and the final visited map.
    """
    rng = np.random.default_rng(seed)
    ctx = config.context()
    visited = VisitedMap(config.grid)
    state = planner.init(ctx, rng)
    centre = np.array(config.start, dtype=np.float64)
    centres, commands = [centre.copy()], []
    cov = np.eye(2) * config.gradient_noise**2
    for k in range(config.steps):
        t = k * config.dt
        visited.mark_polygon(diamond(centre, config.radius))
        value = config.plumes.value(centre, t) + config.value_noise * rng.standard_normal()
        grad = config.plumes.gradient(centre, t) + config.gradient_noise * rng.standard_normal(2)
        obs = Observation(k, centre.copy(), value, grad, cov, visited)
        state, cmd = planner.step(state, obs, ctx, rng)
        commands.append(cmd)
        if cmd.done:
            break
        centre = centre + cmd.velocity * config.dt
        centres.append(centre.copy())
    return HarnessRun(np.array(centres), commands, visited)


def found_all(found: FloatArray, truth: FloatArray, tolerance: float) -> bool:
    """Tell whether every true source has a declared source within ``tolerance``.

    Parameters
    ----------
    found : ndarray, shape (M, 2)
        Declared sources, domain units.
    truth : ndarray, shape (S, 2)
        True sources, domain units.
    tolerance : float
        Largest distance that counts as found, domain units.

    Returns
    -------
    bool
        False when nothing was declared.
    """
    if found.size == 0:
        return False
    dist = np.linalg.norm(truth[:, None, :] - found[None, :, :], axis=2)
    return bool(np.all(dist.min(axis=1) <= tolerance))


def false_count(found: FloatArray, truth: FloatArray, tolerance: float) -> int:
    """Count declared sources farther than ``tolerance`` from every true source.

    Parameters
    ----------
    found : ndarray, shape (M, 2)
        Declared sources, domain units.
    truth : ndarray, shape (S, 2)
        True sources, domain units.
    tolerance : float
        Largest distance to a true source that is not false, domain units.

    Returns
    -------
    int
        Declared sources that are false.
    """
    if found.size == 0:
        return 0
    dist = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2)
    return int(np.sum(dist.min(axis=1) > tolerance))
