"""Compiled cores of the ensemble Kalman filter mapper (:mod:`fieldseek.estimation.enkf.mapper`).

Layout: the ensemble is one C-contiguous array ``X`` of shape (N, nx, ny), member ``n`` the
grid field ``X[n]``, so that each member is stepped by the project's stencil kernel exactly as
a single field is; the augmented parameters (``log θ``, ``v_x``, ``v_y``, as identified) are a
separate (N, P) array. The ensemble mean of the field is kept in its own (nx, ny) array and
updated with the members, so that no step needs a pass over the ensemble to find it.

Kernels
-------
:func:`forecast_kernel`
    Every member through ``substeps`` substeps of the project's stencil
    (``fieldseek.field.pde._substep_kernel``) with its own 3×3 stencil and wall coefficients,
    ping-ponging two ensemble arrays, and the new ensemble mean.
:func:`member_stencil_kernel`
    The interior stencil of :func:`fieldseek.field.stencil.interior_stencil` for per-member
    coefficients (tested equal to it).
:func:`analysis_kernel`
    Serial ensemble square-root filter (Whitaker & Hamill 2002) over one step's point
    readings with a bilinear observation operator and Gaspari–Cohn localisation; touches only
    the nodes within twice the localisation length of each reading.
:func:`spread_kernel`
    The per-node ensemble standard deviation.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from fieldseek.field.grid import FloatArray
from fieldseek.field.pde import _substep_kernel

__all__ = ["analysis_kernel", "forecast_kernel", "gaspari_cohn", "load_kernels",
           "member_setup_kernel", "member_stencil_kernel", "positive_part_kernel",
           "shift_members_kernel", "spread_kernel"]

#: Scheme codes as the project's kernels take them.
UPWIND, CENTRAL, LAX_WENDROFF = 0, 1, 2


@numba.njit(cache=True)
def gaspari_cohn(distance: float, half_width: float) -> float:
    """Gaspari–Cohn (1999, eq. 4.10) compactly supported correlation.

    Parameters
    ----------
    distance : float
        Distance between the two points, domain units (≥ 0).
    half_width : float
        Its length c, domain units (> 0): 0.21 at c, zero from 2c on.

    Returns
    -------
    float
        The fifth-order piecewise rational weight: 1 at 0, 0 from ``2 c`` on.
    """
    r = distance / half_width
    if r >= 2.0:
        return 0.0
    if r <= 1.0:
        return (((-0.25 * r + 0.5) * r + 0.625) * r - 5.0 / 3.0) * r * r + 1.0
    return ((((r / 12.0 - 0.5) * r + 0.625) * r + 5.0 / 3.0) * r - 5.0) * r + 4.0 - 2.0 / (3.0 * r)


@numba.njit(cache=True)
def member_stencil_kernel(d: float, cx: float, cy: float, scheme: int, w: FloatArray) -> None:
    """The 3×3 interior stencil of one substep (the formula of ``interior_stencil``).

    Parameters
    ----------
    d : float
        Diffusion number θ dt/Δ² of the substep.
    cx, cy : float
        Courant numbers v dt/Δ of the substep.
    scheme : int
        0 upwind, 1 central, 2 Lax–Wendroff.
    w : ndarray, shape (3, 3)
        Receives the stencil: ``w[a+1, b+1]`` multiplies ``z[i+a, j+b]``.
    """
    for a in range(3):
        for b in range(3):
            w[a, b] = 0.0
    w[1, 1] = 1.0 - 4.0 * d
    for axis in range(2):
        c = cx if axis == 0 else cy
        mi, mj = (0, 1) if axis == 0 else (1, 0)   # the -1 neighbour along the axis
        pi, pj = (2, 1) if axis == 0 else (1, 2)   # the +1 neighbour
        if scheme == UPWIND:
            lo, hi = max(c, 0.0), max(-c, 0.0)
            w[1, 1] -= lo + hi
            w[mi, mj] += d + lo
            w[pi, pj] += d + hi
        else:
            extra = c * c / 2.0 if scheme == LAX_WENDROFF else 0.0
            w[1, 1] -= 2.0 * extra
            w[mi, mj] += d + c / 2.0 + extra
            w[pi, pj] += d - c / 2.0 + extra
    if scheme == UPWIND and -1e-12 < w[1, 1] < 0.0:
        w[1, 1] = 0.0
    if scheme == LAX_WENDROFF:
        cross = cx * cy / 4.0
        w[2, 2] += cross
        w[0, 0] += cross
        w[2, 0] -= cross
        w[0, 2] -= cross


@numba.njit(cache=True)
def forecast_kernel(x: FloatArray, spare: FloatArray, stencils: FloatArray,
                    perimeters: FloatArray, flags: np.ndarray, substeps: int,
                    src: FloatArray, mean: FloatArray) -> None:
    """Step every member by ``substeps`` substeps and recompute the ensemble mean.

    Parameters
    ----------
    x : ndarray, shape (N, nx, ny)
        The members; after an even number of substeps they hold the result.
    spare : ndarray, shape (N, nx, ny)
        Second buffer; after an odd number of substeps it holds the result (the caller swaps).
    stencils : ndarray, shape (N, 3, 3)
        Each member's interior stencil of one substep.
    perimeters : ndarray, shape (N, 3)
        Each member's ``(d, cx, cy)`` for the wall nodes.
    flags : ndarray of int64, shape (N, 4)
        Per member: five-point stencil, scheme code, Neumann walls, use a source term
        (the flags of the project's ``_substep_kernel``).
    substeps : int
        Substeps per step (≥ 1).
    src : ndarray
        The source term per substep (shape (1, 1) and unused without one).
    mean : ndarray, shape (nx, ny)
        Receives the mean of the stepped members.
    """
    n_members, nx, ny = x.shape
    for i in range(nx):
        for j in range(ny):
            mean[i, j] = 0.0
    scale = 1.0 / n_members
    for n in range(n_members):
        a, b = x[n], spare[n]
        for _ in range(substeps):
            _substep_kernel(a, stencils[n], perimeters[n], flags[n], src, b)
            a, b = b, a
        for i in range(nx):
            for j in range(ny):
                mean[i, j] += a[i, j] * scale


@numba.njit(cache=True)
def _observe(x: FloatArray, n: int, gx: float, gy: float) -> float:
    # Bilinear value of member n at grid coordinates (gx, gy) (already clamped into the grid).
    nx, ny = x.shape[1], x.shape[2]
    i = min(int(gx), nx - 2)
    j = min(int(gy), ny - 2)
    fx, fy = gx - i, gy - j
    return (x[n, i, j] * (1.0 - fx) * (1.0 - fy) + x[n, i + 1, j] * fx * (1.0 - fy)
            + x[n, i, j + 1] * (1.0 - fx) * fy + x[n, i + 1, j + 1] * fx * fy)


#: Spread variance at a reading, relative to its noise variance, below which the reading is
#: skipped (its gain on a node is at most √ of this times the node's spread over √R): after
#: many precise readings (a camera) the members collapse there and the update's products
#: fall into subnormal numbers, each ~25 times slower, for nothing.
NEGLIGIBLE_SPREAD = 1e-24


@numba.njit(cache=True)
def _observe_block(x: FloatArray, n: int, i0: int, j0: int, bw: int, bh: int) -> float:
    # Mean of member n over the nodes [i0, i0 + bw) x [j0, j0 + bh) (inside the grid).
    acc = 0.0
    for i in range(i0, i0 + bw):
        for j in range(j0, j0 + bh):
            acc += x[n, i, j]
    return acc / (bw * bh)


@numba.njit(cache=True)
def _block_origin(g: float, extent: int, n: int) -> int:
    # Lowest node of a block of ``extent`` nodes centred at grid coordinate g.
    return min(max(int(np.rint(g - 0.5 * (extent - 1))), 0), n - extent)


@numba.njit(cache=True)
def analysis_kernel(x: FloatArray, mean: FloatArray, params: FloatArray,
                    param_mean: FloatArray, positions: FloatArray, values: FloatArray,
                    noise_var: float, half_width: float, spacing: float,
                    param_weight: float, localize: bool, hx: FloatArray, anomaly: FloatArray,
                    gain: FloatArray, box: np.ndarray,
                    sens: FloatArray, tangent: bool, pcov: FloatArray,
                    weights: FloatArray, extents: np.ndarray) -> int:
    """Assimilate point readings one by one with the serial ensemble square-root filter.

    For a reading y at p with bilinear operator h: ``a_n = h(x_n) − mean_n h(x_n)``,
    ``s = Σ a_n²/(N−1) + R``, per node ``K_i = ρ(|r_i − p|) Σ_n x'_{n,i} a_n / ((N−1) s)``;
    the mean moves by ``K_i (y − h(x̄))`` and the anomalies by ``−α K_i a_n`` with
    ``α = 1 / (1 + √(R/s))``, so that the analysis spread is the Kalman one without perturbed
    observations. The parameters are updated with the same formula and weight
    ``param_weight`` instead of ρ. Subnormals are not flushed here: the increments are of
    the size of the members, and the forecast's stencil flushes every step.

    Parameters
    ----------
    x : ndarray, shape (N, nx, ny)
        The members, updated in place (only nodes within 2c of a reading).
    mean : ndarray, shape (nx, ny)
        Their mean, updated in place alongside.
    params : ndarray, shape (N, P)
        Augmented parameters per member (P may be 0), updated in place.
    param_mean : ndarray, shape (P,)
        Their mean, updated in place.
    positions : ndarray, shape (M, 2)
        Reading positions, domain units.
    values : ndarray, shape (M,)
        Readings, concentration units; NaN readings are skipped.
    noise_var : float
        Observation error variance of one reading, concentration units²; reading m has
        R = ``noise_var / weights[m]``.
    half_width : float
        Gaspari–Cohn length c, domain units: the gain vanishes beyond 2c.
    spacing : float
        Grid spacing Δ, domain units.
    param_weight : float
        Localisation weight of the parameters (0 freezes them).
    localize : bool
        False: ρ = 1 on every node (the whole grid is updated; for tests).
    hx, anomaly : ndarray, shape (N,)
        Scratch.
    gain : ndarray, shape (≥ 4c/Δ + 1, ≥ 4c/Δ + 1)
        Scratch for the gain on one reading's box (the whole grid when not localising).
    box : ndarray of int64, shape (4,)
        Receives the union ``i0, i1, j0, j1`` (inclusive) of the updated nodes' boxes;
        untouched when no reading is valid.
    sens : ndarray, shape (P, nx, ny)
        Sensitivities S_q = ∂x̄/∂p_q of the mean field to each parameter (used, and updated
        to ``(I − K h) S`` on the reading's box, only when ``tangent``; any (P, ≥1, ≥1)
        otherwise).
    tangent : bool
        The members share the parameters' mean (their spread is the field's given the
        parameters) and the parameters are updated from each reading's marginal likelihood
        with its sensitivity ``g = h(S)`` (``param_weight`` scales the gain); False: the
        parameters are per-member entries of the augmented state (``params``).
    pcov : ndarray, shape (P, P)
        With ``tangent``: the parameters' covariance, updated in place. The caller then
        moves the members by ``Σ_q S_q Δp_q`` (S as returned, Δp the change of
        ``param_mean``), which makes the call equal to the joint Kalman update of field and
        parameters, reading by reading (tested).
    weights : ndarray, shape (M,)
        Readings each row stands for (a block of a camera patch, averaged: its noise
        variance is ``noise_var / weights[m]``; 1 for a point reading).
    extents : ndarray of int64, shape (M, 2)
        Nodes per side of each row's block (:func:`fieldseek.estimation.bulk.bulk_readings`):
        its operator is the mean of the members over the block centred at its position;
        ``(0, 0)``: a point reading, bilinear.

    Returns
    -------
    int
        Number of readings assimilated.
    """
    n_members, nx, ny = x.shape
    n_params = params.shape[1]
    dof = n_members - 1.0
    used = 0
    sg = np.zeros(n_params)
    start = param_mean.copy()
    for m in range(positions.shape[0]):
        y = values[m]
        if not np.isfinite(y):
            continue
        px, py = positions[m, 0], positions[m, 1]
        gx = min(max(px / spacing, 0.0), nx - 1.0)
        gy = min(max(py / spacing, 0.0), ny - 1.0)
        bw, bh = extents[m, 0], extents[m, 1]
        ci = _block_origin(gx, bw, nx) if bw > 0 else 0
        cj = _block_origin(gy, bh, ny) if bw > 0 else 0
        hmean = 0.0
        for n in range(n_members):
            hx[n] = _observe_block(x, n, ci, cj, bw, bh) if bw > 0 else _observe(x, n, gx, gy)
            hmean += hx[n]
        hmean /= n_members
        hph = 0.0
        for n in range(n_members):
            anomaly[n] = hx[n] - hmean
            hph += anomaly[n] * anomaly[n]
        hph /= dof
        r = noise_var / weights[m]
        s = hph + r
        if not s > 0.0:
            continue
        if hph <= NEGLIGIBLE_SPREAD * r and not (tangent and n_params > 0):
            # The members agree at the reading to far below its noise: every gain is below
            # 1e-12 of the spread it would move (and its products subnormal, ~25x slower).
            continue
        innovation = y - hmean
        alpha = 1.0 / (1.0 + np.sqrt(r / s))
        if localize:
            reach = 2.0 * half_width / spacing
            i0 = max(int(np.ceil(gx - reach)), 0)
            i1 = min(int(np.floor(gx + reach)), nx - 1)
            j0 = max(int(np.ceil(gy - reach)), 0)
            j1 = min(int(np.floor(gy + reach)), ny - 1)
        else:
            i0, i1, j0, j1 = 0, nx - 1, 0, ny - 1
        if used == 0:
            box[0], box[1], box[2], box[3] = i0, i1, j0, j1
        else:
            box[0], box[1] = min(box[0], i0), max(box[1], i1)
            box[2], box[3] = min(box[2], j0), max(box[3], j1)
        used += 1
        # Gain on the box, members outermost so that the inner loops run along contiguous rows.
        bi, bj = i1 - i0 + 1, j1 - j0 + 1
        for a in range(bi):
            for b in range(bj):
                gain[a, b] = 0.0
        for n in range(n_members):
            an = anomaly[n]
            xn = x[n]
            for a in range(bi):
                xr, mr, gr = xn[i0 + a], mean[i0 + a], gain[a]
                for b in range(bj):
                    gr[b] += (xr[j0 + b] - mr[j0 + b]) * an
        for a in range(bi):
            dx = (i0 + a) * spacing - px
            for b in range(bj):
                rho = 1.0
                if localize:
                    dy = (j0 + b) * spacing - py
                    rho = gaspari_cohn(np.sqrt(dx * dx + dy * dy), half_width)
                g = rho * gain[a, b] / (dof * s)
                gain[a, b] = g
                mean[i0 + a, j0 + b] += g * innovation
        if tangent:
            for q in range(n_params):
                sg[q] = (_observe_block(sens, q, ci, cj, bw, bh) if bw > 0
                         else _observe(sens, q, gx, gy))
                sq = sens[q]
                for a in range(bi):
                    sr, gr = sq[i0 + a], gain[a]
                    for b in range(bj):
                        sr[j0 + b] -= gr[b] * sg[q]
        for n in range(n_members):
            step = innovation - alpha * anomaly[n]
            xn = x[n]
            for a in range(bi):
                xr, gr = xn[i0 + a], gain[a]
                for b in range(bj):
                    xr[j0 + b] += gr[b] * step
        if tangent and n_params > 0:
            # The field's share S Δp of this call's parameter change is applied by the caller
            # afterwards; the reading's prediction already includes it.
            pending = 0.0
            for q in range(n_params):
                pending += sg[q] * (param_mean[q] - start[q])
            _tangent_parameter_update(param_mean, pcov, sg, innovation - pending, s,
                                      param_weight, hx)
        for q in range(n_params if not tangent else 0):
            c = param_mean[q]
            cov = 0.0
            for n in range(n_members):
                cov += (params[n, q] - c) * anomaly[n]
            pgain = param_weight * cov / (dof * s)
            param_mean[q] = c + pgain * innovation
            for n in range(n_members):
                params[n, q] += pgain * (innovation - alpha * anomaly[n])
    return used


@numba.njit(cache=True)
def _tangent_parameter_update(param_mean: FloatArray, pcov: FloatArray, g: FloatArray,
                              innovation: float, s: float, weight: float,
                              pg: FloatArray) -> None:
    # One reading's Kalman update of the parameters from their marginal likelihood: the
    # reading is y = h(x̄) + g·(p − p̄) + e, e of variance s (the field's spread at the
    # reading plus R), so the gain is w P_p g / (s + g·P_p g) and P_p loses w P_p g gᵀ P_p /
    # (s + g·P_p g).
    n_params = param_mean.shape[0]
    gpg = 0.0
    for q in range(n_params):
        acc = 0.0
        for r in range(n_params):
            acc += pcov[q, r] * g[r]
        pg[q] = acc
        gpg += g[q] * acc
    if not gpg > 0.0:
        return
    scale = weight / (s + gpg)
    for q in range(n_params):
        param_mean[q] += scale * pg[q] * innovation
    for q in range(n_params):
        for r in range(n_params):
            pcov[q, r] -= scale * pg[q] * pg[r]


@numba.njit(cache=True)
def shift_members_kernel(x: FloatArray, mean: FloatArray, sens: FloatArray,
                         shift: FloatArray, scratch: FloatArray) -> None:
    """Move every member and the mean by ``Σ_q shift_q S_q``.

    This is the field's share of a change of the parameters (the sensitivities S_q = ∂x̄/∂p_q).

    Parameters
    ----------
    x : ndarray, shape (N, nx, ny)
        The members, updated in place.
    mean : ndarray, shape (nx, ny)
        Their mean, updated in place.
    sens : ndarray, shape (P, nx, ny)
        Sensitivities ∂x̄/∂p_q, concentration units per parameter unit.
    shift : ndarray, shape (P,)
        Change of the parameters, their units.
    scratch : ndarray, shape (nx, ny)
        Receives the move.
    """
    n_members, nx, ny = x.shape
    for i in range(nx):
        for j in range(ny):
            d = 0.0
            for q in range(shift.shape[0]):
                d += shift[q] * sens[q, i, j]
            scratch[i, j] = d
            mean[i, j] += d
    for n in range(n_members):
        xn = x[n]
        for i in range(nx):
            xr, dr = xn[i], scratch[i]
            for j in range(ny):
                xr[j] += dr[j]


@numba.njit(cache=True)
def spread_kernel(x: FloatArray, mean: FloatArray, out: FloatArray) -> None:
    """Per-node ensemble standard deviation (divisor N − 1).

    Parameters
    ----------
    x : ndarray, shape (N, nx, ny)
        The members.
    mean : ndarray, shape (nx, ny)
        Their mean.
    out : ndarray, shape (nx, ny)
        Receives the spread, concentration units.
    """
    n_members, nx, ny = x.shape
    for i in range(nx):
        for j in range(ny):
            out[i, j] = 0.0
    for n in range(n_members):
        for i in range(nx):
            for j in range(ny):
                d = x[n, i, j] - mean[i, j]
                out[i, j] += d * d
    scale = 1.0 / (n_members - 1.0)
    for i in range(nx):
        for j in range(ny):
            out[i, j] = np.sqrt(out[i, j] * scale)


@numba.njit(cache=True)
def positive_part_kernel(mean: FloatArray, i0: int, i1: int, j0: int, j1: int,
                         out: FloatArray) -> None:
    """``out = max(mean, 0)`` on the box ``[i0:i1+1, j0:j1+1]`` (a concentration is ≥ 0).

    Parameters
    ----------
    mean : ndarray, shape (nx, ny)
        The ensemble mean.
    i0, i1, j0, j1 : int
        Inclusive node box.
    out : ndarray, shape (nx, ny)
        The map, written on the box only.
    """
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            v = mean[i, j]
            out[i, j] = v if v > 0.0 else 0.0


@numba.njit(cache=True)
def member_setup_kernel(theta: FloatArray, vx: FloatArray, vy: FloatArray, sub_dt: float,
                        spacing: float, scheme: int, walls: int, stencils: FloatArray,
                        perimeters: FloatArray, flags: np.ndarray) -> None:
    """Per-member stencils, wall coefficients and flags of one substep of length ``sub_dt``.

    Parameters
    ----------
    theta : ndarray, shape (N,)
        Each member's θ, domain units² per unit time.
    vx, vy : ndarray, shape (N,)
        Each member's wind, domain units per unit time.
    sub_dt : float
        Substep length, time units.
    spacing : float
        Δ, domain units.
    scheme : int
        0 upwind, 1 central, 2 Lax–Wendroff (one scheme for the whole ensemble).
    walls : int
        The walls' code of the project's stepper: 0 Dirichlet, 1 Neumann (zero flux),
        2 outflow (``fieldseek.field.pde.BOUNDARIES``).
    stencils : ndarray, shape (N, 3, 3)
        Receives the interior stencils.
    perimeters : ndarray, shape (N, 3)
        Receives ``(d, cx, cy)``.
    flags : ndarray of int64, shape (N, 4)
        Receives the flags of the project's substep kernel (no source term).
    """
    for n in range(theta.shape[0]):
        d = theta[n] * sub_dt / (spacing * spacing)
        cx = vx[n] * sub_dt / spacing
        cy = vy[n] * sub_dt / spacing
        member_stencil_kernel(d, cx, cy, scheme, stencils[n])
        perimeters[n, 0], perimeters[n, 1], perimeters[n, 2] = d, cx, cy
        w = stencils[n]
        five = w[0, 0] == 0.0 and w[0, 2] == 0.0 and w[2, 0] == 0.0 and w[2, 2] == 0.0
        flags[n, 0] = 1 if five else 0
        flags[n, 1] = scheme
        flags[n, 2] = walls
        flags[n, 3] = 0


@functools.cache
def load_kernels() -> None:
    """Load (or compile) every kernel here once per process, on a tiny ensemble.

    The mapper calls it from ``init``, before an episode's clock starts, so that no step pays
    for numba's loading (~0.1 s from the on-disk cache, a few seconds to compile).
    """
    n, nx, ny = 2, 4, 4
    x, spare = np.zeros((n, nx, ny)), np.zeros((n, nx, ny))
    stencils, perimeters = np.zeros((n, 3, 3)), np.zeros((n, 3))
    flags = np.zeros((n, 4), dtype=np.int64)
    theta, v = np.full(n, 0.1), np.zeros(n)
    member_setup_kernel(theta, v, v, 1.0, 1.0, LAX_WENDROFF, 0, stencils, perimeters, flags)
    mean = np.zeros((nx, ny))
    forecast_kernel(x, spare, stencils, perimeters, flags, 1, np.zeros((1, 1)), mean)
    params = np.zeros((n, 1))
    analysis_kernel(x, mean, params, np.zeros(1), np.ones((1, 2)), np.ones(1), 1.0, 1.0, 1.0,
                    1.0, True, np.zeros(n), np.zeros(n), np.zeros((nx, ny)),
                    np.zeros(4, dtype=np.int64), np.zeros((1, nx, ny)), True, np.eye(1),
                    np.ones(1), np.zeros((1, 2), dtype=np.int64))
    spread_kernel(x, mean, np.zeros((nx, ny)))
    shift_members_kernel(x, mean, np.zeros((1, nx, ny)), np.zeros(1), np.zeros((nx, ny)))
    positive_part_kernel(mean, 0, nx - 1, 0, ny - 1, np.zeros((nx, ny)))
