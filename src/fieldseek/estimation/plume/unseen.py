"""σ of a source the ``plume`` mapper has not found: where one could still hide.

A source's σ says nothing of a plume the team never met. This term is a prior for one: a
plume of the current scale (peak ``a``: the map's peak, at least what the noise lets a reading
detect; width ``s``: the widest trusted source now, else a new source's width grown by
diffusion) is seen by a reading within its detection range ``d = s √(2 ln(a / (k σ_n)))``,
where it exceeds ``k`` noise standard deviations. A node within ``d`` of a reading (taken
where that reading would see a drifting plume now: its position moved by ``v (t − t_i)``) is
ruled out as a hidden plume's centre; a reading the model does not explain (residual beyond
``k σ_n``) rules nothing out.

Hidden sources are taken as a Poisson process of density ``λ = (K + unseen_prior) / |Ω|`` (K
the trusted sources: the team's own measure of how crowded Ω is, plus a prior count) on the
nodes ``U`` not ruled out, each a plume ``f(r) = a exp(−r² / 2 s²)``. By Campbell's theorem
the variance they add at a node x is ``λ ∫_U f(x − c)² dc``:

    σ_unseen² = λ a² π s² (G * 1_U)(x),

``G`` the normalised Gaussian of standard deviation ``s / √2``: ``a √(λ π s²)`` deep inside
``U``, falling off as ``exp(−D² / 2 s²)`` at a distance D from it, and zero once every node
is ruled out. It shrinks as the team sweeps Ω. Where it is below ``unseen_floor`` noise
standard deviations it is dropped: the readings near such a node cannot tell a hidden tail
that small from their noise, and the map cannot be held to it. A distance transform and a
Gaussian filter of the grid; the term is recomputed every ``unseen_every`` steps (the
ruled-out region changes slowly) and kept on the state between.

The same process has the mean ``μ_unseen = λ a 2π s² (G_s * 1_U)(x)`` (``G_s`` of standard
deviation ``s``), which the map leaves out (it is zero where nothing was found). A hidden plume
is rare and positive, so the error it makes at a node is |X| = X, of expectation μ_unseen, far
below the Gaussian √(2/π) σ_unseen when λ ∫ is small: the expected mapping error takes μ for
this share (:func:`unseen_std` returns both).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from fieldseek.estimation.mapper import MappingContext
from fieldseek.estimation.plume.model import KIND_PLUME
from fieldseek.estimation.plume.options import PlumeOptions
from fieldseek.estimation.plume.state import PlumeMapState
from fieldseek.field.grid import FloatArray

__all__ = ["scale_plume", "unseen_std"]


def scale_plume(opts: PlumeOptions, state: PlumeMapState,
                ctx: MappingContext) -> tuple[float, float]:
    """Peak and width of the plume a hidden source is assumed to be.

    Parameters
    ----------
    opts : PlumeOptions
        ``initial_width`` and the detection threshold ``checks.unseen_sigmas``.
    state : PlumeMapState
        The map, the model and which sources are trusted.
    ctx : MappingContext
        The readings' noise.

    Returns
    -------
    peak : float
        Concentration units: the map's peak, at least ``k σ_n``.
    width : float
        Domain units: the widest trusted source now, else ``initial_width`` grown by
        diffusion to the map's time.
    """
    model = state.model
    floor = opts.checks.unseen_sigmas * ctx.noise_std
    peak = max(float(np.max(np.abs(state.mean))), floor)
    w2 = np.exp(2.0 * model.src[:, 2])
    age = np.where(model.kinds == KIND_PLUME, state.t, 0.0)
    now = np.sqrt(w2 + 2.0 * model.theta * age)
    trusted = state.trusted if state.trusted.shape == now.shape else np.zeros(now.shape, bool)
    if trusted.any():
        width = float(now[trusted].max())
    else:
        width = math.sqrt(opts.initial_width ** 2 + 2.0 * model.theta * state.t)
    return peak, width


def unseen_std(opts: PlumeOptions, state: PlumeMapState,
               ctx: MappingContext) -> tuple[FloatArray, FloatArray]:
    """The σ and the mean of sources not yet found, per node, each of shape (nx, ny).

    Parameters
    ----------
    opts : PlumeOptions
        ``checks.unseen_sigmas``, ``checks.unseen_prior``, ``initial_width``.
    state : PlumeMapState
        Its footprint and fit window, the fit's residuals, the model's wind, the map.
    ctx : MappingContext
        Grid and noise.

    Returns
    -------
    std : ndarray, shape (nx, ny)
        Concentration units: the Poisson shot-noise σ of hidden plumes centred on the nodes
        no reading has ruled out.
    mean : ndarray, shape (nx, ny)
        Concentration units: their expected concentration (zero where ``std`` is dropped).
    """
    gate, grid = opts.checks, ctx.grid
    peak, width = scale_plume(opts, state, ctx)
    k_noise = gate.unseen_sigmas * ctx.noise_std
    detect = width * math.sqrt(2.0 * math.log(peak / k_noise)) if peak > k_noise else 0.0
    hist, foot = state.history, state.footprint
    # Ruled out: where a reading was (moved by the wind since), unless the model does not
    # explain it: the fit's window has residuals; a node last read before the window is
    # taken as explained (the prior holds those readings).
    start = float(hist.window(2)[0]) if hist.size else state.t
    before = (np.isfinite(foot.time) & (foot.time < start) if foot is not None
              else np.zeros(grid.shape, dtype=bool))
    xs = np.concatenate([foot.x[before] if foot is not None else np.zeros(0), hist.window(0)])
    ys = np.concatenate([foot.y[before] if foot is not None else np.zeros(0), hist.window(1)])
    ts = np.concatenate([foot.time[before] if foot is not None else np.zeros(0),
                         hist.window(2)])
    res = state.fit.residuals
    rules = np.ones(xs.size, dtype=bool)
    if res.size == hist.size:
        rules[xs.size - hist.size:] = np.abs(res) <= k_noise
    hit = np.zeros(grid.shape, dtype=bool)
    if xs.size:
        lag = state.t - ts
        i = np.rint((xs + state.model.v[0] * lag) / grid.spacing).astype(np.int64)
        j = np.rint((ys + state.model.v[1] * lag) / grid.spacing).astype(np.int64)
        inside = rules & (i >= 0) & (i < grid.nx) & (j >= 0) & (j < grid.ny)
        hit[i[inside], j[inside]] = True
    if hit.any():
        open_ = ndimage.distance_transform_edt(~hit, sampling=grid.spacing) > detect
    else:
        open_ = np.ones(grid.shape, dtype=bool)
    if not open_.any():
        return np.zeros(grid.shape), np.zeros(grid.shape)
    trusted = int(np.count_nonzero(state.trusted))
    area = float(grid.extent[0] * grid.extent[1])
    density = (trusted + gate.unseen_prior) / area
    reach = ndimage.gaussian_filter(open_.astype(np.float64),
                                    sigma=width / (math.sqrt(2.0) * grid.spacing),
                                    mode="constant", cval=0.0)
    std = np.sqrt(density * peak * peak * math.pi * width * width * np.maximum(reach, 0.0))
    spread = ndimage.gaussian_filter(open_.astype(np.float64), sigma=width / grid.spacing,
                                     mode="constant", cval=0.0)
    mean = density * peak * 2.0 * math.pi * width * width * np.maximum(spread, 0.0)
    # Below the readings' noise a hidden plume's share is nothing the map can be held to
    # (nor the readings refute); there the model's own σ speaks.
    faint = std < gate.unseen_floor * ctx.noise_std
    std[faint] = 0.0
    mean[faint] = 0.0
    return np.asarray(std), np.asarray(mean)
