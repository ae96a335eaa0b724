"""Cooperative Kalman filter for the field value and gradient at the formation centre.

After Zhang & Leonard (IEEE TAC 2010, the paper's [13]). The filter estimates
``s = [z(r_c), ∂z/∂x, ∂z/∂y]`` at the formation centre ``r_c`` from the robots' readings.

**Hessian choice: carried in the state.** The state is augmented with the Hessian,
``x = [z, z_x, z_y, z_xx, z_xy, z_yy]`` (indices :data:`VALUE` … :data:`H_YY`); the first
three entries are ``s``. Reasons:

- Without the Hessian the value is biased: for the symmetric cross the mean reading is
  ``z + R²/4 ∇²z``, about 0.7 concentration units at a plume peak of the paper scenario,
  fourteen times its sensor noise.
- The Hessian cannot be fitted from one step: four readings, six unknowns, and ``z_xy``
  is invisible on the cross. Zhang & Leonard's least-squares fit over a window of past
  steps therefore reuses past readings and correlates the Hessian error with the very
  readings it corrects, which makes the filter's covariance over-confident. In the state,
  the Hessian is learnt from the motion coupling ``∇z ← ∇z + H Δr`` with every reading
  weighted once and correctly, there is no window to store, and any number of valid
  readings is a valid update.
- The model is then *exact* for a quadratic field under the advection–diffusion PDE, so the
  filter is consistent (NEES within χ² bounds; tested). A 6×6 filter costs a few µs in the
  numba kernels below.

One direction stays unobservable whatever the filter: curvature across the direction of
travel when no pair of robots spans it with three distinct cross-track offsets (the cross
moving diagonally). The filter then keeps the prior's Hessian there and reports the larger
value variance rather than failing.

Measurement (robot ``i`` at ``d_i = r_i − r_c``, footprint variance ``σ_f²`` per axis)::

    p_i = z + ∇zᵀ d_i + ½ d_iᵀ H d_i + ½ σ_f² ∇²z + n_i,     n_i ~ N(0, measurement_std²)

Prediction over ``dt`` while the centre moves by ``Δ`` (wind ``v``, diffusion θ, our sign
convention ∂z/∂t = θ∇²z − v·∇z; the paper's v is minus ours). With ``Δ' = Δ − v dt``::

    z   ← z + ∇zᵀ Δ' + ½ Δ'ᵀ H Δ' + θ dt ∇²z
    ∇z  ← ∇z + H Δ'
    H   ← H

which is exact for a quadratic field; higher-order terms are absorbed by the process noise
``Q = dt · diag(σ_z², σ_g², σ_g², σ_H², σ_H², σ_H²)`` (random walks).

Missing readings (NaN) are skipped; with fewer than ``min_readings`` valid readings the
update returns the state unchanged (predict only).

**Outliers: an innovation gate.** Each reading's innovation ν is tested against its predicted
variance S = hᵀPh + R before it is absorbed: a reading with ν²/S > γ² (γ =
:data:`GATE_SIGMAS` standard deviations) is rejected and counted. Chosen over a robust
(Huber / Student-t) update because (a) the faults to stop are gross errors tens of σ out,
which a gate removes entirely while a Huber update still moves the state by its clipped
influence (k σ per spike, a bias at a 5 % spike rate), (b) the accepted readings keep the
exact Kalman covariance, and (c) the count of rejections is a plain diagnostic. Readings are
gated in sequence, each against the belief updated by the accepted ones before it. A gate can
lock a filter out once its belief is wrong; so the readings are first tested against the
prior alone, and when more than half of a step's valid readings fail there the *belief* is the
suspect, not the readings: that step absorbs them all ungated.

**Model error** (camera patches). A quadratic expansion is exact only near r_c; a reading at
offset d carries the cubic remainder, of size ``T₃ ρ³ / 6`` with ρ = |d_x| + |d_y| and T₃ the
scale of the third derivatives (:data:`CAMERA_MODEL_ERROR`). With ``model_error = T₃ > 0``
the filter adds ``(T₃ ρ³/6)²`` to each reading's variance, so far camera nodes weigh less and
are not mistaken for outliers by the gate. 0 (the default) for the formation's point
readings, as tuned.

The state carries its expansion point ``centre``; an update at another centre (e.g. the
centre of the N − 1 survivors after a robot loss) first re-expands the state there, exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Number of state entries: value, gradient (2), Hessian (3).
STATE_DIM = 6
#: Index of each state entry.
VALUE, GRAD_X, GRAD_Y, H_XX, H_XY, H_YY = range(STATE_DIM)
#: Fewest valid readings for an update; with fewer the step is predict-only.
DEFAULT_MIN_READINGS = 3
#: Innovation gate, in standard deviations of the predicted innovation. A Gaussian innovation
#: lies beyond 10σ with probability 1.5e-23: the nominal false-rejection rate is nil, and what
#: a gate rejects on clean data is model error (the quadratic expansion's remainder). Measured
#: on clean runs: point readings on ``paper`` never exceeded 5σ; footprint readings (h = 2),
#: whose model is only second order, reached 6–7σ (a 5σ gate rejected 12 of 12,040, 6σ 7 of
#: 36,120); near an *emitting* source (``advection`` with emission 0.1, 600 steps, seeds 0–2),
#: whose peak is far sharper than a quadratic, a 7σ gate rejected 43 of 7,212 readings (0.6 %)
#: in runs of consecutive steps and added a false declaration in 2 of 3 runs; 10σ rejected
#: none of either. A spike of 50 × noise_std is ~40 predicted σ out once the filter has
#: converged, so 10σ loses nothing against the faults it is for.
GATE_SIGMAS = 10.0
#: Scale T₃ of the field's third derivatives used as the camera's model error, concentration
#: per length³. Tuned on ``paper`` (camera h = 3, ``proposed``, seeds 0–3; median gradient-angle
#: error, fraction of clean readings rejected, of readings rejected with 5 % spikes):
#: T₃ = 0.03 (the plumes' *largest* third derivative, 10·1.38/8³): 2.92°, 0, 1.6 %;
#: 0.01: 1.74°, 0, 2.7 %; 0.003: 1.18°, 0, 3.7 %; 0.001: 0.91°, 0, 3.7 %; 0: 0.93°, 0.07 %,
#: 3.8 %. The bound is far too cautious (third derivatives vanish at the peaks where the
#: formation dithers, and ``ρ³`` over-counts the diagonal); the smallest value with no clean
#: rejection is kept.
CAMERA_MODEL_ERROR = 0.001


@dataclass(frozen=True)
class CooperativeKF:
    """Hyperparameters of the cooperative Kalman filter.

    Parameters
    ----------
    measurement_std : float
        Standard deviation of one reading's noise, concentration units ([z]).
    process_std_value : float
        Random-walk intensity of unmodelled change of z, [z] / √time.
    process_std_gradient : float
        Random-walk intensity of unmodelled change of each gradient component,
        [z] / (length · √time).
    process_std_hessian : float
        Random-walk intensity of each Hessian entry, [z] / (length² · √time).
    prior_std_value, prior_std_gradient, prior_std_hessian : float
        Prior standard deviations used by :func:`init`, in [z], [z]/length, [z]/length².

    Notes
    -----
    The default process intensities were tuned on the paper scenario (Gaussian plumes of
    width 8 and amplitude 10, centre speed 1, formation radius 3), where the Hessian changes
    by up to ~0.03 per unit of travel; scale them with your field's length scale.
    min_readings : int
        Fewest valid readings for an update.
    footprint_variance : float
        Per-axis variance σ_f² of each sensor's footprint, length² (0 for point sensing;
        ``h²/3`` for a square of half-width h).
    gate_sigmas : float
        Innovation gate γ in predicted standard deviations (``inf``: no gate).
    model_error : float
        Bound T₃ on the third derivatives, [z] / length³; adds ``(T₃ ρ³/6)²`` to a reading's
        variance at offset d, ρ = |d_x| + |d_y| (0: none).
    """

    measurement_std: float
    process_std_value: float = 0.01
    process_std_gradient: float = 0.003
    process_std_hessian: float = 0.02
    prior_std_value: float = 10.0
    prior_std_gradient: float = 1.0
    prior_std_hessian: float = 0.1
    min_readings: int = DEFAULT_MIN_READINGS
    footprint_variance: float = 0.0
    gate_sigmas: float = GATE_SIGMAS
    model_error: float = 0.0

    intensity: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.measurement_std > 0.0:
            raise ValueError(f"measurement_std must be positive, got {self.measurement_std!r}")
        if self.min_readings < 1:
            raise ValueError(f"min_readings must be >= 1, got {self.min_readings!r}")
        if not self.gate_sigmas > 0.0 or self.model_error < 0.0:
            raise ValueError(f"need gate_sigmas > 0 and model_error >= 0, got "
                             f"{self.gate_sigmas!r}, {self.model_error!r}")
        stds = (self.process_std_value, self.process_std_gradient, self.process_std_hessian)
        if min(stds) < 0.0:
            raise ValueError(f"process noise intensities must be >= 0, got {stds}")
        g, h = self.process_std_gradient**2, self.process_std_hessian**2
        q = np.array([self.process_std_value**2, g, g, h, h, h])
        q.flags.writeable = False
        object.__setattr__(self, "intensity", q)

    @property
    def gate2(self) -> float:
        """γ², the gate on ν²/S as the compiled update takes it."""
        return self.gate_sigmas**2

    @property
    def model_var(self) -> float:
        """``(T₃/6)²``: the model-error variance per ρ⁶, as the compiled update takes it."""
        return (self.model_error / 6.0) ** 2


@dataclass(eq=False, slots=True)
class KFState:
    """Gaussian belief about the field's local quadratic expansion.

    Treat it as immutable: :func:`predict` and :func:`update` return new states and never
    modify their input (a plain slotted dataclass, because a frozen one costs ~1.5 µs more
    to build, a tenth of the per-step budget).

    Parameters
    ----------
    mean : ndarray, shape (6,)
        ``[z, z_x, z_y, z_xx, z_xy, z_yy]`` at ``centre``; ``mean[:3]`` is ``s``.
    cov : ndarray, shape (6, 6)
        Its covariance; ``cov[:3, :3]`` is that of ``s``.
    centre : ndarray, shape (2,)
        Expansion point (the formation centre), domain units.
    readings_used : int
        Valid readings absorbed by the last update (0 after a predict or a skipped update).
    nis : float
        Normalised innovation squared of the last update (χ² with ``readings_used`` dof).
    rejected : int
        Readings the innovation gate rejected in the last update.
    rejected_mask : ndarray of bool, shape (N,), optional
        Which readings of the last update the gate rejected (None after a predict).
    """

    mean: FloatArray
    cov: FloatArray
    centre: FloatArray
    readings_used: int = 0
    nis: float = 0.0
    rejected: int = 0
    rejected_mask: NDArray[np.bool_] | None = None

    @property
    def value(self) -> float:
        """Estimated z(r_c), concentration units."""
        return float(self.mean[VALUE])

    @property
    def gradient(self) -> FloatArray:
        """Estimated ∇z(r_c), shape (2,), concentration units per length."""
        return self.mean[GRAD_X : GRAD_Y + 1].copy()

    @property
    def hessian(self) -> FloatArray:
        """Estimated Hessian at r_c, shape (2, 2), concentration units per length²."""
        m = self.mean
        return np.array([[m[H_XX], m[H_XY]], [m[H_XY], m[H_YY]]])

    @property
    def value_std(self) -> float:
        """Posterior standard deviation of z(r_c), concentration units."""
        return float(np.sqrt(self.cov[VALUE, VALUE]))

    @property
    def gradient_cov(self) -> FloatArray:
        """Posterior covariance of ∇z(r_c), shape (2, 2)."""
        return self.cov[GRAD_X : GRAD_Y + 1, GRAD_X : GRAD_Y + 1].copy()


def init(
    params: CooperativeKF,
    centre: FloatArray,
    value: float = 0.0,
    gradient: FloatArray | None = None,
    hessian: FloatArray | None = None,
) -> KFState:
    """Prior belief at the starting centre, with the prior standard deviations of ``params``.

    Parameters
    ----------
    params : CooperativeKF
        Hyperparameters.
    centre : ndarray, shape (2,)
        Initial formation centre, domain units.
    value : float, optional
        Prior mean of z, concentration units.
    gradient : ndarray, shape (2,), optional
        Prior mean of ∇z (zero by default).
    hessian : ndarray, shape (2, 2), optional
        Prior mean of the Hessian (zero by default).

    Returns
    -------
    KFState
        The prior, with diagonal covariance.
    """
    mean = np.zeros(STATE_DIM)
    mean[VALUE] = value
    if gradient is not None:
        mean[GRAD_X : GRAD_Y + 1] = gradient
    if hessian is not None:
        h = np.asarray(hessian, dtype=np.float64)
        mean[H_XX], mean[H_XY], mean[H_YY] = h[0, 0], h[0, 1], h[1, 1]
    std = np.array([params.prior_std_value] + [params.prior_std_gradient] * 2
                   + [params.prior_std_hessian] * 3)
    return KFState(mean, np.diag(std**2), np.array(centre, dtype=np.float64).reshape(2))


@numba.njit(cache=True)
def _copy_state(mean: FloatArray, cov: FloatArray, out_mean: FloatArray,
                out_cov: FloatArray) -> None:
    """Copy a belief into buffers."""
    # Explicit loops: a slice assignment makes numba compile its shape-mismatch error path,
    # which took ~5 s of compilation per kernel that uses it.
    for a in range(STATE_DIM):
        out_mean[a] = mean[a]
        for b in range(STATE_DIM):
            out_cov[a, b] = cov[a, b]


@numba.njit(cache=True)
def _transition(dx: float, dy: float, theta_dt: float, f: FloatArray) -> None:
    """Fill ``f`` with the transition matrix F of the expansion for a shift Δ' = (dx, dy)."""
    f[:, :] = 0.0
    for a in range(STATE_DIM):
        f[a, a] = 1.0
    f[VALUE, GRAD_X], f[VALUE, GRAD_Y] = dx, dy
    f[VALUE, H_XX] = 0.5 * dx * dx + theta_dt
    f[VALUE, H_XY] = dx * dy
    f[VALUE, H_YY] = 0.5 * dy * dy + theta_dt
    f[GRAD_X, H_XX], f[GRAD_X, H_XY] = dx, dy
    f[GRAD_Y, H_XY], f[GRAD_Y, H_YY] = dx, dy


@numba.njit(cache=True)
def _predict_kernel(
    mean: FloatArray, cov: FloatArray, dx: float, dy: float, theta_dt: float, q: FloatArray,
    out_mean: FloatArray, out_cov: FloatArray,
) -> None:
    """``out_mean = F m``, ``out_cov = F P Fᵀ + diag(q)``, with explicit 6×6 loops."""
    f = np.empty((STATE_DIM, STATE_DIM))
    _transition(dx, dy, theta_dt, f)
    fp = np.empty((STATE_DIM, STATE_DIM))
    for a in range(STATE_DIM):
        acc = 0.0
        for b in range(STATE_DIM):
            acc += f[a, b] * mean[b]
            s = 0.0
            for c in range(STATE_DIM):
                s += f[a, c] * cov[c, b]
            fp[a, b] = s
        out_mean[a] = acc
    for a in range(STATE_DIM):
        for b in range(a, STATE_DIM):
            s = 0.0
            for c in range(STATE_DIM):
                s += fp[a, c] * f[b, c]
            out_cov[a, b] = s
            out_cov[b, a] = s
        out_cov[a, a] += q[a]


@numba.njit(cache=True)
def _observation_row(positions: FloatArray, i: int, cx: float, cy: float, fvar: float,
                     r2: float, model_var: float, h: FloatArray) -> float:
    """Fill ``h`` with reading i's observation row; return its noise variance R."""
    dx, dy = positions[i, 0] - cx, positions[i, 1] - cy
    h[VALUE], h[GRAD_X], h[GRAD_Y] = 1.0, dx, dy
    h[H_XX], h[H_XY], h[H_YY] = 0.5 * (dx * dx + fvar), dx * dy, 0.5 * (dy * dy + fvar)
    if model_var > 0.0:
        rho = abs(dx) + abs(dy)
        return r2 + model_var * rho**6
    return r2


@numba.njit(cache=True)
def _prior_failures(m: FloatArray, p: FloatArray, positions: FloatArray, cx: float, cy: float,
                    readings: FloatArray, r2: float, fvar: float, gate2: float,
                    model_var: float, h: FloatArray) -> int:
    """How many valid readings fail the gate against the prior alone."""
    fails = 0
    ph = np.empty(STATE_DIM)
    for i in range(readings.shape[0]):
        if np.isnan(readings[i]):
            continue
        s, innov = _innovation(m, p, positions, i, cx, cy, readings[i], r2, fvar, model_var,
                               h, ph)
        if innov * innov > gate2 * s:
            fails += 1
    return fails


@numba.njit(cache=True)
def _innovation(m: FloatArray, p: FloatArray, positions: FloatArray, i: int, cx: float,
                cy: float, reading: float, r2: float, fvar: float, model_var: float,
                h: FloatArray, ph: FloatArray) -> tuple[float, float]:
    """Reading ``i``'s innovation variance S = hᵀPh + R and innovation z − hᵀm.

    ``h`` receives the observation row and ``ph`` the product P h.
    """
    s = _observation_row(positions, i, cx, cy, fvar, r2, model_var, h)
    innov = reading
    for a in range(STATE_DIM):
        acc = 0.0
        for b in range(STATE_DIM):
            acc += p[a, b] * h[b]
        ph[a] = acc
        s += h[a] * acc
        innov -= h[a] * m[a]
    return s, innov


@numba.njit(cache=True)
def _update_kernel(
    mean: FloatArray, cov: FloatArray, positions: FloatArray, cx: float, cy: float,
    readings: FloatArray, r2: float, fvar: float, min_readings: int, gate2: float,
    model_var: float, m: FloatArray, p: FloatArray,
) -> tuple[int, float, int]:
    """Sequential gated scalar updates into ``(m, p)``; returns (used, NIS, rejected).

    A rejected reading is set to NaN in ``readings`` (it is then missing for everyone after
    the filter: the fill, the mapper, the visited map).
    """
    _copy_state(mean, cov, m, p)
    valid = 0
    for i in range(readings.shape[0]):
        if not np.isnan(readings[i]):
            valid += 1
    if valid < min_readings:
        return 0, 0.0, 0
    h = np.empty(STATE_DIM)
    ph = np.empty(STATE_DIM)
    gated = gate2 < np.inf
    if gated:  # most readings out against the prior: the belief is off, not the readings
        gated = 2 * _prior_failures(m, p, positions, cx, cy, readings, r2, fvar, gate2,
                                    model_var, h) <= valid
    nis = 0.0
    rejected = 0
    for i in range(readings.shape[0]):
        if np.isnan(readings[i]):
            continue
        s, innov = _innovation(m, p, positions, i, cx, cy, readings[i], r2, fvar, model_var,
                               h, ph)
        if gated and innov * innov > gate2 * s:
            rejected += 1
            readings[i] = np.nan
            continue
        nis += innov * innov / s
        for a in range(STATE_DIM):
            m[a] += ph[a] * innov / s
            for b in range(a, STATE_DIM):
                p[a, b] -= ph[a] * ph[b] / s
                p[b, a] = p[a, b]
    return valid - rejected, nis, rejected


@numba.njit(cache=True)
def predict_in_place(mean: FloatArray, cov: FloatArray, centre: FloatArray, move_x: float,
                     move_y: float, shift_x: float, shift_y: float, theta_dt: float,
                     q: FloatArray, scratch_mean: FloatArray, scratch_cov: FloatArray) -> None:
    """Compiled :func:`predict` on buffers: ``(mean, cov, centre)`` are updated in place.

    Parameters
    ----------
    mean : ndarray, shape (6,)
        State mean, overwritten.
    cov : ndarray, shape (6, 6)
        State covariance, overwritten.
    centre : ndarray, shape (2,)
        Expansion point, domain units; moved by ``(move_x, move_y)``.
    move_x, move_y : float
        Centre displacement Δ, domain units.
    shift_x, shift_y : float
        Δ' = Δ − v dt, the expansion shift relative to the drifting field, domain units.
    theta_dt : float
        θ dt, length².
    q : ndarray, shape (6,)
        Process noise added to the diagonal (intensity × dt).
    scratch_mean, scratch_cov : ndarray, shapes (6,) and (6, 6)
        Work buffers.
    """
    _predict_kernel(mean, cov, shift_x, shift_y, theta_dt, q, scratch_mean, scratch_cov)
    _copy_state(scratch_mean, scratch_cov, mean, cov)
    centre[0] += move_x
    centre[1] += move_y


@numba.njit(cache=True)
def update_in_place(mean: FloatArray, cov: FloatArray, centre: FloatArray, cx: float,
                    cy: float, positions: FloatArray, readings: FloatArray, r2: float,
                    fvar: float, min_readings: int, gate2: float, model_var: float,
                    scratch_mean: FloatArray,
                    scratch_cov: FloatArray) -> tuple[int, float, int]:
    """Compiled :func:`update` on buffers: ``(mean, cov, centre)`` are updated in place.

    Parameters
    ----------
    mean : ndarray, shape (6,)
        State mean, overwritten.
    cov : ndarray, shape (6, 6)
        State covariance, overwritten.
    centre : ndarray, shape (2,)
        Expansion point; set to ``(cx, cy)`` (re-expanding the state there first if it
        differs).
    cx, cy : float
        Formation centre r_c, domain units.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    readings : ndarray, shape (N,)
        Their readings, NaN where missing; a reading the gate rejects is set to NaN.
    r2 : float
        Measurement variance.
    fvar : float
        Footprint variance σ_f², length².
    min_readings : int
        Fewest valid readings for an update.
    gate2 : float
        Square of the innovation gate γ (``inf``: no gate).
    model_var : float
        Model-error variance per ρ⁶, ``(T₃/6)²`` (0: none).
    scratch_mean, scratch_cov : ndarray, shapes (6,) and (6, 6)
        Work buffers.

    Returns
    -------
    used : int
        Valid readings absorbed (0: predict-only step).
    nis : float
        Normalised innovation squared of the absorbed readings.
    rejected : int
        Readings the gate rejected.
    """
    if cx != centre[0] or cy != centre[1]:
        _predict_kernel(mean, cov, cx - centre[0], cy - centre[1], 0.0, np.zeros(STATE_DIM),
                        scratch_mean, scratch_cov)
        _copy_state(scratch_mean, scratch_cov, mean, cov)
        centre[0], centre[1] = cx, cy
    return _update_kernel(mean, cov, positions, cx, cy, readings, r2, fvar, min_readings,
                          gate2, model_var, mean, cov)


def predict(
    state: KFState,
    params: CooperativeKF,
    centre_displacement: FloatArray,
    dt: float,
    diffusion: float,
    advection: FloatArray,
) -> KFState:
    """Propagate the belief over one step while the centre moves and the field evolves.

    Parameters
    ----------
    state : KFState
        Belief at time k about the expansion at ``state.centre``.
    params : CooperativeKF
        Hyperparameters.
    centre_displacement : ndarray, shape (2,)
        Centre motion ``r_c^{k+1} − r_c^k``, domain units.
    dt : float
        Time step, time units.
    diffusion : float
        Diffusion coefficient θ, length² per time.
    advection : ndarray, shape (2,)
        Wind velocity v, length per time (∂z/∂t = θ∇²z − v·∇z).

    Returns
    -------
    KFState
        Belief at time k+1 about the expansion at the new centre.
    """
    dx = float(centre_displacement[0]) - float(advection[0]) * dt
    dy = float(centre_displacement[1]) - float(advection[1]) * dt
    m, p = np.empty(STATE_DIM), np.empty((STATE_DIM, STATE_DIM))
    _predict_kernel(state.mean, state.cov, dx, dy, diffusion * dt, params.intensity * dt, m, p)
    return KFState(m, p, state.centre + centre_displacement)


def recentre(state: KFState, centre: FloatArray) -> KFState:
    """Re-expand the belief about another point at the same time (exact, no process noise).

    Parameters
    ----------
    state : KFState
        Current belief.
    centre : ndarray, shape (2,)
        New expansion point, domain units.

    Returns
    -------
    KFState
        The same field belief expanded at ``centre``.
    """
    c = np.asarray(centre, dtype=np.float64).reshape(2)
    shift = c - state.centre
    m, p = np.empty(STATE_DIM), np.empty((STATE_DIM, STATE_DIM))
    _predict_kernel(state.mean, state.cov, shift[0], shift[1], 0.0, np.zeros(STATE_DIM), m, p)
    return KFState(m, p, c, state.readings_used, state.nis)


def update(
    state: KFState,
    params: CooperativeKF,
    centre: FloatArray,
    positions: FloatArray,
    readings: FloatArray,
) -> KFState:
    """Absorb one step's readings.

    Parameters
    ----------
    state : KFState
        Predicted belief.
    params : CooperativeKF
        Hyperparameters.
    centre : ndarray, shape (2,)
        Formation centre ``r_c`` (mean of the reporting robots' positions), domain units.
        If it differs from ``state.centre`` the state is first re-expanded there.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    readings : ndarray, shape (N,)
        Their readings, concentration units; NaN entries are skipped.

    Returns
    -------
    KFState
        Posterior belief at ``centre``; when fewer than ``params.min_readings`` readings
        are valid it is the prior re-expanded at ``centre`` (``readings_used == 0``).
        ``rejected`` counts the readings the innovation gate turned away and
        ``rejected_mask`` (shape (N,)) flags them.
    """
    c = np.asarray(centre, dtype=np.float64).reshape(2)
    pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    given = np.ascontiguousarray(readings, dtype=np.float64).reshape(-1)
    z = given.copy()  # the gate blanks what it rejects; the caller's array is left alone
    m, p, at = state.mean.copy(), state.cov.copy(), state.centre.copy()
    used, nis, rejected = update_in_place(
        m, p, at, float(c[0]), float(c[1]), pos, z, params.measurement_std**2,
        params.footprint_variance, params.min_readings, params.gate2, params.model_var,
        np.empty(STATE_DIM), np.empty((STATE_DIM, STATE_DIM)))
    return KFState(m, p, at, int(used), float(nis), int(rejected),
                   np.isnan(z) & ~np.isnan(given))
