"""The fit of the ``plume`` mapper: reading history, Levenberg–Marquardt, BIC, covariance.

All readings so far live in a :class:`History` (preallocated, grown by doubling); the fit
reads only its *window*, the last ``fit_window`` readings, and what the readings before it
said is the model's :class:`~.prior.Prior` (folded in as they leave the window, see
:func:`marginalise`), so that a step costs the same at step 10 and step 10 000. A
:class:`Model` is the structure (source rows and kinds) plus θ and v and that prior;
:func:`lm_fit` runs a few damped Gauss–Newton (Levenberg–Marquardt) iterations of it on the
window with the analytic Jacobian of
:func:`~fieldseek.estimation.plume.model.predict_kernel` plus the prior's quadratic,
warm-started from the current parameters and damping. A row of the history may stand for
several readings (a camera's block of nodes, :mod:`fieldseek.estimation.bulk`): its weight
multiplies its squared residual. The criterion of the structural search is the BIC
``χ² + n_free ln N``, N every reading so far.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fieldseek.estimation.plume.model import (
    GLOBAL_COLUMNS,
    KIND_EMITTER,
    PARAMS_PER_SOURCE,
    predict_kernel,
)
from fieldseek.estimation.plume.prior import Prior
from fieldseek.estimation.plume.solve import SingularError, solve_small
from fieldseek.field.grid import FloatArray

__all__ = ["OFFSET_ROWS", "WEIGHT_ROW", "Bounds", "FitResult", "History", "Model",
           "image_config", "lm_fit", "marginalise", "prior_of", "wind_tests"]

#: Damping bounds of Levenberg–Marquardt: below the floor it is Gauss–Newton, above the
#: ceiling a step is hopeless and the iteration stops.
LM_DAMPING_MIN, LM_DAMPING_MAX = 1e-6, 1e6
#: Damping after a failed step grows by this factor, after a good step shrinks by its third.
LM_DAMPING_GROWTH = 4.0
#: Largest change of log θ and of each wind component (domain units per unit time) in one
#: iteration: early on, with few readings, a Gauss–Newton step can throw them to their bounds.
MAX_LOG_THETA_STEP, MAX_WIND_STEP = 0.1, 0.01
#: |log θ| beyond which a trial step is cut before exponentiation (then clipped by Bounds).
LOG_THETA_LIMIT = 50.0
#: Regularisation added to the normal matrix's diagonal (relative to its largest entry) so
#: that an unobserved parameter gives a solvable system.
NORMAL_RIDGE = 1e-10
#: Wall treatments of the free-space model: images on neither axis, on x, on y, on both
#: (index ``image_x + 2 image_y``). A reading keeps the map's offset from each of them, so
#: that the fit may switch an axis's images on or off (a wind component held at zero or
#: freed) without double-counting the walls.
OFFSET_ROWS = 4
#: Row of :attr:`History.data` holding the weight (readings a row stands for).
WEIGHT_ROW = 4
#: Rows of :attr:`History.data` before the offsets: x, y, t, value, weight.
_FIRST_OFFSET = 5


def image_config(geom: FloatArray) -> int:
    """The wall treatment of a geometry vector, an index into the offset rows.

    Parameters
    ----------
    geom : ndarray, shape (10,)
        The kernels' geometry (image signs at 3 and 4; see ``predict_kernel``).

    Returns
    -------
    int
        ``image_x + 2 image_y`` in ``range(OFFSET_ROWS)``.
    """
    return int(geom[3] != 0.0) + 2 * int(geom[4] != 0.0)


@dataclass
class History:
    """The readings of the fit's window, in preallocated columns grown by doubling.

    Rows leave the window (``start`` moves) as the fit folds them into its prior; they are
    dropped when they fill half the buffer (:meth:`compact`), so the buffer stays about
    twice the window.

    Attributes
    ----------
    data : ndarray, shape (5 + OFFSET_ROWS, capacity)
        Rows x, y (domain units), t (time units), value, weight (readings the row stands
        for) and the offsets (concentration units): offset ``c`` is what the map's walls
        add, at the reading, to the model with the wall treatment ``c`` (see
        :func:`image_config`).
    n : int
        Readings held.
    start : int
        First row of the fit's window (the rows before it are in the model's prior).
    """

    data: FloatArray
    n: int = 0
    start: int = 0

    @classmethod
    def allocate(cls, capacity: int) -> History:
        """An empty history.

        Parameters
        ----------
        capacity : int
            Initial capacity, readings.

        Returns
        -------
        History
            With ``n == 0``.
        """
        return cls(np.zeros((_FIRST_OFFSET + OFFSET_ROWS, max(int(capacity), 1))))

    def append(self, xy: FloatArray, t: float, values: FloatArray, offsets: FloatArray,
               weights: FloatArray | None = None) -> None:
        """Append readings (already stripped of NaN).

        Parameters
        ----------
        xy : ndarray, shape (M, 2)
            Positions, domain units.
        t : float
            Their time, time units.
        values : ndarray, shape (M,)
            Readings, concentration units.
        offsets : ndarray, shape (OFFSET_ROWS, M) or (M,)
            Wall offsets per wall treatment (one row: the same for all), concentration
            units.
        weights : ndarray, shape (M,), optional
            Readings each row stands for (default 1: one reading each).
        """
        m = values.shape[0]
        if self.n + m > self.data.shape[1]:
            grown = np.zeros((self.data.shape[0], max(2 * self.data.shape[1], self.n + m)))
            grown[:, : self.n] = self.data[:, : self.n]
            self.data = grown
        sl = slice(self.n, self.n + m)
        self.data[0, sl] = xy[:, 0]
        self.data[1, sl] = xy[:, 1]
        self.data[2, sl] = t
        self.data[3, sl] = values
        self.data[WEIGHT_ROW, sl] = 1.0 if weights is None else weights
        self.data[_FIRST_OFFSET:, sl] = offsets
        self.n += m

    @property
    def size(self) -> int:
        """Rows in the fit's window, ``n − start``."""
        return self.n - self.start

    def compact(self) -> None:
        """Move the window to the front once the rows before it fill half the buffer.

        The rows before the window are the prior's (their footprint is kept elsewhere):
        dropping them bounds the memory; the copy is amortised over the half buffer it
        frees.
        """
        if self.start and 2 * self.start >= self.data.shape[1]:
            size = self.size
            self.data[:, :size] = self.data[:, self.start: self.n]
            self.n, self.start = size, 0

    def column(self, row: int) -> FloatArray:
        """Row ``row`` of every held reading (a view), shape (n,)."""
        return self.data[row, : self.n]

    def window(self, row: int) -> FloatArray:
        """Row ``row`` of the readings in the fit's window (a view), shape (n − start,)."""
        return self.data[row, self.start: self.n]

    def offsets(self, geom: FloatArray) -> FloatArray:
        """The window's offsets for the wall treatment of ``geom`` (a view), shape (n − start,).

        Parameters
        ----------
        geom : ndarray, shape (10,)
            The kernels' geometry vector.

        Returns
        -------
        ndarray, shape (n − start,)
            Concentration units.
        """
        return self.window(_FIRST_OFFSET + image_config(geom))


@dataclass
class Model:
    """A model structure with its parameters.

    Attributes
    ----------
    src : ndarray, shape (S, 5)
        Source rows ``[p_x, p_y, log w, A, R]``.
    kinds : ndarray of int64, shape (S,)
        Source kinds.
    theta : float
        θ, domain units² per unit time.
    v : ndarray, shape (2,)
        Wind, domain units per unit time.
    damping : float
        The Levenberg–Marquardt damping to start the next iterations from.
    wind_free : ndarray of bool, shape (2,)
        The wind components fitted when the wind is identified; a component that is not is
        held at exactly zero (the structural search's "calm" hypothesis for that axis, under
        which the walls on it are images).
    """

    src: FloatArray
    kinds: np.ndarray
    theta: float
    v: FloatArray
    damping: float = 1e-3
    wind_free: np.ndarray = field(default_factory=lambda: np.ones(2, dtype=bool))
    prior: Prior | None = None

    def copy(self) -> Model:
        """A deep copy.

        Returns
        -------
        Model
            Owning its arrays.
        """
        return Model(self.src.copy(), self.kinds.copy(), self.theta, self.v.copy(),
                     self.damping, self.wind_free.copy(),
                     None if self.prior is None else self.prior.copy())

    def append_source(self, row: FloatArray, kind: int) -> None:
        """Append a source (the prior knows nothing of it), in place.

        Parameters
        ----------
        row : ndarray, shape (5,)
            Its parameters ``[p_x, p_y, log w, A, R]``.
        kind : int
            Its kind.
        """
        self.src = np.vstack([self.src, np.asarray(row, dtype=np.float64)[None, :]])
        self.kinds = np.append(self.kinds, np.int64(kind))
        if self.prior is not None:
            self.prior.add_source(np.asarray(row, dtype=np.float64))

    def remove_source(self, s: int) -> None:
        """Remove source ``s`` (the prior conditioned on its absence), in place.

        Parameters
        ----------
        s : int
            Its index.
        """
        if self.prior is not None:
            self.prior.drop_source(s, self.src[s])
        keep = np.arange(self.count) != s
        self.src, self.kinds = self.src[keep], self.kinds[keep]

    @property
    def count(self) -> int:
        """Number of sources S."""
        return int(self.src.shape[0])

    def glob(self) -> FloatArray:
        """``[θ, v_x, v_y]`` as the kernel takes it, shape (3,)."""
        return np.array([self.theta, self.v[0], self.v[1]])

    def free_columns(self, identify: tuple[str, ...]) -> np.ndarray:
        """Jacobian columns that are fitted.

        Parameters
        ----------
        identify : tuple of str
            The identified global parameters (``"diffusion"``, ``"advection"``).

        Returns
        -------
        ndarray of int64, shape (P,)
            Positions, log-width and A of every source, R of emitters, then log θ and the
            free components of v.
        """
        cols: list[int] = []
        for s in range(self.count):
            base = PARAMS_PER_SOURCE * s
            cols.extend(base + c for c in range(4))
            if self.kinds[s] == KIND_EMITTER:
                cols.append(base + 4)
        g = PARAMS_PER_SOURCE * self.count
        if "diffusion" in identify:
            cols.append(g)
        if "advection" in identify:
            cols.extend(g + 1 + a for a in range(2) if self.wind_free[a])
        return np.array(cols, dtype=np.int64)

    def vector(self) -> FloatArray:
        """All parameters as the Jacobian orders them, shape (5 S + 3,)."""
        return np.concatenate([self.src.ravel(), [math.log(self.theta), *self.v]])

    def set_vector(self, vec: FloatArray) -> None:
        """Set the parameters from a vector ordered as :meth:`vector`."""
        n = PARAMS_PER_SOURCE * self.count
        self.src[:] = vec[:n].reshape(self.count, PARAMS_PER_SOURCE)
        # (A wild step is clipped by Bounds afterwards; exp must not overflow first.)
        self.theta = math.exp(min(max(float(vec[n]), -LOG_THETA_LIMIT), LOG_THETA_LIMIT))
        self.v[:] = vec[n + 1 : n + 3]


@dataclass(frozen=True)
class Bounds:
    """Box constraints of the fit (parameters are clipped onto it after each step).

    Attributes
    ----------
    lo, hi : ndarray, shape (2,)
        Corners of the box the source positions stay in, domain units.
    log_width : tuple of float
        Bounds of log w (w in domain units).
    log_theta : tuple of float
        Bounds of log θ.
    max_wind : float
        Bound of |v_x| and |v_y|, domain units per unit time.
    """

    lo: FloatArray
    hi: FloatArray
    log_width: tuple[float, float]
    log_theta: tuple[float, float]
    max_wind: float

    def clip(self, model: Model) -> None:
        """Clip ``model``'s parameters onto the box, in place."""
        s = model.src
        np.clip(s[:, 0], self.lo[0], self.hi[0], out=s[:, 0])
        np.clip(s[:, 1], self.lo[1], self.hi[1], out=s[:, 1])
        np.clip(s[:, 2], self.log_width[0], self.log_width[1], out=s[:, 2])
        np.maximum(s[:, 3:5], 0.0, out=s[:, 3:5])
        model.theta = float(np.clip(model.theta, math.exp(self.log_theta[0]),
                                    math.exp(self.log_theta[1])))
        np.clip(model.v, -self.max_wind, self.max_wind, out=model.v)


@dataclass
class FitResult:
    """What :func:`lm_fit` leaves behind for the gate, the uncertainty and the search.

    Attributes
    ----------
    chi2 : float
        Σ ((value − offset − prediction) / σ)² at the final parameters.
    n : int
        Readings fitted.
    free : ndarray of int64, shape (P,)
        The fitted columns.
    normal : ndarray, shape (P, P)
        JᵀJ / σ² at the last linearisation (the inverse parameter covariance).
    residuals : ndarray, shape (n,)
        Value − offset − prediction at the final parameters, concentration units.
    wind_test : ndarray, shape (2,)
        Per wind component, the linearised χ² change of toggling it (NaN when the wind
        is not identified): for a fitted component the Wald statistic ``v_a² / var(v_a)``
        (the χ² cost of holding it at zero), for a held one Rao's score statistic (the χ²
        gain of freeing it, the other parameters profiled). See :func:`wind_tests`.
    wind_std : ndarray, shape (2,)
        Standard deviation of each fitted wind component (NaN where held or not
        identified), domain units per unit time.
    weights : ndarray, shape (n_window,)
        Readings each residual's row stands for.
    """

    chi2: float
    n: int
    free: np.ndarray
    normal: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    residuals: FloatArray = field(default_factory=lambda: np.zeros(0))
    wind_test: FloatArray = field(default_factory=lambda: np.full(2, np.nan))
    wind_std: FloatArray = field(default_factory=lambda: np.full(2, np.nan))
    weights: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def bic(self) -> float:
        """The Bayesian information criterion ``χ² + P ln N``."""
        return self.chi2 + self.free.size * math.log(max(self.n, 2))


@dataclass
class _Scratch:
    out: FloatArray
    jac: FloatArray


def _predict(model: Model, hist: History, geom: FloatArray, quad: tuple[FloatArray, FloatArray],
             scratch: _Scratch, want_jac: bool) -> tuple[FloatArray, FloatArray]:
    n, cols = hist.size, PARAMS_PER_SOURCE * model.count + GLOBAL_COLUMNS
    if scratch.out.shape[0] < n:
        scratch.out = np.empty(max(n, scratch.out.shape[0] * 2, 1))
    out = scratch.out[:n]
    if want_jac and scratch.jac.shape != (n, cols):
        scratch.jac = np.empty((n, cols))
    jac = scratch.jac if want_jac else np.empty((0, 0))
    predict_kernel(model.src, model.kinds, model.glob(), hist.window(0), hist.window(1),
                   hist.window(2), geom, quad[0], quad[1], out, jac, want_jac)
    return out, jac


def prior_of(model: Model) -> Prior:
    """The model's prior, or an empty one of its size (nothing marginalised yet).

    Parameters
    ----------
    model : Model
        The model.

    Returns
    -------
    Prior
        Of size ``5 S + 3``.
    """
    size = PARAMS_PER_SOURCE * model.count + GLOBAL_COLUMNS
    if model.prior is None or model.prior.size != size:
        return Prior.empty(size)
    return model.prior


def marginalise(model: Model, hist: History, window: int, geom: FloatArray,
                quad: tuple[FloatArray, FloatArray]) -> int:
    """Fold the readings beyond the last ``window`` into the model's prior, in place.

    The leaving rows are linearised at the current parameters (:meth:`.Prior.fold`) and
    the window's start moves past them; the cost is that of the leaving rows only.

    Parameters
    ----------
    model : Model
        Its prior grows (it is created when first needed).
    hist : History
        Its ``start`` moves.
    window : int
        Rows the fit keeps.
    geom : ndarray, shape (10,)
        Grid and wall geometry of the kernels now.
    quad : tuple of ndarray
        Quadrature nodes and weights on [0, 1].

    Returns
    -------
    int
        Rows folded in.
    """
    leaving = hist.size - window
    if leaving <= 0:
        return 0
    prior = prior_of(model)
    sl = slice(hist.start, hist.start + leaving)
    cols = PARAMS_PER_SOURCE * model.count + GLOBAL_COLUMNS
    pred, jac = np.empty(leaving), np.empty((leaving, cols))
    d = hist.data
    predict_kernel(model.src, model.kinds, model.glob(), d[0, sl], d[1, sl], d[2, sl], geom,
                   quad[0], quad[1], pred, jac, True)
    resid = d[3, sl] - d[_FIRST_OFFSET + image_config(geom), sl] - pred
    # The vector's θ entry is log θ: its Jacobian column is already ∂/∂ log θ.
    prior.fold(model.vector(), jac, resid, d[WEIGHT_ROW, sl])
    model.prior = prior
    hist.start += leaving
    hist.compact()
    return leaving


def lm_fit(model: Model, hist: History, noise_std: float, identify: tuple[str, ...],
           bounds: Bounds, geom: FloatArray, quad: tuple[FloatArray, FloatArray],
           iterations: int, free: np.ndarray | None = None) -> FitResult:
    """Run a few Levenberg–Marquardt iterations on the window and the prior; ``model`` is updated.

    Parameters
    ----------
    model : Model
        Start (and, on return, result) of the fit; its damping is carried over, its prior
        is part of the criterion.
    hist : History
        The readings (the window ``start:n`` is fitted).
    noise_std : float
        Reading noise σ, concentration units.
    identify : tuple of str
        Identified global parameters.
    bounds : Bounds
        Box constraints.
    geom : ndarray, shape (10,)
        Grid and wall geometry (see :func:`predict_kernel`).
    quad : tuple of ndarray
        Quadrature nodes and weights on [0, 1].
    iterations : int
        Number of steps tried (accepted or not); each costs one evaluation with the
        Jacobian (after an accepted step) and one without.
    free : ndarray of int64, optional
        Columns to fit (default: :meth:`Model.free_columns`).

    Returns
    -------
    FitResult
        χ² (window and prior), the normal matrix and the free columns at the final
        parameters; ``n`` counts every reading (the window's and the prior's), the
        residuals are the window's.
    """
    free = model.free_columns(identify) if free is None else free
    inv = 1.0 / noise_std
    inv2 = inv * inv
    prior = prior_of(model)
    scratch = _Scratch(np.empty(0), np.empty((0, 0)))
    target = hist.window(3) - hist.offsets(geom)
    whiten = np.sqrt(hist.window(WEIGHT_ROW)) * inv
    count = float(hist.window(WEIGHT_ROW).sum()) + prior.count
    normal = np.zeros((free.size, free.size))
    resid = np.zeros(hist.size)
    chi2 = math.nan
    lin_resid = resid
    fresh = True  # the Jacobian must be (re)computed at the current parameters
    gcol = PARAMS_PER_SOURCE * model.count
    cap = np.where(free == gcol, MAX_LOG_THETA_STEP, MAX_WIND_STEP)
    prior_ff = prior.info[np.ix_(free, free)] * inv2
    for _ in range(max(iterations, 1)):
        if fresh:
            pred, jac = _predict(model, hist, geom, quad, scratch, True)
            resid = (target - pred) * whiten
            vec = model.vector()
            chi2 = float(resid @ resid) + prior.value(vec) * inv2
            if count == 0 or free.size == 0:
                break
            jf = jac[:, free] * whiten[:, None]
            normal = jf.T @ jf + prior_ff
            grad = jf.T @ resid + prior.descent(vec)[free] * inv2
            lin_resid, fresh = resid, False
        diag = np.diag(normal)
        ridge = NORMAL_RIDGE * max(float(diag.max()), 1.0)
        try:
            step = solve_small(normal + np.diag(model.damping * diag + ridge), grad)
        except SingularError:
            break
        # A trust region on θ and v: one iteration moves log θ and v by at most these.
        glob = free >= PARAMS_PER_SOURCE * model.count
        np.clip(step, -np.where(glob, cap, np.inf), np.where(glob, cap, np.inf), out=step)
        trial = model.copy()
        vec = trial.vector()
        vec[free] += step
        trial.set_vector(vec)
        bounds.clip(trial)
        tpred, _ = _predict(trial, hist, geom, quad, scratch, False)
        tres = (target - tpred) * whiten
        tchi2 = float(tres @ tres) + prior.value(trial.vector()) * inv2
        if tchi2 < chi2:
            model.src[:], model.theta, model.v[:] = trial.src, trial.theta, trial.v
            model.damping = max(model.damping / (LM_DAMPING_GROWTH - 1.0), LM_DAMPING_MIN)
            chi2, resid, fresh = tchi2, tres, True
        else:
            model.damping = min(model.damping * LM_DAMPING_GROWTH, LM_DAMPING_MAX)
            if model.damping >= LM_DAMPING_MAX:
                break
    tests, std = np.full(2, np.nan), np.full(2, np.nan)
    if "advection" in identify and count and free.size and scratch.jac.shape[0] == hist.size:
        tests, std = wind_tests(model, free, scratch.jac * whiten[:, None], lin_resid, normal,
                                prior, inv2)
    # Residuals of the window, unwhitened (a row's own, not times its weight's root).
    return FitResult(chi2, int(round(count)), free, normal, resid / np.maximum(whiten, 1e-300),
                     tests, std, hist.window(WEIGHT_ROW).copy())


def wind_tests(model: Model, free: np.ndarray, jac: FloatArray, resid: FloatArray,
               normal: FloatArray, prior: Prior | None = None,
               inv2: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Linearised χ² change of toggling each wind component (fitted ↔ held at zero).

    Parameters
    ----------
    model : Model
        The fitted model (its v and ``wind_free``).
    free : ndarray of int64, shape (P,)
        The fitted columns.
    jac : ndarray, shape (n, 5 S + 3)
        The whitened Jacobian (divided by σ) at the last linearisation, every column.
    resid : ndarray, shape (n,)
        Whitened residuals at that linearisation.
    normal : ndarray, shape (P, P)
        ``J_fᵀ J_f`` of the fitted columns there (the prior's information included).
    prior : Prior, optional
        The marginalised readings (their information and gradient join the score test).
    inv2 : float
        ``1 / σ²``, the prior's whitening.

    Returns
    -------
    stats : ndarray, shape (2,)
        For a fitted component the Wald statistic ``v_a² / [normal⁻¹]_aa``, the χ² a fit
        holding it at zero loses; for a held one the score statistic
        ``(j_aᵀ r)² / (j_aᵀ j_a − cᵀ normal⁻¹ c)``, ``c = J_fᵀ j_a``, the χ² freeing it gains
        (both to first order; dimensionless).
    std : ndarray, shape (2,)
        ``√[normal⁻¹]_aa`` of a fitted component, NaN for a held one; domain units per unit
        time.
    """
    out, std = np.zeros(2), np.full(2, np.nan)
    gcol = PARAMS_PER_SOURCE * model.count
    ridge = np.diag(np.full(free.size, NORMAL_RIDGE * max(float(np.diag(normal).max()), 1.0)))
    descent = None if prior is None else prior.descent(model.vector()) * inv2
    for a in range(2):
        col = gcol + 1 + a
        at = np.flatnonzero(free == col)
        try:
            if at.size:
                unit = np.zeros(free.size)
                unit[at[0]] = 1.0
                var = float(solve_small(normal + ridge, unit)[at[0]])
                out[a] = model.v[a] ** 2 / var if var > 0.0 else 0.0
                std[a] = math.sqrt(max(var, 0.0))
            else:
                j = jac[:, col]
                c = jac[:, free].T @ j
                jj, score = float(j @ j), float(j @ resid)
                if prior is not None and descent is not None:
                    c = c + prior.info[free, col] * inv2
                    jj += float(prior.info[col, col]) * inv2
                    score += float(descent[col])
                info = jj - float(c @ solve_small(normal + ridge, c))
                out[a] = score ** 2 / info if info > 0.0 else 0.0
        except SingularError:
            out[a] = math.nan
    return out, std
