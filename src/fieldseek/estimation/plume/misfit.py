"""Misfit tests of the ``plume`` mapper: do the readings contradict a source's shape.

The covariance gate of :mod:`.gate` asks whether a source's parameters are well determined
*within* the model; these tests ask whether the model itself holds there.

Shape
    Each reading is attributed to the source whose centre (at the reading's time, in that
    source's current widths) is nearest, when it lies within ``misfit_radius`` widths. A
    source's reduced χ² is the mean squared residual of its readings over the readings'
    *nominal* noise (the fit's own scale grows with the misfit and would hide it). Under the
    model it is ≈ 1; a shape the model cannot express (a ring, a plateau, a streak,
    footprint readings taken as point readings) leaves it well above (values measured:
    ``docs/plume.md``).
Growth
    An emitter's mass grows by its release; the model extrapolates that growth from the last
    time a reading came near it. Its doubt is the mass it gained since, relative to its mass
    then: a plume the fit turned into an emitter, seen only early, invents mass where no
    reading can refute it.

Both give a doubt in [0, 1] per source that :func:`~.gate.source_doubt` combines with its
own (the largest wins). The thresholds are :class:`~.options.GateOptions`.
"""

from __future__ import annotations

import numpy as np

from fieldseek.estimation.plume.fit import WEIGHT_ROW
from fieldseek.estimation.plume.model import KIND_EMITTER, KIND_PLUME
from fieldseek.estimation.plume.options import GateOptions
from fieldseek.estimation.plume.state import PlumeMapState
from fieldseek.field.grid import FloatArray

__all__ = ["attribute", "growth_doubt", "misfit_doubt", "source_misfit"]

#: Floor of an emitter's mass when it was last seen (a division guard, mass units / w²).
MASS_FLOOR = 1e-300


def _ramp(x: FloatArray, low: float, high: float) -> FloatArray:
    return np.asarray(np.clip((x - low) / (high - low), 0.0, 1.0))


def _distances(state: PlumeMapState, window: bool = False) -> FloatArray:
    """Squared distance of every reading to every source's centre, in widths, shape (S, n).

    A plume's centre drifts with v; an emitter's field spans the segment from its release
    point to where the wind carried its first puff, so its distance is to that segment.
    With ``window`` only the fit's window's readings (those with residuals), shape
    (S, n − start).
    """
    model, hist = state.model, state.history
    rows = hist.window if window else hist.column
    x, y, t = rows(0), rows(1), rows(2)
    src = model.src
    s2 = np.exp(2.0 * src[:, 2])[:, None] + 2.0 * model.theta * t[None, :]
    px, py = src[:, 0:1], src[:, 1:2]
    vx, vy = model.v
    plume = (model.kinds == KIND_PLUME)[:, None]
    # Plume: the point p + v t. Emitter: the nearest point of p + v [0, t].
    speed2 = vx * vx + vy * vy
    along = (((x[None, :] - px) * vx + (y[None, :] - py) * vy) / speed2
             if speed2 > 0.0 else np.zeros((src.shape[0], t.size)))
    tau = np.where(plume, t[None, :], np.clip(along, 0.0, t[None, :]))
    dx = x[None, :] - (px + vx * tau)
    dy = y[None, :] - (py + vy * tau)
    return np.asarray((dx * dx + dy * dy) / s2)


def attribute(state: PlumeMapState, radius: float,
              window: bool = False) -> tuple[np.ndarray, FloatArray]:
    """The source each reading belongs to (-1: none within ``radius`` widths).

    Parameters
    ----------
    state : PlumeMapState
        The model and the reading history.
    radius : float
        Attribution radius, in the sources' widths at the readings' times.
    window : bool
        Only the readings of the fit's window (default: every reading).

    Returns
    -------
    owner : ndarray of int64, shape (n,)
        Index of the nearest source within ``radius``, else -1.
    d2 : ndarray, shape (S, n)
        Squared distances in widths.
    """
    n = state.history.size if window else state.history.n
    if state.model.count == 0 or n == 0:
        return np.full(n, -1, dtype=np.int64), np.zeros((state.model.count, n))
    d2 = _distances(state, window)
    owner = np.argmin(d2, axis=0)
    owner[d2[owner, np.arange(n)] > radius * radius] = -1
    return owner.astype(np.int64), d2


def source_misfit(state: PlumeMapState, radius: float,
                  noise_std: float) -> tuple[FloatArray, np.ndarray]:
    """Reduced χ² of each source's readings against their nominal noise.

    The readings are those of the fit's window (the older ones have no residuals any more:
    they are the fit's prior); a row standing for w readings counts w times, its squared
    residual times w.

    Parameters
    ----------
    state : PlumeMapState
        The model, its fit's residuals and the readings.
    radius : float
        Attribution radius, in widths.
    noise_std : float
        The readings' nominal noise σ, concentration units.

    Returns
    -------
    chi2 : ndarray, shape (S,)
        Mean of (residual / σ)² over the source's readings (0 where it has none).
    count : ndarray of int64, shape (S,)
        The readings attributed to each source.
    """
    count_s = state.model.count
    res = state.fit.residuals
    if count_s == 0 or res.size != state.history.size or res.size == 0:
        return np.zeros(count_s), np.zeros(count_s, dtype=np.int64)
    owner, _ = attribute(state, radius, window=True)
    keep = owner >= 0
    weight = state.history.window(WEIGHT_ROW)[keep]
    z2 = weight * (res[keep] / noise_std) ** 2
    count = np.bincount(owner[keep], weights=weight, minlength=count_s)
    total = np.bincount(owner[keep], weights=z2, minlength=count_s)
    return np.asarray(total / np.maximum(count, 1.0)), np.rint(count).astype(np.int64)


def misfit_doubt(opts: GateOptions, state: PlumeMapState, noise_std: float) -> FloatArray:
    """Doubt per source from its readings' reduced χ², in [0, 1], shape (S,).

    Parameters
    ----------
    opts : GateOptions
        Radius, thresholds and the minimum count.
    state : PlumeMapState
        The model, its fit and the readings.
    noise_std : float
        The readings' nominal noise σ, concentration units.

    Returns
    -------
    ndarray, shape (S,)
        0 where the readings are as close as their noise, 1 where the shape is contradicted.
    """
    chi2, count = source_misfit(state, opts.misfit_radius, noise_std)
    doubt = _ramp(chi2, opts.misfit_low, opts.misfit_high)
    doubt[count < opts.misfit_min_readings] = 0.0
    return doubt


def growth_doubt(opts: GateOptions, state: PlumeMapState) -> FloatArray:
    """Doubt per emitter from the mass it gained since a reading last came near, shape (S,).

    Parameters
    ----------
    opts : GateOptions
        Radius and thresholds.
    state : PlumeMapState
        The model, the readings and the time.

    Returns
    -------
    ndarray, shape (S,)
        0 for plumes and for emitters seen lately; rising with ``R (t − t_seen) /
        (A + R t_seen)``, the relative mass gained since (1 for one never seen).
    """
    model = state.model
    doubt = np.zeros(model.count)
    emit = np.flatnonzero(model.kinds == KIND_EMITTER)
    if emit.size == 0 or state.footprint is None:
        return doubt
    seen = np.full(emit.size, -np.inf)
    for k, s in enumerate(emit):
        d2, times = state.footprint.distance2(model.src[s], int(model.kinds[s]), model.theta,
                                              model.v, state.t, opts.misfit_radius)
        near = d2 <= opts.misfit_radius ** 2
        if near.any():
            seen[k] = float(times[near].max())
    amp, rate = model.src[emit, 3], model.src[emit, 4]
    gained = np.where(np.isfinite(seen), rate * (state.t - np.maximum(seen, 0.0)) / np.maximum(
        amp + rate * np.maximum(seen, 0.0), MASS_FLOOR), np.inf)
    doubt[emit] = _ramp(gained, opts.growth_low, opts.growth_high)
    return doubt
