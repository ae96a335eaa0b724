"""Gate, blend and uncertainty of the ``plume`` mapper.

The gate
    Each source's uncertainty ``u = sd(log mass) + sd(position) / width`` (from the fit's
    covariance) sets its doubt, 0 below ``gate_low`` rising to 1 at ``gate_high``; a source
    no reading came within ``gate_seen`` widths of, or one the fit pushed onto Ω's edge, is
    doubted fully. The model's own checks (:mod:`.misfit`) raise it: readings whose
    residuals are far beyond their noise about a source (its shape is contradicted), an
    emitter whose growth since a reading last came near it is large.
The blend
    The paper's map replaces the model's in proportion to the doubted sources' share of the
    model field (``g = Σ d_s |F_s| / Σ |F_s|``, ``F_s`` the free-space field of source s:
    without its images, so that a source the fit pushed onto a wall still claims what it put
    into the map), and everywhere before any source exists.
Uncertainty
    ``std² = (1 − g)² (σ_param² + σ_disc² + σ_wall²) + (g (M − paper))² + σ_unseen²``: the
    covariance pushed to the grid by directional differences of the model field, a
    discrepancy ``discrepancy · M_max^(1-p) |M|^p`` growing relatively into the tails, a
    fraction ``wall_discrepancy`` of what the walls did to the map, and the σ of a source not
    yet found where no reading has ruled one out (:mod:`.unseen`).
"""

from __future__ import annotations

import math

import numpy as np

from fieldseek.estimation.mapper import MappingContext
from fieldseek.estimation.plume.geometry import geometry, model_field
from fieldseek.estimation.plume.misfit import growth_doubt, misfit_doubt
from fieldseek.estimation.plume.model import (
    KIND_EMITTER,
    PARAMS_PER_SOURCE,
    field_kernel,
)
from fieldseek.estimation.plume.options import PlumeOptions
from fieldseek.estimation.plume.state import PlumeMapState
from fieldseek.estimation.plume.unseen import unseen_std
from fieldseek.field.grid import FloatArray

__all__ = ["blend", "covariance", "mix", "source_doubt", "stale_weight", "std_field"]

#: Finite-difference step of ``std``'s directional derivatives, in standard deviations
#: along each column of the covariance's square root (small enough to be linear, large
#: enough for double precision: the model is smooth).
FD_STEP = 1e-3
#: Largest shift of any parameter in those differences (in its own units: domain units,
#: log w, concentration, log θ, domain units per unit time).
FD_MAX_SHIFT = 1e-3
#: Floor of the blend's denominator, relative to the largest model value (avoids 0/0).
BLEND_FLOOR = 1e-12
#: Ridge added to the normal matrix before inversion, relative to its largest diagonal.
COVARIANCE_RIDGE = 1e-12


def covariance(state: PlumeMapState) -> FloatArray:
    """Parameter covariance of the last fit, inflated by its reduced χ² (≥ 1), shape (P, P).

    Parameters
    ----------
    state : PlumeMapState
        Holds the fit.

    Returns
    -------
    ndarray, shape (P, P)
        In the units of the free parameters (inf where the normal matrix is singular).
    """
    fit = state.fit
    if fit.free.size == 0:
        return np.zeros((0, 0))
    dof = max(fit.n - fit.free.size, 1)
    scale = max(fit.chi2 / dof, 1.0)
    normal = fit.normal + np.diag(np.full(fit.free.size, COVARIANCE_RIDGE * max(
        float(np.diag(fit.normal).max()), 1.0)))
    try:
        cov = np.linalg.inv(normal)
    except np.linalg.LinAlgError:
        return np.full_like(normal, np.inf)
    return np.asarray(cov * scale)

def _source_uncertainty(state: PlumeMapState, s: int, cov: FloatArray,
                        where: dict[int, int], ctx: MappingContext,
                        gate_seen: float) -> float | None:
    """``sd(log mass) + sd(position) / width`` of source ``s``, None when it cannot be judged.

    None for a source whose parameters are not all fitted, of no mass, with an infinite
    variance, no reading within ``gate_seen`` widths of its centre, or on Ω's edge.
    """
    model = state.model
    base = PARAMS_PER_SOURCE * s
    if base + 3 not in where:
        return None
    ix, iy, iw, ia = (where[base + c] for c in range(4))
    span = max(state.t, ctx.dt) if model.kinds[s] == KIND_EMITTER else 0.0
    amount = model.src[s, 3] + model.src[s, 4] * span  # ∝ the mass over w²
    if amount <= 0.0:
        return None
    # var(log mass), mass ∝ (A + R t) w²: d/dA = 1/(A+Rt), d/dR = t/(A+Rt), d/dlog w = 2.
    idx, grad = [ia, iw], [1.0 / amount, 2.0]
    if span and base + 4 in where:
        idx.append(where[base + 4])
        grad.append(span / amount)
    var_mass = float(np.asarray(grad) @ cov[np.ix_(idx, idx)] @ np.asarray(grad))
    pos_var = float(np.linalg.eigvalsh(cov[np.ix_([ix, iy], [ix, iy])]).max())
    w2 = math.exp(2.0 * model.src[s, 2])
    foot = state.footprint
    d2 = (foot.distance2(model.src[s], int(model.kinds[s]), model.theta, model.v, state.t,
                         gate_seen)[0] if foot is not None else np.zeros(0))
    seen = float(d2.min()) if d2.size else math.inf
    on_bound = bool(np.any(model.src[s, :2] <= 0.0) or np.any(
        model.src[s, :2] >= np.asarray(ctx.grid.extent)))
    if not (math.isfinite(var_mass) and math.isfinite(pos_var)) or (
            seen > gate_seen ** 2) or on_bound:
        return None
    s_now = math.sqrt(w2 + 2.0 * model.theta * (state.t if span == 0.0 else 0.0))
    return math.sqrt(max(var_mass, 0.0)) + math.sqrt(max(pos_var, 0.0)) / s_now


def source_doubt(opts: PlumeOptions, state: PlumeMapState, ctx: MappingContext) -> FloatArray:
    """Doubt per source in [0, 1]: 0 when its mass and position are well determined.

    The uncertainty of a source is ``u = sd(log mass) + sd(position) / width``, the
    relative L1 change of its field under one standard deviation of the fit; the doubt
    rises linearly from 0 at ``gate_low`` to 1 at ``gate_high``. A source no reading came
    within ``gate_seen`` widths of (only its tail was seen), or one the fit pushed onto the
    edge of Ω, is doubted fully. The misfit tests (:mod:`.misfit`) can only raise it.

    Parameters
    ----------
    opts : PlumeOptions
        The gate's thresholds, ``search_every`` and the misfit tests' ``checks``.
    state : PlumeMapState
        The model, its fit and the readings; its ``checked`` is refreshed on the search's
        steps.
    ctx : MappingContext
        Grid, dt and the readings' noise.

    Returns
    -------
    ndarray, shape (S,)
        The doubt of each source (1 for one that cannot be judged).
    """
    model, fit = state.model, state.fit
    doubt = np.ones(model.count)
    if model.count == 0 or fit.free.size == 0 or state.history.n == 0:
        return doubt
    cov = covariance(state)
    where = {int(c): i for i, c in enumerate(fit.free)}
    for s in range(model.count):
        u = _source_uncertainty(state, s, cov, where, ctx, opts.gate_seen)
        if u is not None:
            doubt[s] = min(max((u - opts.gate_low) / (opts.gate_high - opts.gate_low), 0.0),
                           1.0)
    # The model's own checks: readings that contradict a source's shape, an emitter's
    # growth that no reading has seen (refreshed with the structure: they move slowly).
    if state.checked.shape != doubt.shape or state.step % opts.search_every == 0:
        state.checked = np.maximum(misfit_doubt(opts.checks, state, ctx.noise_std),
                                   growth_doubt(opts.checks, state))
    np.maximum(doubt, state.checked, out=doubt)
    return doubt


def _doubted_share(state: PlumeMapState, ctx: MappingContext,
                   quad: tuple[FloatArray, FloatArray], h: float) -> None:
    """``state.doubt = Σ d_s |F_s| / Σ |F_s|`` over the sources' free-space fields."""
    model, doubt = state.model, state.source_doubt
    total = np.zeros(ctx.grid.shape)
    doubted = np.zeros(ctx.grid.shape)
    # Shares of the free-space fields: a source the fit pushed onto a Dirichlet wall has
    # no field with its images, yet the map still holds what it put there before.
    geom = geometry(ctx, model, h)
    geom[3:5] = 0.0
    one = np.empty(ctx.grid.shape)
    for s in range(model.count):
        one[:] = 0.0
        field_kernel(model.src, model.kinds, model.glob(), state.t, geom, quad[0],
                     quad[1], np.arange(model.count) == s, 1.0, one)
        np.abs(one, out=one)
        total += one
        if doubt[s] > 0.0:
            doubted += doubt[s] * one
    floor = BLEND_FLOOR * max(float(total.max()), 1e-300)
    np.divide(doubted, total + floor, out=state.doubt)


def blend(opts: PlumeOptions, state: PlumeMapState, ctx: MappingContext,
          quad: tuple[FloatArray, FloatArray], h: float) -> None:
    """Set the paper's weight g: 1 without sources, else the doubt-weighted share.

    Where the map holds mass the model does not explain (:func:`stale_weight`, refreshed
    on the search's steps) the weight is raised to that; ``mean`` is then mixed.

    Parameters
    ----------
    opts : PlumeOptions
        ``search_every`` and the stale test's thresholds (``checks``).
    state : PlumeMapState
        Its ``doubt``, ``stale`` and ``mean`` are set in place.
    ctx : MappingContext
        Grid and walls.
    quad : tuple of ndarray
        Quadrature of [0, 1] for the emitters.
    h : float
        The emission substep, time units.
    """
    model = state.model
    if model.count == 0:
        state.doubt[:] = 1.0
    elif not state.source_doubt.any():
        state.doubt[:] = 0.0
    else:
        _doubted_share(state, ctx, quad, h)
    if model.count:
        if state.stale is None or state.step % opts.search_every == 0:
            state.stale = stale_weight(opts, state, ctx, quad, h)
        np.maximum(state.doubt, state.stale, out=state.doubt)
    mix(state)


def stale_weight(opts: PlumeOptions, state: PlumeMapState, ctx: MappingContext,
                 quad: tuple[FloatArray, FloatArray], h: float) -> FloatArray:
    """The paper's weight where the map holds mass the current model does not explain.

    The map M is the stepper's evolution of every change of the model; it should equal the
    analytic model F with images (exact without wind; with wind there are none and the
    check is skipped, M − F being what the walls did). Where
    ``|M − F| / max(|M|, |F|)`` exceeds ``checks.stale_low`` the map carries a history the
    fit no longer stands behind, and the weight rises to 1 at ``checks.stale_high``.

    Parameters
    ----------
    opts : PlumeOptions
        ``checks`` holds the thresholds.
    state : PlumeMapState
        The model and its map.
    ctx : MappingContext
        Grid and walls.
    quad : tuple of ndarray
        Quadrature of [0, 1] for the emitters.
    h : float
        The emission substep, time units.

    Returns
    -------
    ndarray, shape (nx, ny)
        Weight in [0, 1].
    """
    gate = opts.checks
    geom = geometry(ctx, state.model, h)
    if geom[3] == 0.0 or geom[4] == 0.0:
        # Without images on an axis (wind) M − F is the walls' effect, not a stale history.
        return np.zeros(ctx.grid.shape)
    field = model_field(state.model, ctx, state.t, quad, h)
    level = np.maximum(np.abs(state.model_map), np.abs(field))
    floor = gate.stale_floor * max(float(level.max()), 1e-300)
    rel = np.abs(state.model_map - field) / (level + floor)
    return np.asarray(np.clip((rel - gate.stale_low) / (gate.stale_high - gate.stale_low),
                              0.0, 1.0))


def mix(state: PlumeMapState) -> None:
    """``mean = (1 − g) M + g · paper``, in place (g the blend weight field)."""
    g = state.doubt
    np.multiply(1.0 - g, state.model_map, out=state.mean)
    state.mean += g * state.paper.mean


def _discrepancy_var(opts: PlumeOptions, state: PlumeMapState) -> FloatArray:
    """σ_disc²: relative where the map is high, growing relatively into the tails."""
    # Where the continuous model's tails and the discrete truth's part.
    level = np.abs(state.model_map)
    peak = float(level.max())
    return ((opts.discrepancy * peak ** (1.0 - opts.discrepancy_power)
             * level ** opts.discrepancy_power) ** 2 if peak > 0.0 else np.zeros_like(level))


def _wall_var(opts: PlumeOptions, state: PlumeMapState, ctx: MappingContext,
              h: float) -> FloatArray:
    """σ_wall²: a fraction of what the walls did to the map (free-space model minus map)."""
    # Uncertain in part, as a source's wall history before it was found is not in the map.
    model, quad = state.model, state.quad
    free = np.zeros(ctx.grid.shape)
    geom = geometry(ctx, model, h)
    geom[3:5] = 0.0
    field_kernel(model.src, model.kinds, model.glob(), state.t, geom, quad[0],
                 quad[1], np.ones(model.count, dtype=bool), 1.0, free)
    return np.asarray((opts.wall_discrepancy * (free - state.model_map)) ** 2)


def _parameter_var(state: PlumeMapState, ctx: MappingContext, h: float,
                   cov: FloatArray, var: FloatArray) -> None:
    """Add σ_param² = Σ_c (J L_c)², L Lᵀ = cov, to ``var``: one difference per column."""
    model, fit, quad = state.model, state.fit, state.quad
    evals, evecs = np.linalg.eigh(0.5 * (cov + cov.T))
    lower = evecs * np.sqrt(np.maximum(evals, 0.0))[None, :]
    base_vec = model.vector()
    geom = geometry(ctx, model, h)
    use = np.ones(model.count, dtype=bool)
    diff = np.empty(ctx.grid.shape)
    shifted = model.copy()
    for c in range(lower.shape[1]):
        # The step along the column, shortened where the column is long (a poorly
        # determined parameter): the difference stays a derivative.
        eps = FD_STEP / max(1.0, float(np.abs(lower[:, c]).max()) / FD_MAX_SHIFT)
        vec = base_vec.copy()
        vec[fit.free] += eps * lower[:, c]
        shifted.set_vector(vec)
        diff[:] = 0.0
        field_kernel(shifted.src, shifted.kinds, shifted.glob(), state.t, geom,
                     quad[0], quad[1], use, 1.0 / eps, diff)
        field_kernel(model.src, model.kinds, model.glob(), state.t, geom,
                     quad[0], quad[1], use, -1.0 / eps, diff)
        var += diff * diff


def std_field(opts: PlumeOptions, state: PlumeMapState, ctx: MappingContext) -> FloatArray:
    """σ of ``mean``: parameter covariance on the grid, discrepancy, blend disagreement.

    Parameters
    ----------
    opts : PlumeOptions
        The discrepancy terms and ``checks.unseen_every``.
    state : PlumeMapState
        The model, its fit, the maps and the blend weight; its σ of sources not yet found
        (``unseen``, ``unseen_mean``) is refreshed every ``checks.unseen_every`` steps.
    ctx : MappingContext
        Grid and walls.

    Returns
    -------
    ndarray, shape (nx, ny)
        Standard deviation of ``state.mean``, concentration units.
    """
    var = _discrepancy_var(opts, state)
    model, fit = state.model, state.fit
    h = ctx.dt / state.stepper.substeps
    if model.count and opts.wall_discrepancy:
        var += _wall_var(opts, state, ctx, h)
    if fit.free.size and model.count:
        cov = covariance(state)
        if np.all(np.isfinite(cov)):
            _parameter_var(state, ctx, h, cov, var)
    var = (1.0 - state.doubt) ** 2 * var + (state.doubt * (
        state.model_map - state.paper.mean)) ** 2
    if state.unseen is None or state.step - state.unseen_step >= opts.checks.unseen_every:
        (state.unseen, state.unseen_mean), state.unseen_step = (unseen_std(opts, state, ctx),
                                                                 state.step)
    var += state.unseen ** 2
    return np.asarray(np.sqrt(var))
