"""Forward model of the ``plume`` mapper: the advection–diffusion of a few Gaussian sources.

A model source ``s`` has the parameter row ``[p_x, p_y, log w, A, R]``: an initial Gaussian
plume of peak ``A`` and standard deviation ``w`` centred at ``p`` at t = 0, plus (for an
*emitter*) a continuous release ``R exp(-|r - p|² / 2w²)`` per unit time at ``p``, as in
:mod:`fieldseek.field.sources`. With diffusion θ and wind v (``∂z/∂t = θ∇²z − v·∇z``) the
free-space solution of a puff of age τ is exact: a Gaussian of variance ``w² + 2θτ`` centred
at ``p + vτ`` with peak ``A w² / (w² + 2θτ)``. An emitter's field is the integral of its
puffs over their ages ``τ ∈ [0, t]``, taken by Gauss–Legendre quadrature plus the
Euler–Maclaurin end correction that turns the integral into the stepper's sum over
(sub)steps (the truth adds ``R Δt_sub`` after every substep).

Walls: on an axis without wind the method of images is exact (one image per wall: sign −1
for Dirichlet, +1 for Neumann walls and for outflow walls, which are zero-flux ones without
wind). On an axis with wind no image is used; the mapper then evolves its map with the
project's stepper, which carries the walls (:mod:`.mapper`).

A reading is the bilinear interpolation of the node field at the robot (as the sensors
take it, :func:`fieldseek.field.grid.bilinear_kernel`), and the model predicts exactly that:
a Gaussian is separable, so its bilinear interpolation is the product of two 1-D linear
interpolations. :func:`predict_kernel` returns the predictions and their Jacobian with
respect to every source parameter and to (log θ, v_x, v_y).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fieldseek.field.grid import FloatArray

__all__ = ["GLOBAL_COLUMNS", "KIND_EMITTER", "KIND_PLUME", "PARAMS_PER_SOURCE", "field_kernel",
           "mirrors", "predict_kernel", "quadrature"]

#: Columns of a source row: p_x, p_y, log w, A (initial peak), R (release peak per time).
PARAMS_PER_SOURCE = 5
#: Global Jacobian columns after the sources': log θ, v_x, v_y.
GLOBAL_COLUMNS = 3
#: Source kinds: an initial plume (R unused) or an emitter (A and R).
KIND_PLUME, KIND_EMITTER = 0, 1
#: Beyond this many standard deviations a Gaussian term is skipped: e^-12.5 ≈ 4e-6 of its
#: peak, three orders of magnitude below the noise of a reading of a plume of peak 10 with
#: noise 0.05 (the scenarios' scale); pairs of a reading and a far source cost nothing.
CUTOFF_SIGMAS = 5.0


def mirrors(extent: tuple[float, float], spacing: float, boundary: str) -> FloatArray:
    """The lines about which a wall mirrors the field, per axis.

    A Dirichlet wall holds its node at zero: the field is odd about the wall node. The
    stepper's zero-flux wall closes the wall node's cell half a spacing outside it: the field
    is even about that face.

    Parameters
    ----------
    extent : tuple of float
        ``(L_x, L_y)``, the coordinates of the last nodes, domain units.
    spacing : float
        Node spacing, domain units.
    boundary : {"dirichlet", "neumann", "outflow"}
        The walls (an outflow wall without wind is the zero-flux one).

    Returns
    -------
    ndarray, shape (4,)
        ``[x_lo, x_hi, y_lo, y_hi]``, domain units.
    """
    half = 0.5 * spacing if boundary in ("neumann", "outflow") else 0.0
    return np.array([-half, extent[0] + half, -half, extent[1] + half])


def quadrature(order: int) -> tuple[FloatArray, FloatArray]:
    """Gauss–Legendre nodes and weights on [0, 1].

    Parameters
    ----------
    order : int
        Number of nodes.

    Returns
    -------
    nodes, weights : ndarray, shape (order,)
        ``∫_0^1 f ≈ Σ weights f(nodes)``.
    """
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w


@numba.njit(cache=True)
def _axis(pos: float, c: float, s2: float, spacing: float, n: int, images: float,
          lo: float, hi: float) -> tuple[float, float, float]:
    # Bilinear (1-D linear) interpolation at ``pos`` of the node values of
    # exp(-(x - c)^2 / 2 s2) plus its images; returns (value, d/dc, d/ds2).
    g = min(max(pos / spacing, 0.0), n - 1.0)
    i = min(int(g), n - 2)
    f = g - i
    reach = CUTOFF_SIGMAS * math.sqrt(s2)
    val = 0.0
    dc = 0.0
    ds2 = 0.0
    for m in range(3):
        if m == 0:
            centre, sign, dcm = c, 1.0, 1.0
        elif images == 0.0:
            break
        elif m == 1:
            centre, sign, dcm = 2.0 * lo - c, images, -1.0
        else:
            centre, sign, dcm = 2.0 * hi - c, images, -1.0
        for node in range(2):
            x = (i + node) * spacing
            d = x - centre
            if abs(d) > reach:
                continue
            wt = (1.0 - f) if node == 0 else f
            e = sign * wt * math.exp(-0.5 * d * d / s2)
            val += e
            dc += e * d / s2 * dcm
            ds2 += e * d * d / (2.0 * s2 * s2)
    return val, dc, ds2


@numba.njit(cache=True)
def _nearest(pos: float, c: float, images: float, lo: float, hi: float) -> float:
    # Distance from ``pos`` to the centre ``c`` or its nearest image.
    d = abs(pos - c)
    if images != 0.0:
        d = min(d, abs(pos - (2.0 * lo - c)), abs(pos - (2.0 * hi - c)))
    return d


@numba.njit(cache=True)
def predict_kernel(src: FloatArray, kinds: np.ndarray, glob: FloatArray, xs: FloatArray,
                   ys: FloatArray, ts: FloatArray, geom: FloatArray, qnodes: FloatArray,
                   qweights: FloatArray, out: FloatArray, jac: FloatArray,
                   want_jac: bool) -> None:
    """Predicted readings of the model and their Jacobian.

    Parameters
    ----------
    src : ndarray, shape (S, 5)
        Source rows ``[p_x, p_y, log w, A, R]`` (domain units, concentration, concentration
        per unit time).
    kinds : ndarray of int64, shape (S,)
        :data:`KIND_PLUME` or :data:`KIND_EMITTER` per source.
    glob : ndarray, shape (3,)
        θ (domain units² per unit time), v_x, v_y (domain units per unit time).
    xs, ys : ndarray, shape (N,)
        Reading positions, domain units.
    ts : ndarray, shape (N,)
        Reading times, time units.
    geom : ndarray, shape (10,)
        ``[spacing, nx, ny, image sign x, image sign y, x_lo, x_hi, y_lo, y_hi, h]``: the
        grid, the image sign per axis (0 for none), the mirror lines of the walls per axis
        (:func:`mirrors`) and the emission substep h.
    qnodes, qweights : ndarray, shape (Q,)
        Quadrature of [0, 1] (:func:`quadrature`) for an emitter's puff ages.
    out : ndarray, shape (N,)
        Receives the predictions, concentration units.
    jac : ndarray, shape (N, 5 S + 3)
        Receives ∂out/∂(source rows, flattened; log θ, v_x, v_y) when ``want_jac``.
    want_jac : bool
        Whether to fill ``jac``.
    """
    spacing, nx, ny = geom[0], int(geom[1]), int(geom[2])
    imx, imy, h = geom[3], geom[4], geom[9]
    theta, vx, vy = glob[0], glob[1], glob[2]
    ns = src.shape[0]
    nq = qnodes.shape[0]
    gcol = PARAMS_PER_SOURCE * ns
    for k in range(xs.shape[0]):
        out[k] = 0.0
        if want_jac:
            for c in range(jac.shape[1]):
                jac[k, c] = 0.0
        t = ts[k]
        for s in range(ns):
            px, py, w = src[s, 0], src[s, 1], math.exp(src[s, 2])
            w2 = w * w
            emitter = kinds[s] == KIND_EMITTER
            nterms = 1 + (nq + 2 if emitter and t > 0.0 else 0)
            for m in range(nterms):
                if m == 0:
                    tau, weight, amp, col_amp = t, 1.0, src[s, 3], 3
                elif m <= nq:
                    tau = t * qnodes[m - 1]
                    weight, amp, col_amp = t * qweights[m - 1], src[s, 4], 4
                elif m == nq + 1:
                    tau, weight, amp, col_amp = 0.0, 0.5 * h, src[s, 4], 4
                else:
                    tau, weight, amp, col_amp = t, -0.5 * h, src[s, 4], 4
                s2 = w2 + 2.0 * theta * tau
                cx, cy = px + vx * tau, py + vy * tau
                # Nearest node of the interpolation to the centre (or an image): within a
                # spacing of the reading.
                dx = max(_nearest(xs[k], cx, imx, geom[5], geom[6]) - spacing, 0.0)
                dy = max(_nearest(ys[k], cy, imy, geom[7], geom[8]) - spacing, 0.0)
                if dx * dx + dy * dy > CUTOFF_SIGMAS * CUTOFF_SIGMAS * s2:
                    continue
                shape = w2 / s2
                a = amp * shape
                X, dXc, dXs = _axis(xs[k], cx, s2, spacing, nx, imx, geom[5], geom[6])
                if X == 0.0 and dXc == 0.0:
                    continue
                Y, dYc, dYs = _axis(ys[k], cy, s2, spacing, ny, imy, geom[7], geom[8])
                xy = X * Y
                out[k] += weight * a * xy
                if not want_jac:
                    continue
                base = PARAMS_PER_SOURCE * s
                d_s2 = weight * (-a / s2 * xy + a * (dXs * Y + X * dYs))
                jac[k, base + col_amp] += weight * shape * xy
                jac[k, base + 0] += weight * a * dXc * Y
                jac[k, base + 1] += weight * a * X * dYc
                jac[k, base + 2] += weight * 2.0 * a * xy + d_s2 * 2.0 * w2
                jac[k, gcol + 0] += d_s2 * 2.0 * theta * tau
                jac[k, gcol + 1] += weight * a * dXc * Y * tau
                jac[k, gcol + 2] += weight * a * X * dYc * tau


@numba.njit(cache=True)
def _axis_nodes(c: float, s2: float, spacing: float, images: float, lo: float, hi: float,
                out: FloatArray) -> tuple[int, int]:
    # exp(-(x_i - c)^2 / 2 s2) plus images on the nodes of one axis, into ``out``; returns
    # the range [i0, i1) outside which it is zero.
    n = out.shape[0]
    reach = CUTOFF_SIGMAS * math.sqrt(s2)
    i0, i1 = n, 0
    for i in range(n):
        x = i * spacing
        val = 0.0
        d = x - c
        if abs(d) <= reach:
            val += math.exp(-0.5 * d * d / s2)
        if images != 0.0:
            d = x - (2.0 * lo - c)
            if abs(d) <= reach:
                val += images * math.exp(-0.5 * d * d / s2)
            d = x - (2.0 * hi - c)
            if abs(d) <= reach:
                val += images * math.exp(-0.5 * d * d / s2)
        out[i] = val
        if val != 0.0:
            i0 = min(i0, i)
            i1 = i + 1
    return i0, i1


@numba.njit(cache=True)
def field_kernel(src: FloatArray, kinds: np.ndarray, glob: FloatArray, t: float,
                 geom: FloatArray, qnodes: FloatArray, qweights: FloatArray,
                 use: np.ndarray, scale: float, out: FloatArray) -> None:
    """Add ``scale`` times the model field at time ``t`` on the nodes to ``out``.

    Parameters
    ----------
    src : ndarray, shape (S, 5)
        Source rows (see :func:`predict_kernel`).
    kinds : ndarray of int64, shape (S,)
        Source kinds.
    glob : ndarray, shape (3,)
        θ, v_x, v_y.
    t : float
        Time, time units.
    geom : ndarray, shape (10,)
        Grid and wall geometry (see :func:`predict_kernel`).
    qnodes, qweights : ndarray, shape (Q,)
        Quadrature of [0, 1] for the emitters.
    use : ndarray of bool, shape (S,)
        Sources to include.
    scale : float
        Factor of the added field.
    out : ndarray, shape (nx, ny)
        Accumulates the field, concentration units.
    """
    spacing = geom[0]
    imx, imy, h = geom[3], geom[4], geom[9]
    theta, vx, vy = glob[0], glob[1], glob[2]
    nx, ny = out.shape
    gx = np.empty(nx)
    gy = np.empty(ny)
    nq = qnodes.shape[0]
    for s in range(src.shape[0]):
        if not use[s]:
            continue
        w2 = math.exp(2.0 * src[s, 2])
        emitter = kinds[s] == KIND_EMITTER
        nterms = 1 + (nq + 2 if emitter and t > 0.0 else 0)
        for m in range(nterms):
            if m == 0:
                tau, weight, amp = t, 1.0, src[s, 3]
            elif m <= nq:
                tau, weight, amp = t * qnodes[m - 1], t * qweights[m - 1], src[s, 4]
            elif m == nq + 1:
                tau, weight, amp = 0.0, 0.5 * h, src[s, 4]
            else:
                tau, weight, amp = t, -0.5 * h, src[s, 4]
            if amp == 0.0:
                continue
            s2 = w2 + 2.0 * theta * tau
            coef = scale * weight * amp * w2 / s2
            i0, i1 = _axis_nodes(src[s, 0] + vx * tau, s2, spacing, imx, geom[5], geom[6], gx)
            j0, j1 = _axis_nodes(src[s, 1] + vy * tau, s2, spacing, imy, geom[7], geom[8], gy)
            for i in range(i0, i1):
                a = coef * gx[i]
                row = out[i]
                for j in range(j0, j1):
                    row[j] += a * gy[j]
