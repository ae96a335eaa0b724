"""Stuck-sensor detection from the readings alone (no flag from the scenario).

A healthy sensor's successive readings differ by at least its noise: for robot i with a valid
reading at two successive opportunities, ``d = p_k − p_prev`` has
``E[d²] = 2σ² + (Δz)²``, where Δz is the change of the field at the robot between the two. The
filter predicts that change, ``δ = ẑ_k⁻(r_k) − ẑ⁺_prev(r_prev)`` (its prior at this step at
the robot against its posterior model at the last reading, both from the cooperative
filter's quadratic model). A sensor stuck at one value gives ``d = 0`` however the robot moves
and the field changes.

The test: over the robot's last :data:`FROZEN_WINDOW` valid differences (a camera patch
counts each slot), ``Σ d² < FROZEN_RATIO · Σ e``, with the expected squared change ``e = 2σ²``
for noisy sensors and ``e = δ²`` for noise-free ones. With noise the noise alone bounds a
healthy sensor's change from below, whatever the field does; the filter's prediction is not
used then, because its errors (after a burst, or a spike it absorbed while its prior was
vague) inflate δ and, in a first version that used ``2σ² + δ²``, excluded 2 healthy robots in
20 episodes with outliers and 2 with bursts. A healthy noisy sensor has a ratio of at least
about 1. Its chance of falling below 0.01: the 10 differences of 11 noise draws give
``Σd²/2σ² = ½ nᵀLn`` (L the path graph's Laplacian, nonzero eigenvalues λ_j with Πλ_j = 11),
and for small t ``P(Σ (λ_j/2) χ²₁ < t) ≈ t⁵ / (5! √11)``: 2.5e-8 per test at t = 0.1, 3e-5 per
300-step episode of 4 robots. So a robot sitting still on a flat field is not flagged; a
noise-free one is tested only where the filter predicts change (``Σ e > 0``).

A flagged robot is *excluded*: its readings are no longer used by the filter, the fill or the
mapper (it keeps its place in the formation), and the step is recorded. At least
:data:`MIN_TRUSTED` robots stay in use.

What it does not catch: a sensor stuck while the field at the robot truly does not change
(harmless: its value is then right), or one whose value drifts (the innovation gate rejects
its readings instead, and counts them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["FROZEN_RATIO", "FROZEN_WINDOW", "MIN_TRUSTED", "HealthBuffers", "SensorHealth",
           "frozen_check_kernel", "remember_model_kernel"]

#: Valid successive differences per robot in the test (the exclusion lags the freeze by as
#: many steps with a reading).
FROZEN_WINDOW = 10
#: Largest ratio of observed to expected squared change that counts as frozen.
FROZEN_RATIO = 0.01
#: Robots that stay in use whatever the test says (the filter's ``min_readings`` for points).
MIN_TRUSTED = 3


@numba.njit(cache=True)
def _model_at(mean: FloatArray, dx: float, dy: float) -> float:
    return (mean[0] + mean[1] * dx + mean[2] * dy
            + 0.5 * (mean[3] * dx * dx + 2.0 * mean[4] * dx * dy + mean[5] * dy * dy))


@numba.njit(cache=True)
def frozen_check_kernel(readings: FloatArray, per_robot: int, positions: FloatArray,
                        active: BoolArray, trusted: BoolArray, previous: FloatArray,
                        model_previous: FloatArray, ring: FloatArray, ring_head: np.ndarray,
                        ring_fill: np.ndarray, mean: FloatArray, centre: FloatArray,
                        noise_var: float, ratio: float, min_trusted: int,
                        excluded_step: np.ndarray, k: int) -> int:
    """Update each robot's frozen-reading test with this step's readings; exclude the frozen.

    Parameters
    ----------
    readings : ndarray, shape (N·S,)
        This step's raw readings (NaN where missing), ``S = per_robot`` slots per robot;
        the slots of a newly excluded robot are set to NaN.
    per_robot : int
        Slots S per robot.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    active : ndarray of bool, shape (N,)
        Robots still moving and reporting.
    trusted : ndarray of bool, shape (N,)
        Robots whose readings are used; a flagged robot is set False.
    previous : ndarray, shape (N·S,)
        Each slot's last valid reading (NaN: none yet), updated.
    model_previous : ndarray, shape (N,)
        The filter's posterior model at each robot at its last reading (NaN: none).
    ring : ndarray, shape (N, W, 2)
        The last W (Σ d², Σ e) pairs per robot, updated.
    ring_head, ring_fill : ndarray of int64, shape (N,)
        Next slot and number of filled entries of each robot's ring, updated.
    mean : ndarray, shape (6,)
        The filter's prior ``[z, ∇z, H]`` at ``centre`` for this step.
    centre : ndarray, shape (2,)
        Its expansion point, domain units.
    noise_var : float
        The readings' noise variance σ², concentration units².
    ratio : float
        :data:`FROZEN_RATIO`.
    min_trusted : int
        Robots kept in use whatever the test says.
    excluded_step : ndarray of int64, shape (N,)
        Step each robot was excluded (-1: never), written at exclusion.
    k : int
        Step index.

    Returns
    -------
    int
        Robots excluded at this step.
    """
    n = positions.shape[0]
    window = ring.shape[1]
    in_use = 0
    for i in range(n):
        if active[i] and trusted[i]:
            in_use += 1
    newly = 0
    for i in range(n):
        if not (active[i] and trusted[i]):
            continue
        z_now = _model_at(mean, positions[i, 0] - centre[0], positions[i, 1] - centre[1])
        delta = z_now - model_previous[i]
        observed, pairs = 0.0, 0
        for s in range(i * per_robot, (i + 1) * per_robot):
            v = readings[s]
            if np.isnan(v):
                continue
            if not np.isnan(previous[s]):
                observed += (v - previous[s]) ** 2
                pairs += 1
            previous[s] = v
        # With noise, the noise alone bounds a healthy sensor's change from below; the
        # filter's predicted change is only needed (and only trusted) without it: its errors
        # after a burst or an accepted spike would otherwise inflate the expectation.
        expected = 2.0 * noise_var if noise_var > 0.0 else delta * delta
        if pairs > 0 and np.isfinite(expected):
            h = ring_head[i]
            ring[i, h, 0] = observed
            ring[i, h, 1] = pairs * expected
            ring_head[i] = (h + 1) % window
            ring_fill[i] = min(ring_fill[i] + 1, window)
        if ring_fill[i] < window or in_use <= min_trusted:
            continue
        total_obs, total_exp = 0.0, 0.0
        for w in range(window):
            total_obs += ring[i, w, 0]
            total_exp += ring[i, w, 1]
        if total_exp > 0.0 and total_obs < ratio * total_exp:
            trusted[i] = False
            excluded_step[i] = k
            in_use -= 1
            newly += 1
    for i in range(n):
        if not trusted[i]:
            for s in range(i * per_robot, (i + 1) * per_robot):
                readings[s] = np.nan
    return newly


@numba.njit(cache=True)
def remember_model_kernel(mean: FloatArray, centre: FloatArray, positions: FloatArray,
                          readings: FloatArray, per_robot: int,
                          model_previous: FloatArray) -> None:
    """Store the filter's posterior model at each robot that had a valid reading this step.

    Parameters
    ----------
    mean : ndarray, shape (6,)
        The filter's posterior ``[z, ∇z, H]`` at ``centre``.
    centre : ndarray, shape (2,)
        Its expansion point, domain units.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    readings : ndarray, shape (N·S,)
        This step's readings (a robot with none keeps its stored value).
    per_robot : int
        Slots S per robot.
    model_previous : ndarray, shape (N,)
        Updated in place.
    """
    for i in range(positions.shape[0]):
        seen = False
        for s in range(i * per_robot, (i + 1) * per_robot):
            if not np.isnan(readings[s]):
                seen = True
                break
        if seen:
            model_previous[i] = _model_at(mean, positions[i, 0] - centre[0],
                                          positions[i, 1] - centre[1])


class HealthBuffers(NamedTuple):
    """The frozen-sensor test's memory, as compiled code takes it (:class:`SensorHealth`'s arrays).

    Parameters
    ----------
    trusted : ndarray of bool, shape (N,)
        Robots whose readings are used; a flagged robot is set False.
    excluded_step : ndarray of int64, shape (N,)
        Step each robot was excluded at (-1: never).
    previous : ndarray, shape (N·S,)
        Each reading slot's last valid reading (NaN: none yet), concentration units.
    model_previous : ndarray, shape (N,)
        The filter's posterior model at each robot at its last reading (NaN: none),
        concentration units.
    ring : ndarray, shape (N, W, 2)
        The last W (Σ d², Σ e) pairs per robot, concentration units².
    ring_head : ndarray of int64, shape (N,)
        Next slot of each robot's ring.
    ring_fill : ndarray of int64, shape (N,)
        Filled entries of each robot's ring.
    """

    trusted: BoolArray
    excluded_step: np.ndarray
    previous: FloatArray
    model_previous: FloatArray
    ring: FloatArray
    ring_head: np.ndarray
    ring_fill: np.ndarray


@dataclass
class SensorHealth:
    """The team's frozen-sensor test and its memory (one episode's worth).

    Parameters
    ----------
    robots : int
        Team size N.
    per_robot : int
        Reading slots S per robot (1, or the camera patch's).
    noise_std : float
        The readings' noise standard deviation σ, concentration units.
    window : int, optional
        Differences per test, :data:`FROZEN_WINDOW`.
    ratio : float, optional
        :data:`FROZEN_RATIO`.
    min_trusted : int, optional
        :data:`MIN_TRUSTED`.
    """

    robots: int
    per_robot: int
    noise_std: float
    window: int = FROZEN_WINDOW
    ratio: float = FROZEN_RATIO
    min_trusted: int = MIN_TRUSTED
    trusted: BoolArray = field(init=False)
    excluded_step: np.ndarray = field(init=False)
    previous: FloatArray = field(init=False)
    model_previous: FloatArray = field(init=False)
    ring: FloatArray = field(init=False)
    ring_head: np.ndarray = field(init=False)
    ring_fill: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.robots
        self.trusted = np.ones(n, dtype=np.bool_)
        self.excluded_step = np.full(n, -1, dtype=np.int64)
        self.previous = np.full(n * self.per_robot, np.nan)
        self.model_previous = np.full(n, np.nan)
        self.ring = np.zeros((n, self.window, 2))
        self.ring_head = np.zeros(n, dtype=np.int64)
        self.ring_fill = np.zeros(n, dtype=np.int64)

    def kernel_buffers(self) -> HealthBuffers:
        """The memory arrays, for a compiled caller (the arrays themselves, not copies).

        Returns
        -------
        HealthBuffers
            :attr:`trusted` … :attr:`ring_fill`, updated in place by the compiled test.
        """
        return HealthBuffers(self.trusted, self.excluded_step, self.previous,
                             self.model_previous, self.ring, self.ring_head, self.ring_fill)

    def check(self, readings: FloatArray, positions: FloatArray, active: BoolArray,
              prior_mean: FloatArray, centre: FloatArray, step: int) -> int:
        """Run the test on this step's raw readings; blank the excluded robots' readings.

        Parameters
        ----------
        readings : ndarray, shape (N·S,)
            Raw readings (NaN where missing), modified in place.
        positions : ndarray, shape (N, 2)
            Robot positions, domain units.
        active : ndarray of bool, shape (N,)
            Robots still reporting.
        prior_mean : ndarray, shape (6,)
            The filter's prior mean for this step.
        centre : ndarray, shape (2,)
            Its expansion point, domain units.
        step : int
            Step index k.

        Returns
        -------
        int
            Robots excluded at this step.
        """
        return int(frozen_check_kernel(
            readings, self.per_robot, positions, np.asarray(active, np.bool_), self.trusted,
            self.previous, self.model_previous, self.ring, self.ring_head, self.ring_fill,
            np.asarray(prior_mean, np.float64), np.asarray(centre, np.float64),
            self.noise_std**2, self.ratio, self.min_trusted, self.excluded_step, step))

    def remember(self, posterior_mean: FloatArray, centre: FloatArray, positions: FloatArray,
                 readings: FloatArray) -> None:
        """Store the filter's posterior model at the robots that read this step.

        Parameters
        ----------
        posterior_mean : ndarray, shape (6,)
            The filter's mean after this step's update.
        centre : ndarray, shape (2,)
            Its expansion point, domain units.
        positions : ndarray, shape (N, 2)
            Robot positions, domain units.
        readings : ndarray, shape (N·S,)
            This step's readings after :meth:`check`.
        """
        remember_model_kernel(np.asarray(posterior_mean, np.float64),
                              np.asarray(centre, np.float64), positions, readings,
                              self.per_robot, self.model_previous)
