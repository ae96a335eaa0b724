"""``enkf``: a shape-free ensemble Kalman filter over the grid, with the PDE as its forecast.

For fields no plume model describes. The state is an ensemble of N grid fields (and, when
``estimation.identify`` asks for it, each member's own θ and v); the map is the ensemble mean,
its σ the ensemble spread.

Forecast
    Every member takes one step of the project's compiled stencil
    (:func:`~fieldseek.estimation.enkf.kernels.forecast_kernel`): with the scenario's θ and v,
    the stepper's stencil, walls and substeps; with identified parameters, each member's own
    stencil, rebuilt every step from its θ_n and v_n (one scheme and one substep count for the
    ensemble, fixed at :meth:`EnKFMapper.init` for the widest parameters the members may
    take, :data:`DIFFUSION_RANGE` and :data:`ADVECTION_RANGE`). No inflation.
Analysis
    The deterministic serial square-root filter (EnSRF, Whitaker & Hamill 2002): each valid
    reading in turn, bilinear observation operator, Gaspari–Cohn localisation of length
    c = ``localization`` (the gain is zero beyond 2c, so only that disc is touched).
    No perturbed observations, so the analysis draws no random numbers.
Prior ensemble
    Smooth Gaussian random fields: white noise smoothed by a Gaussian kernel so that the
    covariance is ``prior_amplitude² exp(−r²/(2 prior_length²))``, recentred to mean exactly
    zero (an unknown field is zero until a reading says otherwise, as the paper's map is), zero
    on Dirichlet walls.
Positivity
    The members stay Gaussian (unclipped); the map is the positive part of their mean
    (a concentration is never negative, so this can only lower |z − ẑ|).
Identification
    ``log θ`` and v (prior log-sd ``diffusion_spread``, sd ``advection_spread``). By default
    (``parameter_update = "tangent"``) the members share the parameters' mean and the
    parameters' covariance is kept apart; the sensitivities of the mean field to them are
    stepped alongside and give each reading's linear dependence on the parameters, so the
    update is the joint Kalman one of field and parameters (see :class:`EnKFMapper`). With
    ``"ensemble"`` they are appended to each member and updated by the same analysis, with
    weight ``parameter_weight`` in place of the localisation. ``state.diffusion`` and
    ``state.advection`` are the means of θ_n and v_n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.ndimage import gaussian_filter

from fieldseek.checks import choice, fraction, integer, real
from fieldseek.estimation.bulk import bulk_readings
from fieldseek.estimation.enkf import kernels as ek
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import BOUNDARIES, STABILITY_SAFETY
from fieldseek.field.stencil import interior_stencil, resolve_scheme, stable_dt
from fieldseek.options import check_fields, option

__all__ = ["ADVECTION_RANGE", "DIFFUSION_RANGE", "PARAMETER_UPDATES", "TANGENT_STEP",
           "MAX_ENSEMBLE", "EnKFMapper", "EnKFState"]

#: Largest camera block, nodes a side (a block's mean is one reading).
MAX_CAMERA_BLOCK = 1000
#: Identified θ_n are kept within [prior / this, prior × this]: wide enough for a prior off by
#: a factor of two or three, narrow enough that two substeps stay stable on the built-ins.
DIFFUSION_RANGE = 4.0
#: Identified |v_x|, |v_y| are kept within |prior|∞ + this, domain units per unit time (half
#: the robots' speed in the built-ins).
ADVECTION_RANGE = 0.5

#: How the identified parameters are updated (``parameter_update``).
PARAMETER_UPDATES = ("ensemble", "tangent")
#: Most members (each is a grid-sized array stepped every step).
MAX_ENSEMBLE = 4096
#: Largest prior std of log θ (e⁵ ≈ 150: a wider prior draws θ the stepper cannot step).
MAX_LOG_SPREAD = 5.0
#: Step of the finite difference that propagates the sensitivities, in the parameters' own
#: units (log θ, and v in domain units per unit time): the stencil is linear in θ and
#: quadratic in v, so the truncation error is O(this) relative, the rounding error
#: ~1e-16 × |z| / this.
TANGENT_STEP = 1e-5

_SCHEME_CODES = {"upwind": ek.UPWIND, "central": ek.CENTRAL, "lax-wendroff": ek.LAX_WENDROFF}


@dataclass
class EnKFState:
    """The ensemble, its mean, the map and the forecast's set-up.

    Attributes
    ----------
    mean : ndarray, shape (nx, ny)
        The map ẑ: the positive part of the ensemble mean, concentration units.
    members : ndarray, shape (N, nx, ny)
        The ensemble.
    spare : ndarray, shape (N, nx, ny)
        The forecast's second buffer.
    ensemble_mean : ndarray, shape (nx, ny)
        Mean of ``members``.
    params : ndarray, shape (N, P)
        Per-member identified parameters (columns ``param_names``; P = 0 without any).
    param_mean : ndarray, shape (P,)
        Their mean.
    param_names : tuple of str
        ``"log_diffusion"``, ``"advection_x"``, ``"advection_y"`` as identified.
    diffusion : float
        θ of the forecast (the ensemble mean of θ_n when identified).
    advection : ndarray, shape (2,)
        v of the forecast (ensemble mean when identified).
    rng : numpy.random.Generator
        The mapper's generator (only the prior draws from it).
    sens : ndarray, shape (P, nx, ny)
        With the tangent update: sensitivities ∂x̄/∂p_q of the mean field.
    tangent : tuple of ndarray
        With the tangent update: the buffers that step the sensitivities (else empty).
    param_cov : ndarray, shape (P, P)
        With the tangent update: the parameters' covariance.
    """

    mean: FloatArray
    members: FloatArray
    spare: FloatArray
    ensemble_mean: FloatArray
    params: FloatArray
    param_mean: FloatArray
    param_names: tuple[str, ...]
    diffusion: float
    advection: FloatArray
    rng: np.random.Generator
    stencils: FloatArray
    perimeters: FloatArray
    flags: np.ndarray
    substeps: int
    sub_dt: float
    scheme_code: int
    walls: int
    bounds: FloatArray
    scratch: tuple[FloatArray, FloatArray, FloatArray, np.ndarray] = field(repr=False)
    _spread: FloatArray = field(repr=False)
    _spread_fresh: bool = False
    _src: FloatArray = field(default_factory=lambda: np.zeros((1, 1)), repr=False)
    sens: FloatArray = field(default_factory=lambda: np.zeros((0, 1, 1)), repr=False)
    tangent: tuple[FloatArray, ...] = field(default=(), repr=False)
    param_cov: FloatArray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def std(self) -> FloatArray:
        """Ensemble spread per node, shape (nx, ny), concentration units (computed on demand)."""
        if not self._spread_fresh:
            ek.spread_kernel(self.members, self.ensemble_mean, self._spread)
            if self.tangent:
                # Plus the parameters' share, diag(S P_p Sᵀ).
                share = np.einsum("qij,qr,rij->ij", self.sens, self.param_cov, self.sens)
                np.sqrt(np.square(self._spread) + np.maximum(share, 0.0), out=self._spread)
            self._spread_fresh = True
        return self._spread

    @property
    def sources(self) -> FloatArray:
        """No source model: shape (0, 2)."""
        return np.zeros((0, 2))


@dataclass(frozen=True)
class EnKFMapper:
    """Ensemble Kalman filter over the grid (see the module docstring).

    Every field is a key of ``[estimation.enkf]``; why each default is what it is, with the
    measurements behind it, is in ``docs/enkf.md`` ("Defaults").

    Parameters
    ----------
    ensemble : int
        Number of members N.
    localization : float
        Gaspari–Cohn length c, domain units: the weight is 0.21 at c and zero from 2c on, so
        a reading updates the nodes within 2c of it.
    prior_length : float
        Correlation length ℓ of the prior fields, domain units (about the autocorrelation
        length of a plume: w√2 for a width w).
    prior_amplitude : float
        Pointwise prior standard deviation, concentration units: σ where nothing was read.
    diffusion_spread : float
        Prior standard deviation of log θ_n when θ is identified.
    advection_spread : float
        Prior standard deviation of each wind component when v is identified, domain units
        per unit time.
    parameter_weight : float
        Weight of the parameters' update (their "localisation"), in [0, 1].
    parameter_update : {"tangent", "ensemble"}
        How identified parameters learn. ``"tangent"`` (default): the members share the
        parameters' mean, whose covariance P_p is kept apart; the mean field's sensitivities
        S_q = ∂x̄/∂p_q are stepped with the members (tangent linear of the stencil) and reset
        by each reading's field gain, each reading updates the parameters with gain
        P_p g / (s + g·P_p g), g = h(S), and the field follows by S Δp: the joint Kalman update
        of field and parameters, with no sampling error in the parameters' gain and no
        localisation of their effect on the far field. σ gains diag(S P_p Sᵀ).
        ``"ensemble"``: the augmented state, each member its own parameters, updated through
        the members' sample covariance.
    camera_block : int
        A camera's patch is assimilated as the means of blocks of at most this many nodes
        a side, each one reading of the block-mean operator with its noise variance over
        the block's node count (:mod:`fieldseek.estimation.bulk`): 4 makes a 7 × 7 patch
        four readings, about what four point readings cost [4].
    name : str
        Method name.
    """

    ensemble: int = option(32, integer(2, MAX_ENSEMBLE), "members N")
    localization: float = option(15.0, real(0.0, strict=True),
                                 "Gaspari-Cohn length c, length (zero weight from 2c)")
    prior_length: float = option(10.0, real(0.0, strict=True),
                                 "correlation length of the prior fields, length")
    prior_amplitude: float = option(1.0, real(0.0, strict=True),
                                    "pointwise prior std, concentration")
    diffusion_spread: float = option(0.3, real(0.0, hi=MAX_LOG_SPREAD),
                                     "prior std of log θ when θ is identified")
    advection_spread: float = option(0.05, real(0.0), "prior std of each wind component "
                                                      "when v is identified, length per time")
    parameter_weight: float = option(1.0, fraction(), "weight of the parameters' update")
    parameter_update: str = option("tangent", choice(*PARAMETER_UPDATES),
                                   "how identified parameters learn")
    camera_block: int = option(4, integer(1, MAX_CAMERA_BLOCK),
                               "nodes a side of the blocks a camera patch is averaged into")
    name: str = "enkf"
    #: What it can learn from the readings.
    identifies: ClassVar[tuple[str, ...]] = ("diffusion", "advection")
    #: Its analysis and forecast are compiled kernels.
    compiled: ClassVar[bool] = True

    def __post_init__(self) -> None:
        check_fields(self)

    def prior_ensemble(self, grid: Grid, boundary: str, rng: np.random.Generator) -> FloatArray:
        """Draw the prior members: smooth zero-mean Gaussian random fields.

        Parameters
        ----------
        grid : Grid
            The node grid.
        boundary : str
            ``"dirichlet"`` zeroes the wall nodes.
        rng : numpy.random.Generator
            Source of the white noise.

        Returns
        -------
        ndarray, shape (N, nx, ny)
            Members with mean exactly zero per node and pointwise spread ≈ ``prior_amplitude``.
        """
        n = self.ensemble
        noise = rng.standard_normal((n, *grid.shape))
        # White noise through a Gaussian kernel of sd s has a Gaussian covariance of sd s√2.
        sigma = self.prior_length / (math.sqrt(2.0) * grid.spacing)
        x = gaussian_filter(noise, sigma=(0.0, sigma, sigma), mode="reflect")
        x -= x.mean(axis=0)
        x *= self.prior_amplitude / max(float(x.std()), np.finfo(float).tiny)
        if boundary == "dirichlet":
            x[:, 0, :] = x[:, -1, :] = 0.0
            x[:, :, 0] = x[:, :, -1] = 0.0
        return np.ascontiguousarray(x)

    def init(self, ctx: MappingContext, rng: np.random.Generator) -> EnKFState:
        """The prior ensemble, its parameters and the forecast's stencils.

        Parameters
        ----------
        ctx : MappingContext
            Grid, walls, scheme, dt, θ, v and what to identify.
        rng : numpy.random.Generator
            The mapper's generator; kept in the state.

        Returns
        -------
        EnKFState
            Map ẑ = 0, spread ≈ ``prior_amplitude``.
        """
        ek.load_kernels()
        n, grid = self.ensemble, ctx.grid
        members = self.prior_ensemble(grid, ctx.boundary, rng)
        theta0, v0 = ctx.start_diffusion, ctx.start_advection
        names: list[str] = []
        columns: list[FloatArray] = []
        if "diffusion" in ctx.identify:
            names.append("log_diffusion")
            columns.append(math.log(theta0) + self.diffusion_spread * rng.standard_normal(n))
        if "advection" in ctx.identify:
            names += ["advection_x", "advection_y"]
            columns += [v0[0] + self.advection_spread * rng.standard_normal(n),
                        v0[1] + self.advection_spread * rng.standard_normal(n)]
        params = (np.ascontiguousarray(np.stack(columns, axis=1)) if columns
                  else np.zeros((n, 0)))
        params -= params.mean(axis=0) - self._centre(names, theta0, v0)
        stencils, perimeters = np.empty((n, 3, 3)), np.empty((n, 3))
        flags = np.empty((n, 4), dtype=np.int64)
        walls = BOUNDARIES.index(ctx.boundary)  # the stepper's code: Dirichlet, Neumann, outflow
        bounds = self._bounds(theta0, v0)
        if names:
            # The widest parameters fix one scheme and one substep count for the ensemble.
            scheme = resolve_scheme(ctx.scheme, theta0, v0, grid.spacing, ctx.dt)
            theta_max = bounds[1] if "log_diffusion" in names else theta0
            wind = (np.full(2, bounds[3]) if "advection_x" in names else np.abs(v0))
            limit = stable_dt(theta_max, wind, grid.spacing, scheme)
            substeps = 1 if ctx.dt <= limit else math.ceil(ctx.dt / (STABILITY_SAFETY * limit))
        else:
            stepper = ctx.stepper()
            scheme, substeps = stepper.scheme, stepper.substeps
            c = stepper.coefficients
            stencils[:] = interior_stencil(c)
            perimeters[:] = (c.d, c.cx, c.cy)
            five = not stencils[0, ::2, ::2].any()
            flags[:] = (five, _SCHEME_CODES[scheme], walls, 0)
        state = EnKFState(
            mean=np.zeros(grid.shape), members=members, spare=np.empty_like(members),
            ensemble_mean=members.mean(axis=0), params=params,
            param_mean=params.mean(axis=0), param_names=tuple(names),
            diffusion=float(theta0), advection=v0.copy(), rng=rng, stencils=stencils,
            perimeters=perimeters, flags=flags, substeps=substeps, sub_dt=ctx.dt / substeps,
            scheme_code=_SCHEME_CODES[scheme], walls=walls, bounds=bounds,
            scratch=(np.empty(n), np.empty(n), np.empty(self._box_shape(grid)),
                     np.zeros(4, dtype=np.int64)),
            _spread=np.empty(grid.shape))
        if names and self.parameter_update == "tangent":
            # The members share the parameters' mean; their uncertainty is P_p.
            p = len(names)
            state.params[:] = state.param_mean
            spreads = [self.diffusion_spread if k == "log_diffusion" else self.advection_spread
                       for k in names]
            state.param_cov = np.diag(np.square(spreads))
            state.sens = np.zeros((p, *grid.shape))
            state.tangent = (np.empty((p + 1, *grid.shape)), np.empty((p + 1, *grid.shape)),
                             np.empty((p + 1, 3, 3)), np.empty((p + 1, 3)),
                             np.empty((p + 1, 4), dtype=np.int64), np.empty(grid.shape))
        self._report_parameters(state)
        return state

    def _box_shape(self, grid: Grid) -> tuple[int, int]:
        """Largest node box one reading's analysis touches (within 2c of it)."""
        side = 2 * math.ceil(2.0 * self.localization / grid.spacing) + 2
        return min(side, grid.nx), min(side, grid.ny)

    @staticmethod
    def _centre(names: list[str], theta0: float, v0: FloatArray) -> FloatArray:
        centre = {"log_diffusion": math.log(theta0), "advection_x": v0[0],
                  "advection_y": v0[1]}
        return np.array([centre[k] for k in names], dtype=np.float64)

    @staticmethod
    def _bounds(theta0: float, v0: FloatArray) -> FloatArray:
        vmax = float(np.abs(v0).max()) + ADVECTION_RANGE
        return np.array([theta0 / DIFFUSION_RANGE, theta0 * DIFFUSION_RANGE, -vmax, vmax])

    def _member_parameters(self, state: EnKFState) -> tuple[FloatArray, FloatArray, FloatArray]:
        """θ_n, v_x,n, v_y,n of every member, clipped (in place) to the identification box."""
        n = self.ensemble
        p, names, b = state.params, state.param_names, state.bounds
        theta = np.full(n, state.diffusion)
        vx, vy = np.full(n, state.advection[0]), np.full(n, state.advection[1])
        if "log_diffusion" in names:
            q = names.index("log_diffusion")
            np.clip(p[:, q], math.log(b[0]), math.log(b[1]), out=p[:, q])
            theta = np.exp(p[:, q])
        if "advection_x" in names:
            q = names.index("advection_x")
            np.clip(p[:, q : q + 2], b[2], b[3], out=p[:, q : q + 2])
            vx, vy = p[:, q].copy(), p[:, q + 1].copy()
        state.param_mean[:] = p.mean(axis=0)
        return theta, vx, vy

    def _forecast_sensitivities(self, state: EnKFState, ctx: MappingContext) -> None:
        """Step the sensitivities S_q = ∂x̄/∂p_q across the step (before the members move).

        The step map M(p) x is linear in x, so its derivative along (S_q, e_q) is
        ``[M(p̄ + ε e_q)(x̄ + ε S_q) − M(p̄) x̄] / ε``: P + 1 fields through the members' kernel.
        """
        fields, spare, stencils, perimeters, flags, scratch = state.tangent
        eps = TANGENT_STEP
        centre = state.params.mean(axis=0)
        trial = np.repeat(centre[None, :], len(centre) + 1, axis=0)
        trial[1:] += eps * np.eye(len(centre))
        theta, vx, vy = self._parameter_columns(state, trial)
        fields[0] = state.ensemble_mean
        fields[1:] = state.ensemble_mean + eps * state.sens
        ek.member_setup_kernel(theta, vx, vy, state.sub_dt, float(ctx.grid.spacing),
                               state.scheme_code, state.walls, stencils, perimeters, flags)
        ek.forecast_kernel(fields, spare, stencils, perimeters, flags, state.substeps,
                           state._src, scratch)
        out = spare if state.substeps % 2 else fields
        np.subtract(out[1:], out[0], out=state.sens)
        state.sens /= eps

    def _parameter_columns(self, state: EnKFState,
                           params: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """θ, v_x, v_y of each row of ``params`` (rows, P), the fixed ones where not identified."""
        rows, names = params.shape[0], state.param_names
        theta = np.full(rows, state.diffusion)
        vx, vy = np.full(rows, state.advection[0]), np.full(rows, state.advection[1])
        if "log_diffusion" in names:
            theta = np.exp(params[:, names.index("log_diffusion")])
        if "advection_x" in names:
            q = names.index("advection_x")
            vx, vy = params[:, q].copy(), params[:, q + 1].copy()
        return theta, vx, vy

    @staticmethod
    def _clip_mean(state: EnKFState) -> None:
        """Keep the parameters' mean in the identification box."""
        b, names = state.bounds, state.param_names
        for q, k in enumerate(names):
            lo, hi = (math.log(b[0]), math.log(b[1])) if k == "log_diffusion" else (b[2], b[3])
            state.param_mean[q] = min(max(state.param_mean[q], lo), hi)

    def _report_parameters(self, state: EnKFState) -> None:
        if not state.param_names:
            return
        theta, vx, vy = self._member_parameters(state)
        if "log_diffusion" in state.param_names:
            state.diffusion = float(theta.mean())
        if "advection_x" in state.param_names:
            state.advection = np.array([vx.mean(), vy.mean()])

    def update(self, state: EnKFState, readings: Readings, ctx: MappingContext) -> EnKFState:
        """Assimilate this step's valid readings (serial EnSRF, localised).

        A camera's patches are assimilated as the means of blocks of at most
        ``camera_block`` nodes a side (:mod:`fieldseek.estimation.bulk`), each with its
        reduced noise and the block-mean operator.

        Parameters
        ----------
        state : EnKFState
            Modified in place.
        readings : Readings
            Positions (M, 2) and values (M,) (NaN where missing), noise std.
        ctx : MappingContext
            Supplies the grid spacing.

        Returns
        -------
        EnKFState
            ``state``; ẑ changes only within ``localization`` of the readings.
        """
        hx, anomaly, gain, box = state.scratch
        before = state.param_mean.copy()
        # A camera's patch as block means of equal information (weights: readings per row).
        pos, vals, weights, extents = bulk_readings(readings, float(ctx.grid.spacing),
                                                    self.camera_block)
        used = ek.analysis_kernel(state.members, state.ensemble_mean, state.params,
                                  state.param_mean, pos, vals, float(readings.noise_std) ** 2,
                                  float(self.localization), float(ctx.grid.spacing),
                                  float(self.parameter_weight), True, hx, anomaly, gain, box,
                                  state.sens, bool(state.tangent), state.param_cov,
                                  weights, extents)
        if used and state.tangent:
            # The field given the parameters moves with them: x̄ += Σ_q S_q Δp_q.
            self._clip_mean(state)
            shift = state.param_mean - before
            ek.shift_members_kernel(state.members, state.ensemble_mean, state.sens, shift,
                                    state.tangent[-1])
            state.params[:] = state.param_mean
            nx, ny = ctx.grid.shape
            box[:] = (0, nx - 1, 0, ny - 1)
        if used:
            state._spread_fresh = False
            ek.positive_part_kernel(state.ensemble_mean, int(box[0]), int(box[1]),
                                    int(box[2]), int(box[3]), state.mean)
            self._report_parameters(state)
        return state

    def forecast(self, state: EnKFState, ctx: MappingContext) -> EnKFState:
        """Step every member with the PDE (its own θ_n, v_n when identified).

        Parameters
        ----------
        state : EnKFState
            Modified in place.
        ctx : MappingContext
            Grid spacing (the stencils were set up at :meth:`init`).

        Returns
        -------
        EnKFState
            ``state``, ẑ the positive part of the new ensemble mean.
        """
        if state.param_names:
            if state.tangent:
                self._forecast_sensitivities(state, ctx)
            theta, vx, vy = self._member_parameters(state)
            ek.member_setup_kernel(theta, vx, vy, state.sub_dt, float(ctx.grid.spacing),
                                   state.scheme_code, state.walls, state.stencils,
                                   state.perimeters, state.flags)
        ek.forecast_kernel(state.members, state.spare, state.stencils, state.perimeters,
                           state.flags, state.substeps, state._src, state.ensemble_mean)
        if state.substeps % 2:
            state.members, state.spare = state.spare, state.members
        nx, ny = ctx.grid.shape
        ek.positive_part_kernel(state.ensemble_mean, 0, nx - 1, 0, ny - 1, state.mean)
        state._spread_fresh = False
        return state

