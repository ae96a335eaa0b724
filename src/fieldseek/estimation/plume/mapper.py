"""Online source-term estimation as a mapper (``estimation.method = "plume"``).

The field is modelled as the PDE's evolution of a few sources (:mod:`.plume_model`): initial
Gaussian plumes and continuous emitters, fitted to *every* reading so far by a few warm-started
Levenberg–Marquardt iterations per step (:mod:`.plume_fit`); θ and v join the fit when
``estimation.identify`` names them.

The map
    The map ``M`` is carried across each step by the project's stepper (the fitted emitters'
    release added after every substep, as the truth's stepper does), so it has the walls and
    the scheme of the truth; each step the change of the analytic free-space model caused by
    the new parameters (and by structural changes) is added to it. The free-space model and
    ``M`` differ by what the walls did; that difference, read at each new reading, is stored
    with it as an offset so that the fit sees the walls too.
Structure
    One structural move every ``search_every`` steps (:mod:`.plume_search`), so that no step
    stalls: add a source, turn a plume into an emitter or back, drop the weakest source, or
    restart v from the drift of the brightest source's fitted centre; kept when it lowers the
    BIC ``χ² + P ln N``.
Gate, blend, uncertainty (:mod:`.plume_gate`)
    A source whose mass or position the fit leaves uncertain, or whose centre no reading came
    near, is doubted; where doubted sources dominate the model, and before any source exists,
    the map is the paper's reconstruction (a :class:`~fieldseek.estimation.paper.mapper.PaperMapper`
    state run inside this one, propagated with this mapper's θ and v). ``std`` is the fit's
    covariance pushed to the grid plus model-discrepancy terms; it is computed when read (the
    recorder reads it at its snapshots only).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.paper.mapper import PaperMapper, PaperMapState
from fieldseek.estimation.plume.fit import (
    OFFSET_ROWS,
    Bounds,
    FitResult,
    History,
    Model,
    image_config,
    lm_fit,
)
from fieldseek.estimation.plume.gate import blend, mix, source_doubt, std_field
from fieldseek.estimation.plume.misfit import GateOptions
from fieldseek.estimation.plume.model import (
    KIND_EMITTER,
    KIND_PLUME,
    PARAMS_PER_SOURCE,
    field_kernel,
    mirrors,
    predict_kernel,
    quadrature,
)
from fieldseek.estimation.plume.search import brightest, search
from fieldseek.field.grid import FloatArray, bilinear_kernel
from fieldseek.field.pde import STABILITY_SAFETY, FieldStepper
from fieldseek.field.stencil import coefficients, resolve_scheme
from fieldseek.options import group

__all__ = ["PlumeMapState", "PlumeMapper", "plume_factory"]

#: Readings reserved per robot and step budget at the start (the history doubles beyond).
HISTORY_HEADROOM = 1.25
#: Relative change of θ, or change of v in grid spacings per step, that rebuilds the
#: steppers (a rebuild costs ~15 us; a stale θ or v would drift the map from the model).
STEPPER_REBUILD_THETA, STEPPER_REBUILD_WIND = 1e-6, 1e-8
#: Readings needed before the residuals' robust scale replaces the noise in the fit.
MIN_READINGS_FOR_SCALE = 40
#: Median absolute deviation to standard deviation, for Gaussian residuals.
MAD_TO_STD = 1.4826
#: A source whose doubt is below this is reported in ``sources``.
TRUST_DOUBT = 0.5


@dataclass
class PlumeMapState:
    """State of the ``plume`` mapper (its arrays are updated in place).

    Attributes
    ----------
    mean : ndarray, shape (nx, ny)
        The map ẑ (the model map blended with the paper's where the model is doubtful).
    model_map : ndarray, shape (nx, ny)
        The model map M, evolved by the stepper.
    spare : ndarray, shape (nx, ny)
        Second buffer of the propagation.
    doubt : ndarray, shape (nx, ny)
        Blend weight g ∈ [0, 1] of the paper's map.
    paper : PaperMapState
        The paper's reconstruction run alongside.
    model : Model
        The sources, θ and v.
    fit : FitResult
        The last fit.
    history : History
        Every valid reading.
    trusted : ndarray of bool, shape (S,)
        Sources reported in ``sources`` (doubt below :data:`TRUST_DOUBT`).
    identify : tuple of str
        The parameters identified this step: ``ctx.identify`` once a source is trusted and
        while the model explains every reading (θ and v must not bend to readings of a
        source the model lacks yet), else none.
    noise : float
        σ the fit weighs the readings with, concentration units (see :meth:`_noise_scale`).
    declared_tried : int
        Declared sources already offered to the search.
    source_doubt : ndarray, shape (S,)
        The gate's doubt per source in [0, 1] (the paper's share where it dominates).
    stepper : FieldStepper
        The stepper of ``model_map`` (θ, v of the model).
    emission : ndarray, shape (nx, ny)
        Release of the fitted emitters per substep (zero without emitters).
    t : float
        Time of the map, time units.
    step : int
        Steps updated so far.
    track : ndarray, shape (K + 1, 3)
        ``[t, x, y]`` of the brightest source's centre per step (for the wind restart).
    track_n : int
        Rows of ``track`` in use.
    quad : tuple of ndarray
        Gauss–Legendre nodes and weights on [0, 1] for the emitters' puff ages.
    unseen, unseen_mean : ndarray, shape (nx, ny), optional
        σ and mean of sources not yet found (:mod:`.plume_unseen`), concentration units, and
        ``unseen_step``, the step it was computed at (it is refreshed every
        ``checks.unseen_every`` steps).
    checked : ndarray, shape (S,)
        The misfit tests' doubt per source (:mod:`.plume_misfit`), and ``stale`` (nx, ny)
        the paper's weight where the map holds mass the model does not explain; both are
        refreshed on the steps of the structural search (the only steps S changes).
    """

    mean: FloatArray
    model_map: FloatArray
    spare: FloatArray
    doubt: FloatArray
    paper: PaperMapState
    model: Model
    fit: FitResult
    history: History
    trusted: np.ndarray
    stepper: FieldStepper
    emission: FloatArray
    t: float = 0.0
    step: int = 0
    track: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    track_n: int = 0
    identify: tuple[str, ...] = ()
    noise: float = 1.0
    declared_tried: int = 0
    source_doubt: FloatArray = field(default_factory=lambda: np.zeros(0))
    quad: tuple[FloatArray, FloatArray] = field(default_factory=lambda: quadrature(1))
    unseen: FloatArray | None = None
    unseen_mean: FloatArray | None = None
    unseen_step: int = -1
    checked: FloatArray = field(default_factory=lambda: np.zeros(0))
    stale: FloatArray | None = None
    _std: FloatArray | None = None
    _std_fn: Any = None

    @property
    def std(self) -> FloatArray:
        """Per-node standard deviation of ``mean``, shape (nx, ny) (computed when read)."""
        if self._std is None:
            self._std = self._std_fn(self)
        return self._std

    @property
    def unseen_std(self) -> FloatArray:
        """The share of ``std`` for sources not yet found, shape (nx, ny), concentration units.

        ``std² = σ_model² + unseen_std²``; a planner with its own model of undiscovered
        sources (``informative``) removes it. Zero when the prior is off.
        """
        std = self.std  # computes the share when it is stale
        return std * 0.0 if self.unseen is None else self.unseen

    @property
    def unseen_expected(self) -> FloatArray:
        """Expected concentration of sources not yet found, shape (nx, ny), concentration units.

        What the map leaves out where no reading has ruled a hidden plume out; the expected
        mapping error counts it in place of the Gaussian √(2/π) ``unseen_std``.
        """
        std = self.std
        return std * 0.0 if self.unseen_mean is None else self.unseen_mean

    @property
    def diffusion(self) -> float:
        """The θ of the model, domain units² per unit time."""
        return float(self.model.theta)

    @property
    def advection(self) -> FloatArray:
        """The v of the model, shape (2,), domain units per unit time."""
        return self.model.v.copy()

    @property
    def sources(self) -> FloatArray:
        """Trusted sources now, shape (S, 2): emitters where they emit, plumes' centres now."""
        m = self.model
        pos = m.src[:, :2] + np.where(m.kinds[:, None] == KIND_PLUME, self.t * m.v[None, :],
                                      0.0)
        return np.asarray(pos[self.trusted].reshape(-1, 2))


@dataclass(frozen=True)
class PlumeMapper:
    """Source-term estimation: fit a few plumes and emitters to every reading so far.

    Defaults in brackets, with why.

    Parameters
    ----------
    fill : str
        Fill of the paper's reconstruction run inside (``estimation.fill``) ["local-model"].
    max_sources : int
        Upper bound on the number of sources K; the BIC chooses below it [4: one more than
        the built-ins hold, and the cost of a step grows with K]. 6 lets the non-Gaussian
        field's elongated plume take its Gaussians and still leave one for its disc (with
        ``add_iterations`` 10: ``informative`` e_M 0.053 → 0.022 at 600 steps), but a ring
        is then strung with Gaussians that extrapolate badly: worse than the paper's map in
        4-5 of 20 ``proposed`` seeds on ``examples/misfit-ring.toml`` (worst 1.9-2.5 ×).
    initial_width : float
        Width of a new source, domain units; the fit moves it [5: between the built-ins'
        widths 6-8 and the test scenario's 5].
    width_bounds : tuple of float
        Bounds of a source's width, in grid spacings [(0.5, 30): below half a spacing the
        nodes cannot see a plume, beyond 30 it is no longer a source in a 100² domain].
    quadrature_order : int
        Gauss–Legendre nodes over an emitter's puff ages [12: the emitter within 0.1 % of the
        stepper without wind, tested].
    iterations : int
        Levenberg–Marquardt iterations per step, warm-started [1: more did not change the
        final maps (measured with 4), each costs two passes over the history].
    search_every : int
        Steps between structural moves [5: the moves cost ~3 LM iterations; this keeps a
        step under 2 ms amortised].
    search_iterations : int
        Iterations given to a structural candidate before its BIC is compared [3].
    add_iterations : int
        Iterations given to an *add* candidate [3, as the other moves]. A plume added beside
        a source that has been stretched over two plumes helps only once that source has
        shrunk and moved back, which 3 damped iterations seldom reach: on two plumes 13
        units apart, 10 iterations lowered the BIC from 819 to 158 where 3 raised it (and
        the pair stayed one wide source, mapped 70 % wrong, for 200 steps). More is not the
        default because it also lets the model describe a plume of another shape by more
        sources: on the non-Gaussian field (20 seeds, 600 steps) the final e_M / Σ|z| of
        ``informative`` went from 0.053 (3) to 0.089 (7) and 0.28 (10).
    bic_margin : float
        BIC decrease (χ² units) a move adding parameters must achieve [10: about 2 ln N of
        evidence beyond the BIC's own penalty, against chance improvements of a move].
    add_threshold : float
        Worst residual, in the readings' noise σ, that triggers an *add* move [6: Gaussian
        noise exceeds 6 σ once in ~10⁹ readings, a missing source does at once]. Not in the
        fit's noise scale: two plumes met first as one are fitted as one wide plume, whose
        misfit raised that scale to ~3 σ and hid the second plume's residuals (0.4 of the
        map wrong for 200 steps); the BIC still judges the move at the fit's scale.
    gate_low, gate_high : float
        Uncertainty ``sd(log mass) + sd(position)/width`` of a source (its field's relative
        L1 change under one standard deviation) below which it is trusted fully and above
        which the paper's map replaces it [0.3, 1.0: at 1 the model's error in the region
        is as large as the paper's zero there].
    gate_seen : float
        A trusted source had a reading within this many widths of its centre [2: a plume
        seen only beyond that is a tail].
    discrepancy : float
        Relative model discrepancy at the map's peak: the std term
        ``discrepancy · M_max^(1-p) |M|^p`` [0.0005: with the σ of sources not yet found
        covering the far field, 0.002 (the built-ins' relative error at the peaks) left no
        node outside 2σ in most `proposed` runs; calibration per run in [0.85, 0.99],
        `proposed`, seeds 0-7, paper / three-sources / advection: 0.002 with walls 0.075:
        0/4 (seeds 0-3) / 2/4 / 2/4; 0.0005 with walls 0: 6/8 / 3/8 / 4/8; 0 with walls 0:
        6/8 / 3/8 / 3/8; 0.0005 with walls 0.02: 4/8 / 2/8 / 4/8].
    discrepancy_power : float
        The exponent p < 1 of that term [0.8: the relative error grows into the tails,
        measured ~1-4 % four decades below the peak].
    wall_discrepancy : float
        Fraction of the walls' effect on the map (map minus free-space model) taken as
        uncertain [0: 0.075 was chosen for the 20-seed mean calibration before σ covered
        sources not yet found; with that term it only piles runs up at 1 (see
        ``discrepancy``)].
    max_wind : float
        Bound of each identified wind component, domain units per unit time [1: the robots'
        speed; a faster plume could not be followed].
    checks : GateOptions
        The misfit tests and the σ of sources not yet found (each default measured, see
        :class:`~fieldseek.estimation.plume.misfit.GateOptions`).
    name : str
        Method name ["plume"].
    """

    fill: str = "local-model"
    max_sources: int = 4
    initial_width: float = 5.0
    width_bounds: tuple[float, float] = (0.5, 30.0)
    quadrature_order: int = 12
    iterations: int = 1
    search_every: int = 5
    search_iterations: int = 3
    add_iterations: int = 3
    bic_margin: float = 10.0
    add_threshold: float = 6.0
    gate_low: float = 0.3
    gate_high: float = 1.0
    gate_seen: float = 2.0
    discrepancy: float = 0.0005
    discrepancy_power: float = 0.8
    wall_discrepancy: float = 0.0
    max_wind: float = 1.0
    checks: GateOptions = group(GateOptions)
    name: str = "plume"
    #: What it can learn from the readings.
    identifies: ClassVar[tuple[str, ...]] = ("diffusion", "advection")
    #: Its fit and maps call compiled kernels.
    compiled: ClassVar[bool] = True

    # -- episode setup -----------------------------------------------------------------------
    def init(self, ctx: MappingContext, rng: np.random.Generator) -> PlumeMapState:
        """Empty model, zero map, the paper's state alongside.

        Parameters
        ----------
        ctx : MappingContext
            Grid, walls, dt, θ and v (or their priors), noise, step budget.
        rng : numpy.random.Generator
            Not used (the method is deterministic).

        Returns
        -------
        PlumeMapState
            No sources, ẑ = 0.
        """
        shape = ctx.grid.shape
        model = Model(np.zeros((0, PARAMS_PER_SOURCE)), np.zeros(0, dtype=np.int64),
                      float(ctx.start_diffusion), ctx.start_advection)
        stepper = ctx.stepper(model.theta, model.v)
        paper = PaperMapper(self.fill).init(self._paper_ctx(ctx, model), rng)
        robots_guess = 8  # readings per step reserved; the history doubles when exceeded
        hist = History.allocate(int(HISTORY_HEADROOM * robots_guess * (ctx.steps + 1)))
        fit = FitResult(0.0, 0, np.zeros(0, dtype=np.int64))
        state = PlumeMapState(np.zeros(shape), np.zeros(shape), np.zeros(shape),
                              np.ones(shape), paper, model, fit, hist, np.zeros(0, bool),
                              stepper, np.zeros(shape), track=np.zeros((ctx.steps + 1, 3)),
                              quad=quadrature(self.quadrature_order))
        state._std_fn = lambda st: std_field(self, st, ctx)
        return state

    @staticmethod
    def _paper_ctx(ctx: MappingContext, model: Model) -> MappingContext:
        return dataclasses.replace(ctx, diffusion=model.theta, advection=model.v.copy())

    def geometry(self, ctx: MappingContext, model: Model, h: float) -> FloatArray:
        """The kernels' geometry vector (see :func:`predict_kernel`) for ``model``.

        Parameters
        ----------
        ctx : MappingContext
            Grid and walls.
        model : Model
            Its wind decides the image axes: images only on a windless axis, and, while the
            wind is identified, only on an axis whose component is held at zero
            (``model.wind_free``).
        h : float
            The emission substep, time units.

        Returns
        -------
        ndarray, shape (10,)
            Spacing, grid size, image signs, mirror lines, h.
        """
        g = ctx.grid
        sign = -1.0 if ctx.boundary == "dirichlet" else 1.0
        fitted = model.wind_free if self._wind_identified(ctx) else np.zeros(2, dtype=bool)
        images = [sign if model.v[a] == 0.0 and not fitted[a] else 0.0 for a in range(2)]
        return np.array([g.spacing, g.nx, g.ny, images[0], images[1],
                         *mirrors(g.extent, g.spacing, ctx.boundary), h])

    @staticmethod
    def _wind_identified(ctx: MappingContext) -> bool:
        # Images are exact only without wind; a fitted wind component is never exactly zero.
        return "advection" in ctx.identify

    def _bounds(self, ctx: MappingContext) -> Bounds:
        g = ctx.grid
        lo, hi = self.width_bounds
        theta0 = ctx.start_diffusion
        return Bounds(np.zeros(2), np.array(g.extent),
                      (math.log(lo * g.spacing), math.log(hi * g.spacing)),
                      (math.log(theta0 / 20.0), math.log(theta0 * 20.0)), self.max_wind)

    # -- the step --------------------------------------------------------------------------
    def update(self, state: PlumeMapState, readings: Readings,
               ctx: MappingContext) -> PlumeMapState:
        """Assimilate one step: store the readings, refit, maybe change the structure, gate.

        Parameters
        ----------
        state : PlumeMapState
            Modified in place.
        readings : Readings
            This step's readings (NaN where missing), the filter's local model, declared
            sources.
        ctx : MappingContext
            Static facts of the episode.

        Returns
        -------
        PlumeMapState
            ``state``, whose ``mean`` is the map at this step.
        """
        state.t = readings.step * ctx.dt
        state._std = None
        PaperMapper(self.fill).update(state.paper, readings, ctx)
        model, h = state.model, ctx.dt / state.stepper.substeps
        geom = self.geometry(ctx, model, h)
        quad = state.quad
        ok = np.isfinite(readings.values)
        if ok.any():
            xy = np.ascontiguousarray(readings.positions[ok], dtype=np.float64)
            offsets = self._offsets(state, xy, geom, quad, ctx)
            state.history.append(xy, state.t, readings.values[ok], offsets)
        before = model.copy()
        bounds = self._bounds(ctx)
        state.noise = self._noise_scale(state, readings.noise_std)
        res = state.fit.residuals
        explained = res.size == 0 or float(res.max()) <= self.add_threshold * state.noise
        state.identify = ctx.identify if (explained and state.trusted.any() and (
            state.history.n >= MIN_READINGS_FOR_SCALE)) else ()
        state.fit = lm_fit(model, state.history, state.noise, state.identify, bounds,
                           geom, quad, self.iterations)
        if state.step % self.search_every == 0:
            search(self, state, readings, ctx, bounds, geom, quad)
        self._inject(state, before, ctx, quad, h)
        self._refresh_stepper(state, ctx)
        state.source_doubt = source_doubt(self, state, ctx)
        state.trusted = state.source_doubt < TRUST_DOUBT
        self._track(state)
        blend(self, state, ctx, quad, h)
        state.step += 1
        return state

    def forecast(self, state: PlumeMapState, ctx: MappingContext) -> PlumeMapState:
        """Carry both maps across one step of the PDE (with the fitted release).

        Parameters
        ----------
        state : PlumeMapState
            Modified in place.
        ctx : MappingContext
            Supplies the walls.

        Returns
        -------
        PlumeMapState
            ``state``, its ``mean`` at the next step's time.
        """
        st = state.stepper
        emitting = bool(np.any(state.model.kinds == KIND_EMITTER))
        a, b = state.model_map, state.spare
        for _ in range(st.substeps):
            st.substep(a, b)
            if emitting:
                b += state.emission
                if ctx.boundary == "dirichlet":
                    _zero_walls(b)
            a, b = b, a
        state.model_map, state.spare = a, b
        PaperMapper(self.fill).forecast(state.paper, ctx)
        state.t += ctx.dt
        state._std = None
        mix(state)
        return state

    # -- pieces of the step ---------------------------------------------------------------
    @staticmethod
    def _noise_scale(state: PlumeMapState, noise_std: float) -> float:
        """σ of the fit: the readings' noise, or the residuals' robust scale when larger.

        A model that cannot fit the readings to their noise (footprint readings taken as
        point readings, a source type the model lacks) must not read its misfit as
        information: its χ², BIC and covariance are taken at the scale it achieves.
        """
        res = state.fit.residuals
        if res.size < MIN_READINGS_FOR_SCALE:
            return noise_std
        mad = float(np.median(np.abs(res - np.median(res))))
        return max(noise_std, MAD_TO_STD * mad)

    def _offsets(self, state: PlumeMapState, xy: FloatArray, geom: FloatArray,
                 quad: tuple[FloatArray, FloatArray], ctx: MappingContext) -> FloatArray:
        """Map minus model at the new readings (what the walls did), per wall treatment.

        With the wind identified the search may hold a component at zero (images on its
        axis) or free it (none), so the offset is kept for every treatment; otherwise the
        treatment never changes and its one offset is stored for all.
        """
        m = xy.shape[0]
        on_map = np.empty(m)
        bilinear_kernel(state.model_map, xy, ctx.grid.spacing, on_map)
        model = state.model
        xs, ys, ts = xy[:, 0].copy(), xy[:, 1].copy(), np.full(m, state.t)
        configs = range(OFFSET_ROWS) if self._wind_identified(ctx) else (image_config(geom),)
        sign = -1.0 if ctx.boundary == "dirichlet" else 1.0
        out = np.empty((OFFSET_ROWS, m))
        free = np.empty(m)
        for c in configs:
            g = geom.copy()
            if self._wind_identified(ctx):
                g[3], g[4] = sign * (c & 1), sign * (c >> 1)
            predict_kernel(model.src, model.kinds, model.glob(), xs, ys, ts, g, quad[0],
                           quad[1], free, np.empty((0, 0)), False)
            out[c] = on_map - free
        if len(configs) == 1:
            out[:] = out[configs[0]]
        return out

    def model_field(self, model: Model, ctx: MappingContext, t: float,
                    quad: tuple[FloatArray, FloatArray], h: float,
                    which: np.ndarray | None = None) -> FloatArray:
        """The analytic model field at time ``t`` (optionally of some sources only).

        Parameters
        ----------
        model : Model
            Sources, θ and v.
        ctx : MappingContext
            Grid and walls.
        t : float
            Time, time units.
        quad : tuple of ndarray
            Quadrature of [0, 1] for the emitters.
        h : float
            The emission substep, time units.
        which : ndarray of bool, shape (S,), optional
            The sources to include (default: all).

        Returns
        -------
        ndarray, shape (nx, ny)
            The free-space (or mirrored) model on the nodes, concentration units.
        """
        out = np.zeros(ctx.grid.shape)
        use = np.ones(model.count, dtype=bool) if which is None else which
        field_kernel(model.src, model.kinds, model.glob(), t, self.geometry(ctx, model, h),
                     quad[0], quad[1], use, 1.0, out)
        return out

    def _inject(self, state: PlumeMapState, before: Model, ctx: MappingContext,
                quad: tuple[FloatArray, FloatArray], h: float) -> None:
        """Add the change of the analytic field caused by this step's new parameters."""
        after = state.model
        if (after.count == before.count and np.array_equal(after.src, before.src)
                and after.theta == before.theta and np.array_equal(after.v, before.v)):
            return
        # Both fields with one wall treatment (images only on an axis both have them on):
        # the map already holds the walls, only the parameters' change is added.
        geom = self.geometry(ctx, after, h)
        geom[3:5] = np.where(self.geometry(ctx, before, h)[3:5] == 0.0, 0.0, geom[3:5])
        for m, sign in ((after, 1.0), (before, -1.0)):
            field_kernel(m.src, m.kinds, m.glob(), state.t, geom, quad[0],
                         quad[1], np.ones(m.count, dtype=bool), sign, state.model_map)
        if ctx.boundary == "dirichlet":
            _zero_walls(state.model_map)
        emitters = after.kinds == KIND_EMITTER
        if emitters.any() or (before.kinds == KIND_EMITTER).any():
            src = after.src[emitters]
            x, y = ctx.grid.coordinates()
            gx = _release_profile(x, src[:, 0], src[:, 2], geom[3], geom[5], geom[6])
            gy = _release_profile(y, src[:, 1], src[:, 2], geom[4], geom[7], geom[8])
            state.emission[:] = (gx * (src[:, 4] * h)[None, :]) @ gy.T

    def _refresh_stepper(self, state: PlumeMapState, ctx: MappingContext) -> None:
        """Rebuild the steppers when the identified θ or v moved enough."""
        m, st = state.model, state.paper
        moved_theta = abs(m.theta - st.diffusion) > STEPPER_REBUILD_THETA * st.diffusion
        moved_wind = float(np.abs(m.v - st.advection).max()) * ctx.dt > (
            STEPPER_REBUILD_WIND * ctx.grid.spacing)
        if not (moved_theta or moved_wind):
            return
        state.stepper = st.stepper = _restepper(ctx, m.theta, m.v, state.stepper)
        st.diffusion, st.advection = m.theta, m.v.copy()

    def _track(self, state: PlumeMapState) -> None:
        """Record the current centre of the brightest source (for the wind restart)."""
        m = state.model
        if m.count == 0:
            return
        s = brightest(m)
        if not state.trusted[s]:
            return  # an undetermined centre wanders: it would show a drift that is not there
        centre = m.src[s, :2] + (state.t * m.v if m.kinds[s] == KIND_PLUME else 0.0)
        n = state.track_n
        if n and np.hypot(*(state.track[n - 1, 1:] - centre)) > math.exp(m.src[s, 2]):
            n = 0  # another source became the brightest: start a new track
        state.track[n] = (state.t, centre[0], centre[1])
        state.track_n = n + 1

def _restepper(ctx: MappingContext, theta: float, v: FloatArray,
               like: FieldStepper) -> FieldStepper:
    """The stepper for a new θ and v, without :func:`make_stepper`'s stability bisection.

    The substep count of ``like`` is kept when the new coefficients satisfy the explicit
    positivity bound ``Δt_sub (4θ/Δ² + (|v_x| + |v_y|)/Δ) ≤`` :data:`STABILITY_SAFETY`
    (sufficient for every scheme here) and the scheme does not change; otherwise the
    project's stepper is built (a bisection of ~30 ms, rare).
    """
    spacing = ctx.grid.spacing
    scheme = resolve_scheme(ctx.scheme, theta, v, spacing, ctx.dt)
    sub_dt = ctx.dt / like.substeps
    rate = 4.0 * theta / spacing**2 + float(np.abs(v).sum()) / spacing
    if scheme != like.scheme or sub_dt * rate > STABILITY_SAFETY:
        return ctx.stepper(theta, v)
    return FieldStepper(ctx.grid, coefficients(theta, v, spacing, sub_dt, scheme),
                        like.substeps, ctx.dt, like.stability_limit, ctx.boundary)


def _release_profile(x: FloatArray, centre: FloatArray, log_width: FloatArray,
                     images: float, lo: float, hi: float) -> FloatArray:
    """One axis of the emitters' release, with the analytic model's images, shape (n, E).

    The release must be the analytic field's: the emitter's puffs in the model carry the
    images of the walls (:func:`~.plume_model.field_kernel`), and a release without them
    lets the stepped map drift from the model the fit stands behind near a wall, a drift
    :meth:`PlumeMapper._inject` cannot see (it only adds the parameters' change).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Node coordinates on the axis, domain units.
    centre, log_width : ndarray, shape (E,)
        The emitters' centres on the axis (domain units) and log widths.
    images : float
        Image sign on the axis (−1 Dirichlet, +1 Neumann, 0 none).
    lo, hi : float
        The mirror lines, domain units.

    Returns
    -------
    ndarray, shape (n, E)
        exp(−(x − c)² / 2w²) plus the images' terms.
    """
    w2 = np.exp(2.0 * log_width)[None, :]
    c = centre[None, :]
    out = np.exp(-0.5 * (x[:, None] - c) ** 2 / w2)
    if images != 0.0:
        for mirror in (lo, hi):
            out += images * np.exp(-0.5 * (x[:, None] - (2.0 * mirror - c)) ** 2 / w2)
    return out


def _zero_walls(z: FloatArray) -> None:
    z[0, :] = 0.0
    z[-1, :] = 0.0
    z[:, 0] = 0.0
    z[:, -1] = 0.0


def plume_factory(options: Mapping[str, Any]) -> PlumeMapper:
    """Build the plume mapper from the ``[estimation]`` table.

    Parameters
    ----------
    options : mapping
        Reads ``fill`` and, where present, ``plume_max_sources``, ``plume_search_every``,
        ``plume_iterations``, ``plume_add_iterations``, ``plume_discrepancy``,
        ``plume_discrepancy_power`` and ``plume_wall_discrepancy``; ignores the other keys
        (θ, v and their priors come through the :class:`MappingContext`).

    Returns
    -------
    PlumeMapper
        The mapper.
    """
    defaults = PlumeMapper()
    return PlumeMapper(
        fill=str(options.get("fill", defaults.fill)),
        max_sources=int(options.get("plume_max_sources", defaults.max_sources)),
        search_every=int(options.get("plume_search_every", defaults.search_every)),
        iterations=int(options.get("plume_iterations", defaults.iterations)),
        add_iterations=int(options.get("plume_add_iterations", defaults.add_iterations)),
        discrepancy=float(options.get("plume_discrepancy", defaults.discrepancy)),
        discrepancy_power=float(options.get("plume_discrepancy_power",
                                            defaults.discrepancy_power)),
        wall_discrepancy=float(options.get("plume_wall_discrepancy",
                                           defaults.wall_discrepancy)))
