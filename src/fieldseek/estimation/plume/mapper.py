"""Online source-term estimation as a mapper (``estimation.method = "plume"``).

The field is modelled as the PDE's evolution of a few sources (:mod:`.model`): initial
Gaussian plumes and continuous emitters, fitted to every reading so far by a few
warm-started Levenberg–Marquardt iterations per step (:mod:`.fit`): the last ``fit_window``
readings directly, the older ones through the Gaussian prior on the parameters they left
behind (:mod:`.prior`), so that a step's cost does not grow with the step index; θ and v join
the fit when ``estimation.identify`` names them. A camera's patches enter as block means
(:mod:`fieldseek.estimation.bulk`).

The map
    The map ``M`` is carried across each step by the project's stepper (the fitted emitters'
    release added after every substep, as the truth's stepper does), so it has the walls and
    the scheme of the truth; each step the change of the analytic free-space model caused by
    the new parameters (and by structural changes) is added to it. The free-space model and
    ``M`` differ by what the walls did; that difference, read at each new reading, is stored
    with it as an offset so that the fit sees the walls too.
Structure
    One structural move every ``search_every`` steps (:mod:`.search`), so that no step
    stalls: add a source, turn a plume into an emitter or back, drop the weakest source, or
    restart v from the drift of the brightest source's fitted centre; kept when it lowers the
    BIC ``χ² + P ln N``.
Gate, blend, uncertainty (:mod:`.gate`)
    A source whose mass or position the fit leaves uncertain, or whose centre no reading came
    near, is doubted; where doubted sources dominate the model, and before any source exists,
    the map is the paper's reconstruction (a :class:`~fieldseek.estimation.paper.mapper.PaperMapper`
    state run inside this one, propagated with this mapper's θ and v). ``std`` is the fit's
    covariance pushed to the grid plus model-discrepancy terms; it is computed when read (the
    recorder reads it at its snapshots only).

The options are :class:`~.options.PlumeOptions` (the mapper is one, with the methods added)
and the state is :class:`~.state.PlumeMapState`; the helper modules take those two, never
the mapper.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fieldseek.estimation.bulk import bulk_readings
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.paper.mapper import PaperMapper
from fieldseek.estimation.plume.fit import (
    OFFSET_ROWS,
    Bounds,
    FitResult,
    History,
    Model,
    image_config,
    lm_fit,
    marginalise,
)
from fieldseek.estimation.plume.footprint import Footprint
from fieldseek.estimation.plume.gate import blend, mix, source_doubt, std_field
from fieldseek.estimation.plume.geometry import geometry, wind_identified
from fieldseek.estimation.plume.model import (
    KIND_EMITTER,
    KIND_PLUME,
    PARAMS_PER_SOURCE,
    field_kernel,
    predict_kernel,
    quadrature,
)
from fieldseek.estimation.plume.options import PlumeOptions
from fieldseek.estimation.plume.search import brightest, search
from fieldseek.estimation.plume.state import PlumeMapState
from fieldseek.field.grid import FloatArray, bilinear_kernel
from fieldseek.field.pde import STABILITY_SAFETY, FieldStepper
from fieldseek.field.stencil import coefficients, resolve_scheme

__all__ = ["PlumeMapState", "PlumeMapper"]

#: The history's buffer over twice the fit window at the start (it doubles when exceeded).
HISTORY_HEADROOM = 1.25
#: Rows of one step's readings reserved beyond that (a camera's blocks of a few robots).
ROWS_GUESS = 128
#: Relative change of θ, or change of v in grid spacings per step, that rebuilds the
#: steppers (a rebuild costs ~15 us; a stale θ or v would drift the map from the model).
STEPPER_REBUILD_THETA, STEPPER_REBUILD_WIND = 1e-6, 1e-8
#: Readings needed before the residuals' robust scale replaces the noise in the fit.
MIN_READINGS_FOR_SCALE = 40
#: Median absolute deviation to standard deviation, for Gaussian residuals.
MAD_TO_STD = 1.4826
#: A source whose doubt is below this is reported in ``sources``.
TRUST_DOUBT = 0.5


@dataclass(frozen=True)
class PlumeMapper(PlumeOptions):
    """Source-term estimation: fit a few plumes and emitters to the readings (window + prior).

    The mapper is its options (:class:`~.options.PlumeOptions`: every field, its range,
    unit and default) with the methods :meth:`init`, :meth:`update` and :meth:`forecast`
    added. Why each default is what it is: ``docs/plume.md``.

    Parameters
    ----------
    name : str
        The registered name ["plume"] (not an option).
    **options
        The fields of :class:`~.options.PlumeOptions`, checked against their ranges.
    """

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
        inner = PaperMapper(self.fill)
        paper = inner.init(self._paper_ctx(ctx, model), rng)
        # Twice the window (the rows before it are dropped when they fill half the buffer,
        # History.compact) plus a step's readings; the buffer doubles when exceeded.
        hist = History.allocate(int(HISTORY_HEADROOM * 2 * self.fit_window) + ROWS_GUESS)
        fit = FitResult(0.0, 0, np.zeros(0, dtype=np.int64))
        state = PlumeMapState(np.zeros(shape), np.zeros(shape), np.zeros(shape),
                              np.ones(shape), paper, model, fit, hist, np.zeros(0, bool),
                              stepper, np.zeros(shape), track=np.zeros((ctx.steps + 1, 3)),
                              quad=quadrature(self.quadrature_order),
                              footprint=Footprint.empty(shape, ctx.grid.spacing))
        state._std_fn = lambda st: std_field(self, st, ctx)
        state.inner = inner  # built once: its options are checked when it is made
        return state

    def _inner(self, state: PlumeMapState) -> PaperMapper:
        """The paper mapper run inside (made once per episode)."""
        if not isinstance(state.inner, PaperMapper):
            state.inner = PaperMapper(self.fill)
        return state.inner

    @staticmethod
    def _paper_ctx(ctx: MappingContext, model: Model) -> MappingContext:
        return dataclasses.replace(ctx, diffusion=model.theta, advection=model.v.copy())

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
        self._inner(state).update(state.paper, readings, ctx)
        model, h = state.model, ctx.dt / state.stepper.substeps
        geom = geometry(ctx, model, h)
        quad = state.quad
        self._store(state, readings, geom, ctx)
        marginalise(model, state.history, self.fit_window, geom, quad)
        before = model.copy()
        bounds = self._bounds(ctx)
        state.noise = self._noise_scale(state, readings.noise_std)
        state.identify = self._identified(state, ctx)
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
        self._inner(state).forecast(state.paper, ctx)
        state.t += ctx.dt
        state._std = None
        mix(state)
        return state

    # -- pieces of the step ---------------------------------------------------------------
    def _store(self, state: PlumeMapState, readings: Readings, geom: FloatArray,
               ctx: MappingContext) -> None:
        """Append this step's valid readings, with the walls' offsets, to the history.

        A camera's patches are stored as their 2 × 2 block means, weighted by the readings
        they stand for (exact for the bilinear prediction, :mod:`fieldseek.estimation.bulk`).
        """
        xy, values, weights, _ = bulk_readings(readings, float(ctx.grid.spacing))
        if values.size:
            offsets = self._offsets(state, xy, geom, state.quad, ctx)
            state.record(xy, state.t, values, offsets, weights)

    def _identified(self, state: PlumeMapState, ctx: MappingContext) -> tuple[str, ...]:
        """``ctx.identify`` once a source is trusted and the model explains every reading.

        θ and v must not bend to readings of a source the model lacks yet: with a residual
        beyond ``add_threshold`` times the fit's noise scale, none is identified.
        """
        res = state.fit.residuals
        explained = res.size == 0 or float(res.max()) <= self.add_threshold * state.noise
        return ctx.identify if (explained and state.trusted.any() and (
            state.fit.n >= MIN_READINGS_FOR_SCALE)) else ()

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
        if state.fit.weights.shape == res.shape:
            # A row standing for w readings has noise σ / √w: compared at one reading's scale.
            res = res * np.sqrt(state.fit.weights)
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
        configs = range(OFFSET_ROWS) if wind_identified(ctx) else (image_config(geom),)
        sign = -1.0 if ctx.boundary == "dirichlet" else 1.0
        out = np.empty((OFFSET_ROWS, m))
        free = np.empty(m)
        for c in configs:
            g = geom.copy()
            if wind_identified(ctx):
                g[3], g[4] = sign * (c & 1), sign * (c >> 1)
            predict_kernel(model.src, model.kinds, model.glob(), xs, ys, ts, g, quad[0],
                           quad[1], free, np.empty((0, 0)), False)
            out[c] = on_map - free
        if len(configs) == 1:
            out[:] = out[configs[0]]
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
        geom = geometry(ctx, after, h)
        geom[3:5] = np.where(geometry(ctx, before, h)[3:5] == 0.0, 0.0, geom[3:5])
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
    images of the walls (:func:`~.model.field_kernel`), and a release without them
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

