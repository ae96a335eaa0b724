"""The noise model of a reading: Gaussian noise, dropout and the faults of sensors in the field.

Every reading gets ``n_i ~ N(0, noise_std²)`` (paper eq. (4)) and, independently, is missing
(NaN) with probability ``dropout`` or when its robot has stopped reporting.

Faults beyond dropout (:class:`SensorFaults`, drawn from their own generator so that a
seed's noise and dropouts do not change when they are switched on):

- **Outliers** (``outlier_rate`` ρ, ``outlier_scale`` c): each reading independently gets a
  spike ``± c · noise_std`` with probability ρ, the sign + or − with probability ½ each (a
  gross-error contamination model: a 50σ spike is far outside any Gaussian's range). One
  uniform per reading decides both: ``u < ρ/2`` → +, ``ρ/2 <= u < ρ`` → −.
- **Stuck sensor** (``stuck_step`` s > 0): robot :data:`STUCK_ROBOT`'s reading at step s
  (noise and spike included) is its last real one; from step s + 1 on it reports that value
  again (every slot of a camera patch frozen). A dropout still blanks it (the link, not the
  sensor, drops).
- **Bursts** (``burst_dropout`` f, ``burst_length`` L): on a fraction f of the steps, in runs
  of mean length L steps, *every* reading of every robot is missing. A two-state Markov chain:
  a burst ends with probability ``1/L`` per step (geometric runs of mean L) and starts with
  probability ``f / (L (1 − f))``, which makes f its stationary fraction; step 0 draws its
  state from that stationary distribution. One uniform per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["STUCK_CAPTURE", "STUCK_FROZEN", "STUCK_NONE", "STUCK_ROBOT", "FaultState",
           "SensorFaults", "apply_noise_and_faults", "burst_chain", "burst_transition",
           "fault_kernel",
           "noise_and_faults_kernel"]

#: The robot whose sensor ``robots.stuck_step`` freezes (the first: ``robots.failure_step``
#: stops the last one, so the two faults never hit the same robot).
STUCK_ROBOT = 0
#: Relative tolerance of the burst-rate bound (0.9 / (9 · 0.1) is 1.0000000000000002).
_ROUNDING = 1e-9
#: Stuck-sensor phases, as :func:`fault_kernel` takes them: before the step, at the step (the
#: reading is captured), after it (the captured reading is repeated).
STUCK_NONE, STUCK_CAPTURE, STUCK_FROZEN = 0, 1, 2


def apply_noise_and_faults(
    values: FloatArray,
    noise_std: float,
    rng: np.random.Generator,
    active: BoolArray | None,
    dropout: float,
) -> FloatArray:
    """Add Gaussian noise in place and blank missing readings with NaN.

    Parameters
    ----------
    values : ndarray, shape (N,)
        Clean readings, concentration units; modified in place.
    noise_std : float
        Standard deviation of the noise, concentration units (>= 0).
    rng : numpy.random.Generator
        Draws N standard normals, then N uniforms when ``dropout > 0``.
    active : ndarray of bool, shape (N,), or None
        Which robots report (None: all).
    dropout : float
        Probability that a reading is missing, in [0, 1].

    Returns
    -------
    ndarray, shape (N,)
        ``values``: noisy, NaN where missing.
    """
    if noise_std < 0.0 or not 0.0 <= dropout <= 1.0:
        raise ValueError(f"need noise_std >= 0 and 0 <= dropout <= 1, got {noise_std}, {dropout}")
    n = values.shape[0]
    normals = np.empty(n)
    rng.standard_normal(out=normals)
    uniforms = np.empty(n if dropout > 0.0 else 0)
    if dropout > 0.0:
        rng.random(out=uniforms)
    reporting = np.ones(n, dtype=np.bool_) if active is None else np.asarray(active, bool)
    noise_and_faults_kernel(values, noise_std, normals, uniforms, dropout, reporting)
    return values


@numba.njit(cache=True)
def noise_and_faults_kernel(values: FloatArray, noise_std: float, normals: FloatArray,
                            uniforms: FloatArray, dropout: float, active: BoolArray) -> None:
    """Compiled core of the noise and fault model, in place on ``values``.

    Parameters
    ----------
    values : ndarray, shape (N,)
        Noise-free readings; receives ``values + noise_std * normals``, NaN where missing.
    noise_std : float
        Standard deviation of the noise, concentration units.
    normals : ndarray, shape (N,)
        Standard normal draws.
    uniforms : ndarray, shape (N,)
        Uniform draws in [0, 1) deciding dropouts (ignored, may be empty, when
        ``dropout == 0``).
    dropout : float
        Probability that a reading goes missing.
    active : ndarray of bool, shape (N,)
        False for robots that stopped reporting.
    """
    none = np.empty(0)  # no spike draws, no frozen buffer
    fault_kernel(values, 1, noise_std, normals, uniforms, dropout, active, none, 0.0, 0.0, -1,
                 STUCK_NONE, none, False)


@numba.njit(cache=True)
def fault_kernel(values: FloatArray, per_robot: int, noise_std: float, normals: FloatArray,
                 uniforms: FloatArray, dropout: float, active: BoolArray,
                 spike_uniforms: FloatArray, outlier_rate: float, outlier_amplitude: float,
                 stuck_robot: int, stuck_phase: int, frozen: FloatArray, burst: bool) -> None:
    """Compiled core of every fault model (see the module doc), in place on ``values``.

    Parameters
    ----------
    values : ndarray, shape (N·S,)
        Noise-free readings, ``S = per_robot`` consecutive slots per robot (NaN: no node);
        receives the reported readings, NaN where missing.
    per_robot : int
        Slots S per robot (1 for point and footprint sensing).
    noise_std : float
        Standard deviation of the noise, concentration units.
    normals : ndarray, shape (N·S,)
        Standard normal draws.
    uniforms : ndarray, shape (N·S,)
        Dropout draws in [0, 1) (may be empty when ``dropout == 0``).
    dropout : float
        Per-reading probability of a missing reading.
    active : ndarray of bool, shape (N,)
        False for robots that stopped reporting.
    spike_uniforms : ndarray, shape (N·S,)
        Outlier draws in [0, 1) (may be empty when ``outlier_rate == 0``).
    outlier_rate : float
        Per-reading probability ρ of a spike.
    outlier_amplitude : float
        Spike size ``outlier_scale · noise_std``, concentration units.
    stuck_robot : int
        Index of the robot whose sensor sticks (-1: none).
    stuck_phase : int
        ``STUCK_NONE``, ``STUCK_CAPTURE`` (this reading becomes the frozen one) or
        ``STUCK_FROZEN`` (the frozen reading is reported).
    frozen : ndarray, shape (S,)
        The stuck robot's frozen reading per slot (written at capture).
    burst : bool
        A communication burst: every reading is missing.
    """
    for s in range(values.shape[0]):
        i = s // per_robot
        values[s] += noise_std * normals[s]
        if outlier_rate > 0.0 and spike_uniforms[s] < outlier_rate:
            if spike_uniforms[s] < 0.5 * outlier_rate:
                values[s] += outlier_amplitude
            else:
                values[s] -= outlier_amplitude
        if i == stuck_robot and stuck_phase != STUCK_NONE:
            slot = s - i * per_robot
            if stuck_phase == STUCK_CAPTURE:
                frozen[slot] = values[s]
            elif not np.isnan(values[s]):
                values[s] = frozen[slot]
        if (dropout > 0.0 and uniforms[s] < dropout) or not active[i] or burst:
            values[s] = np.nan


@numba.njit(cache=True)
def burst_transition(burst: bool, u: float, enter: float, leave: float) -> bool:
    """One step of the burst chain: the next state given a uniform draw ``u`` in [0, 1).

    Parameters
    ----------
    burst : bool
        Whether the previous step was in a burst.
    u : float
        The step's uniform draw.
    enter : float
        Probability per step that a burst starts.
    leave : float
        Probability per step that a burst ends (1 / mean run length).

    Returns
    -------
    bool
        Whether this step is in a burst.
    """
    if burst:
        return u >= leave
    return u < enter


@dataclass(frozen=True)
class SensorFaults:
    """Outliers, a stuck sensor and communication bursts (see the module doc).

    Parameters
    ----------
    outlier_rate : float
        Per-reading probability ρ of a spike, in [0, 1].
    outlier_scale : float
        Spike size in units of the noise standard deviation.
    stuck_step : int
        Step from which robot :data:`STUCK_ROBOT`'s sensor repeats its reading (0: never).
    burst_dropout : float
        Stationary fraction f of steps in a burst, in [0, 1).
    burst_length : float
        Mean run length L of a burst, steps (>= 1).
    """

    outlier_rate: float = 0.0
    outlier_scale: float = 50.0
    stuck_step: int = 0
    burst_dropout: float = 0.0
    burst_length: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.outlier_rate <= 1.0 or self.outlier_scale < 0.0:
            raise ValueError(f"need 0 <= outlier_rate <= 1 and outlier_scale >= 0, got "
                             f"{self.outlier_rate}, {self.outlier_scale}")
        if not 0.0 <= self.burst_dropout < 1.0 or self.burst_length < 1.0:
            raise ValueError(f"need 0 <= burst_dropout < 1 and burst_length >= 1, got "
                             f"{self.burst_dropout}, {self.burst_length}")
        if self._burst_enter_raw > 1.0 + _ROUNDING:
            raise ValueError(f"burst_dropout = {self.burst_dropout} needs burst_length >= "
                             f"{self.burst_dropout / (1.0 - self.burst_dropout):.6g} (got "
                             f"{self.burst_length:.6g})")

    @property
    def burst_leave(self) -> float:
        """Probability per step that a burst ends, ``1 / L``."""
        return 1.0 / self.burst_length

    @property
    def _burst_enter_raw(self) -> float:
        return self.burst_dropout / (self.burst_length * (1.0 - self.burst_dropout))

    @property
    def burst_enter(self) -> float:
        """Probability per step that a burst starts, ``f / (L (1 − f))`` (at most 1)."""
        return min(self._burst_enter_raw, 1.0)  # 0.9 / (9 · 0.1) is 1.0000000000000002

    def stuck_phase(self, step: int) -> int:
        """``STUCK_NONE``, ``STUCK_CAPTURE`` or ``STUCK_FROZEN`` at ``step``.

        Parameters
        ----------
        step : int
            Step index k.

        Returns
        -------
        int
            The phase code :func:`fault_kernel` takes.
        """
        if self.stuck_step <= 0 or step < self.stuck_step:
            return STUCK_NONE
        return STUCK_CAPTURE if step == self.stuck_step else STUCK_FROZEN


@dataclass
class FaultState:
    """What the faults remember between steps (owned by one episode).

    Parameters
    ----------
    frozen : ndarray, shape (S,)
        The stuck robot's frozen reading per slot.
    burst : bool
        Whether the last step was in a burst.
    """

    frozen: FloatArray
    burst: bool = False


def burst_chain(fraction: float, mean_length: float, uniforms: FloatArray) -> BoolArray:
    """A realisation of the burst chain, one state per uniform draw (for studies and tests).

    Parameters
    ----------
    fraction : float
        Stationary fraction f of steps in a burst, in [0, 1).
    mean_length : float
        Mean run length L, steps.
    uniforms : ndarray, shape (K,)
        One draw in [0, 1) per step; step 0 is in a burst when its draw is below f.

    Returns
    -------
    ndarray of bool, shape (K,)
        True on the steps in a burst.
    """
    faults = SensorFaults(burst_dropout=fraction, burst_length=mean_length)
    out = np.zeros(len(uniforms), dtype=np.bool_)
    state = False
    for k, u in enumerate(np.asarray(uniforms, dtype=np.float64)):
        state = bool(u < fraction) if k == 0 else bool(
            burst_transition(state, float(u), faults.burst_enter, faults.burst_leave))
        out[k] = state
    return out
