"""Structural search of the ``plume`` mapper: one move per ``search_every`` steps.

A move proposes a changed model, which gets ``search_iterations`` Levenberg–Marquardt
iterations on every reading; it is kept when its BIC is lower by ``bic_margin`` (a simpler
model: when it is lower at all). The moves:

``add``
    A new plume at a source the planner declared that the model lacks, else at the reading
    the model explains worst (offered only when that residual exceeds ``add_threshold``
    times the readings' noise σ, not the fit's noise scale, which a misfit inflates).
``emit``
    A plume becomes an emitter (half its peak kept, half turned into a release), or an
    emitter whose release vanished becomes a plume.
``drop``
    The source of the least mass is removed.
``wind``
    When v is identified: restart the fitted components of v from the drift of the
    brightest source's fitted centre (the centre follows the readings whatever v is, so its
    drift is the wind; v is multimodal when a plume was seen in separate time windows).
``calm``
    When v is identified, the test of "no wind" on one axis against "wind" (the axes take
    turns): a fitted component is held at exactly zero, or a held one is freed (from zero).
    Like K, the number of wind parameters is chosen by the BIC: a component the data do not
    need costs its noise in the map (a fitted v is never exactly zero, and while it is
    fitted the walls on its axis cannot be images). The fit's Wald and score statistics
    (:func:`calm_candidates`) offer the move only where the BIC could accept it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.plume.fit import Bounds, Model, lm_fit
from fieldseek.estimation.plume.model import KIND_EMITTER, KIND_PLUME
from fieldseek.estimation.plume.options import PlumeOptions
from fieldseek.estimation.plume.state import PlumeMapState
from fieldseek.field.grid import FloatArray

__all__ = ["brightest", "calm_candidates", "propose_add", "propose_calm", "propose_drop",
           "propose_emit", "propose_wind", "search", "track_drift", "undeclared"]

#: A wind restart needs this many track points spanning this many steps (a drift over a
#: few steps is the fit settling, not the wind).
MIN_TRACK_POINTS, MIN_TRACK_STEPS = 10, 20
#: Damping a proposal's fit starts from (its new parameters are far from converged).
PROPOSAL_DAMPING = 1e-2


def brightest(model: Model) -> int:
    """Index of the source of the largest initial mass (∝ A w²)."""
    return int(np.argmax(model.src[:, 3] * np.exp(2.0 * model.src[:, 2])))


def search(opts: PlumeOptions, state: PlumeMapState, readings: Readings, ctx: MappingContext,
           bounds: Bounds, geom: FloatArray, quad: tuple[FloatArray, FloatArray]) -> None:
    """Try one structural move and keep it when it lowers the BIC enough.

    Parameters
    ----------
    opts : PlumeOptions
        The mapper's options.
    state : PlumeMapState
        Its model and fit are replaced when the move is kept.
    readings : Readings
        This step's readings.
    ctx : MappingContext
        Static facts of the episode.
    bounds : Bounds
        Box constraints of the fit.
    geom : ndarray, shape (10,)
        Grid and wall geometry of the kernels.
    quad : tuple of ndarray
        Quadrature of [0, 1] for the emitters.
    """
    move, trial = _proposal(opts, state, readings, ctx)
    if trial is None:
        return
    iterations = opts.add_iterations if move == "add" else opts.search_iterations
    fit = lm_fit(trial, state.history, state.noise, state.identify, bounds, geom,
                 quad, iterations)
    simpler = fit.free.size < state.fit.free.size
    if fit.bic < state.fit.bic - (0.0 if simpler else opts.bic_margin):
        state.model.src, state.model.kinds = trial.src, trial.kinds
        state.model.prior = trial.prior
        state.model.theta, state.model.v[:] = trial.theta, trial.v
        state.model.damping, state.model.wind_free = trial.damping, trial.wind_free
        state.fit = fit


def _proposal(opts: PlumeOptions, state: PlumeMapState, readings: Readings,
              ctx: MappingContext) -> tuple[str, Model | None]:
    """The move of this search and its proposed model (``("", None)`` when none applies).

    While the readings show something unexplained every other search is an *add*; the
    other moves take the remaining turns in order.
    """
    model, res = state.model, state.fit.residuals
    # The readings' own noise, not the fit's scale: a model that merges two plumes into one
    # wide one inflates that scale until no residual stands out (the misfit test's reason).
    misfit = res.size > 0 and float(res.max()) > opts.add_threshold * readings.noise_std
    wants_add = model.count < opts.max_sources and (
        misfit or undeclared(state, readings) is not None)
    wind = "advection" in state.identify
    toggle = calm_candidates(state, ctx, opts.bic_margin) if wind else []
    others = (["emit", "drop"] + (["wind"] if wind and model.wind_free.any() else [])
              + (["calm"] if toggle else []) if model.count else [])
    turn = state.step // opts.search_every
    if wants_add and (turn % 2 == 0 or not others):
        return "add", propose_add(opts, state, readings, ctx)
    if not others:
        return "", None
    pick = turn // 2 if wants_add else turn
    move = others[pick % len(others)]
    if move == "calm":
        return move, propose_calm(state, toggle[(pick // len(others)) % len(toggle)])
    return move, PROPOSALS[move](opts, state, readings, ctx)


def undeclared(state: PlumeMapState, readings: Readings) -> FloatArray | None:
    """A source the planner declared that no model source is within a width of.

    Parameters
    ----------
    state : PlumeMapState
        The model (and which declarations were offered already).
    readings : Readings
        Carries the declared sources, shape (S, 2), domain units.

    Returns
    -------
    ndarray, shape (2,), or None
        The first such declaration not offered yet, domain units.
    """
    model = state.model
    now = model.src[:, :2] + np.where(model.kinds[:, None] == KIND_PLUME,
                                      state.t * model.v[None, :], 0.0)
    widths = np.exp(model.src[:, 2])
    for i in range(state.declared_tried, readings.declared.shape[0]):
        p = readings.declared[i]
        if model.count == 0 or np.min(np.hypot(*(now - p).T) / widths) > 1.0:
            return np.asarray(p, dtype=np.float64)
    return None


def propose_add(opts: PlumeOptions, state: PlumeMapState, readings: Readings,
                ctx: MappingContext) -> Model | None:
    """Add a plume at an undeclared source or at the worst-explained reading.

    Parameters
    ----------
    opts : PlumeOptions
        The mapper's options.
    state : PlumeMapState
        The current model, fit, history and track (not modified).
    readings : Readings
        This step's readings (their declared sources and filter value).
    ctx : MappingContext
        Static facts of the episode.

    Returns
    -------
    Model or None
        The proposed model, None when the move does not apply.
    """
    model, hist = state.model, state.history
    if model.count >= opts.max_sources or hist.n == 0:
        return None
    res = state.fit.residuals
    pos, value, t_seen = None, 0.0, state.t
    declared = undeclared(state, readings)
    if declared is not None:
        pos, value = declared, float(readings.filter_mean[0])
        state.declared_tried = readings.declared.shape[0]  # each declaration tried once
    elif res.size == hist.size and res.size:
        worst = int(np.argmax(res))  # of the fit's window (the recent readings)
        pos = np.array([hist.window(0)[worst], hist.window(1)[worst]])
        value, t_seen = float(res[worst]), float(hist.window(2)[worst])
    else:
        return None
    pos = pos - t_seen * model.v
    w0 = opts.initial_width
    amp = max(value, 0.0) * (w0 * w0 + 2.0 * model.theta * t_seen) / (w0 * w0)
    trial = model.copy()
    trial.append_source(np.array([pos[0], pos[1], math.log(w0), amp, 0.0]), KIND_PLUME)
    trial.damping = PROPOSAL_DAMPING
    return trial


def propose_emit(opts: PlumeOptions, state: PlumeMapState, readings: Readings,
                 ctx: MappingContext) -> Model | None:
    """Turn a plume into an emitter, or an emitter whose release vanished into a plume.

    Parameters
    ----------
    opts : PlumeOptions
        The mapper's options.
    state : PlumeMapState
        The current model, fit, history and track (not modified).
    readings : Readings
        This step's readings (their declared sources and filter value).
    ctx : MappingContext
        Static facts of the episode.

    Returns
    -------
    Model or None
        The proposed model, None when the move does not apply.
    """
    model = state.model
    s = (state.step // opts.search_every) % model.count
    trial = model.copy()
    if model.kinds[s] == KIND_EMITTER:
        trial.kinds[s] = KIND_PLUME
        trial.src[s, 4] = 0.0
        return trial
    trial.kinds[s] = KIND_EMITTER
    # Start with a release that keeps today's peak: A w²/s² ≈ R ∫ w²/s² dτ.
    w2 = math.exp(2.0 * model.src[s, 2])
    span = max(state.t, ctx.dt)
    trial.src[s, 4] = 0.5 * model.src[s, 3] * w2 / (w2 + 2.0 * model.theta * span) / span
    trial.src[s, 3] *= 0.5
    return trial


def propose_drop(opts: PlumeOptions, state: PlumeMapState, readings: Readings,
                 ctx: MappingContext) -> Model | None:
    """Remove the source of the least mass.

    Parameters
    ----------
    opts : PlumeOptions
        The mapper's options.
    state : PlumeMapState
        The current model, fit, history and track (not modified).
    readings : Readings
        This step's readings (their declared sources and filter value).
    ctx : MappingContext
        Static facts of the episode.

    Returns
    -------
    Model or None
        The proposed model, None when the move does not apply.
    """
    model = state.model
    if model.count == 0:
        return None
    mass = (model.src[:, 3] + model.src[:, 4] * max(state.t, ctx.dt)) * np.exp(
        2.0 * model.src[:, 2])
    trial = model.copy()
    trial.remove_source(int(np.argmin(mass)))
    return trial


def propose_wind(opts: PlumeOptions, state: PlumeMapState, readings: Readings,
                 ctx: MappingContext) -> Model | None:
    """Restart v from the drift of the brightest source's tracked centre.

    Parameters
    ----------
    opts : PlumeOptions
        The mapper's options.
    state : PlumeMapState
        The current model, fit, history and track (not modified).
    readings : Readings
        This step's readings (their declared sources and filter value).
    ctx : MappingContext
        Static facts of the episode.

    Returns
    -------
    Model or None
        The proposed model, None when the move does not apply.
    """
    model = state.model
    drift = track_drift(state, ctx)
    if drift is None or not model.wind_free.any():
        return None
    trial = model.copy()
    # The fitted centre follows the readings whatever v is: its drift is the wind (on the
    # axes whose wind is fitted; a held component stays zero).
    trial.v = np.where(model.wind_free, np.clip(drift, -opts.max_wind, opts.max_wind), 0.0)
    plume = trial.kinds == KIND_PLUME
    # Keep each plume where it is now (p + v t unchanged); the tracked one where its
    # track's line puts it now.
    trial.src[plume, :2] += state.t * (model.v - trial.v)[None, :]
    s = brightest(model)
    if model.kinds[s] == KIND_PLUME:
        tr = state.track[: state.track_n]
        now = tr[:, 1:].mean(axis=0) + drift * (state.t - tr[:, 0].mean())
        trial.src[s, :2] = np.where(model.wind_free, now - state.t * trial.v,
                                    trial.src[s, :2])
    trial.damping = PROPOSAL_DAMPING
    return trial


def track_drift(state: PlumeMapState, ctx: MappingContext) -> FloatArray | None:
    """Least-squares velocity of the brightest source's tracked centre.

    Parameters
    ----------
    state : PlumeMapState
        Its track ``[t, x, y]`` rows.
    ctx : MappingContext
        Supplies dt.

    Returns
    -------
    ndarray, shape (2,), or None
        Domain units per unit time; None while the track is too short.
    """
    n = state.track_n
    if n < MIN_TRACK_POINTS:
        return None
    tr = state.track[:n]
    if float(np.ptp(tr[:, 0])) < MIN_TRACK_STEPS * ctx.dt:
        return None
    lag = tr[:, 0] - tr[:, 0].mean()
    return np.asarray((lag @ (tr[:, 1:] - tr[:, 1:].mean(axis=0))) / float(lag @ lag))


def calm_candidates(state: PlumeMapState, ctx: MappingContext,
                    bic_margin: float) -> list[int]:
    """The wind axes whose toggle (held at zero ↔ fitted) the BIC could accept.

    The fit's linearised test statistics (:attr:`FitResult.wind_test`) screen the calm move
    so that it does not take the search's turns where its answer is known: holding a
    fitted component is offered while its Wald statistic is below ``ln N`` (the χ² the
    BIC forgives one parameter: a wind the data need is never offered for calm), freeing a
    held one once its score statistic exceeds ``ln N + bic_margin`` (what a move adding a
    parameter must gain).

    Parameters
    ----------
    state : PlumeMapState
        The model and its last fit.
    ctx : MappingContext
        The step budget, dt and grid spacing.
    bic_margin : float
        The search's margin for a move adding parameters, χ² units.

    Returns
    -------
    list of int
        Axes (0 for x, 1 for y) to offer.
    """
    fit, free = state.fit, state.model.wind_free
    penalty = math.log(max(fit.n, 2))
    # Calm is judged once the readings resolve the wind to what matters for the map: one
    # standard deviation would move a plume by less than a grid spacing over the episode.
    # Before that a small fitted v says only that the wind is not found yet.
    resolved = fit.wind_std * (ctx.steps * ctx.dt) < ctx.grid.spacing
    return [a for a in range(2) if (free[a] and resolved[a] and fit.wind_test[a] < penalty)
            or (not free[a] and fit.wind_test[a] > penalty + bic_margin)]


def propose_calm(state: PlumeMapState, axis: int) -> Model:
    """Hold the wind on ``axis`` at zero, or free a held one.

    The plumes are kept where they are now (``p + v t`` unchanged), so the proposal changes
    only the hypothesis about the wind, not today's field. A freed component starts at
    zero, where the score test that offered it was taken; the fit moves it (the tracked
    centre's drift is no guide on a held axis: with the wind held there, the fitted centre
    moves only as the plume's fitted start does).

    Parameters
    ----------
    state : PlumeMapState
        The current model (not modified).
    axis : int
        0 for v_x, 1 for v_y.

    Returns
    -------
    Model
        The proposed model.
    """
    model = state.model
    trial = model.copy()
    trial.v[axis] = 0.0
    trial.wind_free[axis] = not model.wind_free[axis]
    plume = trial.kinds == KIND_PLUME
    trial.src[plume, axis] += state.t * model.v[axis]
    trial.damping = PROPOSAL_DAMPING
    return trial


#: The moves by name.
PROPOSALS: dict[str, Callable[[PlumeOptions, PlumeMapState, Readings, MappingContext],
                              Model | None]] = {
    "add": propose_add, "emit": propose_emit, "drop": propose_drop, "wind": propose_wind}
