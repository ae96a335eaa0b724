"""Explicit finite-difference stepping of the advection–diffusion equation (10).

The equation is ``∂z/∂t = θ ∇²z − v·∇z + s(r)`` with ``v`` the wind velocity (DESIGN.md §3:
the paper's (2) writes ``+v·∇z``; its ``v`` is minus ours) and ``s`` an optional source term.

Every scheme is written in conservative flux form on the node grid (each node the centre of a
cell of side Δ), so that with zero-flux (Neumann) walls the sum of ``z`` is conserved to
rounding. In the interior each scheme is a constant 9-point stencil; the compiled kernel applies
that stencil branch-free (so it vectorises) and treats the perimeter separately.

Schemes (``scheme=``)
---------------------
``"upwind"``
    First-order upwind advection. Positivity-preserving and obeys the maximum principle, but adds
    a numerical diffusion of about ``|v|Δ/2·(1 − C)`` (C the Courant number).
``"central"``
    Central differences for advection, forward Euler in time: second order in space, but forward
    Euler then *removes* a diffusion of ``|v|²dt/2`` (the variance grows too slowly).
``"lax-wendroff"``
    Central differences plus the Lax–Wendroff correction ``dt/2 (v·∇)²z``: second order in space
    and time for the advection part. On a Gaussian it grows the variance by exactly ``2θ dt`` per
    step (tested). It can undershoot below zero by a tiny amount where the plume is steep on the
    scale of a cell (cell Péclet number ``|v|Δ/θ`` well above 2).
``"auto"`` (default)
    ``"lax-wendroff"`` where the cell Péclet number of the effective diffusion is at most 2,
    otherwise ``"upwind"``. With ``v = 0`` every scheme reduces to the same 5-point diffusion.

Boundaries (``boundary=``)
--------------------------
``"dirichlet"``
    z = 0 on the perimeter nodes (the paper's (3)).
``"neumann"``
    Zero flux through the outer faces of the perimeter cells: mass is conserved, and a wind
    blowing into a wall piles the plume up against it.
``"outflow"``
    Zero gradient across the outer faces: no diffusive flux, and the wind carries mass out
    where it blows outward, at the rate ``max(v·n, 0) z_wall / Δ`` (upwind at the wall for
    every scheme, so first order there). Where the wind blows inward it brings clean air (no
    flux), so mass only leaves: a plume leaves with the wind instead of piling up.

The time step is split into ``substeps`` equal substeps when ``dt`` exceeds the stability limit
(:func:`stable_dt`), so that a run never blows up; :class:`FieldStepper` reports the count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.stencil import (
    SCHEMES,
    Coefficients,
    coefficients,
    interior_stencil,
    resolve_scheme,
    stable_dt,
)
from fieldseek.field.stepping import SubstepLoop

__all__ = ["BOUNDARIES", "SCHEMES", "FieldStepper", "make_stepper", "stable_dt",
           "substep_reference"]

BOUNDARIES = ("dirichlet", "neumann", "outflow")

#: Values below this magnitude are flushed to zero: subnormals cost ~60× per operation.
SUBNORMAL_FLUSH = 1e-300
#: Fraction of the stability limit actually used when substepping.
STABILITY_SAFETY = 0.95
#: Refuse a dt that needs more substeps than this per step.
MAX_SUBSTEPS = 10_000


#: LLVM may reassociate and contract (FMA) the stencil sum so that it vectorises; NaN and inf
#: keep their meaning (no "fast" flags beyond these two).
_STENCIL_FASTMATH = {"reassoc", "contract"}


@numba.njit(cache=True, fastmath=_STENCIL_FASTMATH)
def _interior_kernel(z: FloatArray, w: FloatArray, src: FloatArray, use_src: bool,
                     out: FloatArray) -> None:
    # Rows i, i+1, i+2 of z produce row i+1 of out; offsets are non-negative so that numba
    # emits no wrap-around checks and the inner loop vectorises.
    nx, ny = z.shape
    w00, w01, w02 = w[0, 0], w[0, 1], w[0, 2]
    w10, w11, w12 = w[1, 0], w[1, 1], w[1, 2]
    w20, w21, w22 = w[2, 0], w[2, 1], w[2, 2]
    for i in range(nx - 2):
        zm, zc, zp = z[i], z[i + 1], z[i + 2]
        o = out[i + 1]
        if use_src:
            s = src[i + 1]
            for j in range(ny - 2):
                v = (w00 * zm[j] + w01 * zm[j + 1] + w02 * zm[j + 2]
                     + w10 * zc[j] + w11 * zc[j + 1] + w12 * zc[j + 2]
                     + w20 * zp[j] + w21 * zp[j + 1] + w22 * zp[j + 2]) + s[j + 1]
                o[j + 1] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0
        else:
            for j in range(ny - 2):
                v = (w00 * zm[j] + w01 * zm[j + 1] + w02 * zm[j + 2]
                     + w10 * zc[j] + w11 * zc[j + 1] + w12 * zc[j + 2]
                     + w20 * zp[j] + w21 * zp[j + 1] + w22 * zp[j + 2])
                o[j + 1] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0


@numba.njit(cache=True, fastmath=_STENCIL_FASTMATH)
def _interior5_kernel(z: FloatArray, w: FloatArray, src: FloatArray, use_src: bool,
                      out: FloatArray) -> None:
    # The same stencil when its four corner weights are zero (no wind, or the upwind
    # scheme): 5 multiply-adds per node instead of 9.
    nx, ny = z.shape
    w01, w10, w11, w12, w21 = w[0, 1], w[1, 0], w[1, 1], w[1, 2], w[2, 1]
    for i in range(nx - 2):
        zm, zc, zp = z[i], z[i + 1], z[i + 2]
        o = out[i + 1]
        s = src[i + 1] if use_src else src[0]
        for j in range(ny - 2):
            v = w01 * zm[j + 1] + w10 * zc[j] + w11 * zc[j + 1] + w12 * zc[j + 2] + w21 * zp[j + 1]
            if use_src:
                v += s[j + 1]
            o[j + 1] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0


@numba.njit(cache=True)
def _flux(a: float, b: float, tangential: float, d: float, c: float, c_t: float,
          scheme: int) -> float:
    # Flux (in units of z per substep) through the face from value a to value b, with c the
    # Courant number across it, c_t the one along it and ``tangential`` the derivative of z
    # along the face (times Δ). Scalars only: the wall-node loop calls it four times a node.
    f = -d * (b - a)
    if scheme == 0:
        f += c * a if c >= 0.0 else c * b
    else:
        f += c * 0.5 * (a + b)
        if scheme == 2:
            f -= 0.5 * c * c * (b - a)
            f -= 0.5 * c * c_t * tangential
    return f


@numba.njit(cache=True)
def _wall_node(z: FloatArray, i: int, j: int, d: float, cx: float, cy: float,
               scheme: int, outflow: bool) -> float:
    # z[i, j] after one substep, as the sum of the fluxes through its faces inside the grid
    # (none through a wall, or, with outflow, the wind's outgoing flux). The tangential
    # derivatives of wall-adjacent faces extend z by zero gradient (clamped indices).
    nx, ny = z.shape
    zc = z[i, j]
    im, ip = max(i - 1, 0), min(i + 1, nx - 1)
    jm, jp = max(j - 1, 0), min(j + 1, ny - 1)
    net = 0.0
    if outflow:
        if i == 0:
            net -= max(-cx, 0.0) * zc
        if i == nx - 1:
            net -= max(cx, 0.0) * zc
        if j == 0:
            net -= max(-cy, 0.0) * zc
        if j == ny - 1:
            net -= max(cy, 0.0) * zc
    if i > 0:
        t = 0.25 * (z[i - 1, jp] + z[i, jp] - z[i - 1, jm] - z[i, jm])
        net += _flux(z[i - 1, j], zc, t, d, cx, cy, scheme)
    if i < nx - 1:
        t = 0.25 * (z[i, jp] + z[i + 1, jp] - z[i, jm] - z[i + 1, jm])
        net -= _flux(zc, z[i + 1, j], t, d, cx, cy, scheme)
    if j > 0:
        t = 0.25 * (z[ip, j - 1] + z[ip, j] - z[im, j - 1] - z[im, j])
        net += _flux(z[i, j - 1], zc, t, d, cy, cx, scheme)
    if j < ny - 1:
        t = 0.25 * (z[ip, j] + z[ip, j + 1] - z[im, j] - z[im, j + 1])
        net -= _flux(zc, z[i, j + 1], t, d, cy, cx, scheme)
    return zc + net


@numba.njit(cache=True)
def _perimeter_kernel(z: FloatArray, d: float, cx: float, cy: float, scheme: int,
                      boundary: int, src: FloatArray, use_src: bool, out: FloatArray) -> None:
    # boundary: 0 Dirichlet (z = 0), 1 Neumann (zero flux), 2 outflow (see the module docs).
    nx, ny = z.shape
    walls = boundary != 0
    outflow = boundary == 2
    for i in range(nx):
        for j in (0, ny - 1):
            out[i, j] = _wall_node(z, i, j, d, cx, cy, scheme, outflow) if walls else 0.0
    for j in range(1, ny - 1):
        for i in (0, nx - 1):
            out[i, j] = _wall_node(z, i, j, d, cx, cy, scheme, outflow) if walls else 0.0
    if not walls:
        return
    for i in range(nx):
        for j in (0, ny - 1):
            v = out[i, j] + src[i, j] if use_src else out[i, j]
            out[i, j] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0
    for j in range(1, ny - 1):
        for i in (0, nx - 1):
            v = out[i, j] + src[i, j] if use_src else out[i, j]
            out[i, j] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0


_SCHEME_CODES = {"upwind": 0, "central": 1, "lax-wendroff": 2}


@numba.njit(cache=True)
def _substep_kernel(z: FloatArray, stencil: FloatArray, perimeter: FloatArray,
                    flags: np.ndarray, src: FloatArray, out: FloatArray) -> None:
    """One substep: the interior stencil, then the perimeter (one dispatch for both).

    ``perimeter`` holds ``(d, cx, cy)``; ``flags`` holds (five-point stencil, scheme code,
    boundary code (0 Dirichlet, 1 Neumann, 2 outflow), use the source term).
    """
    use_src = flags[3] != 0
    if flags[0] != 0:
        _interior5_kernel(z, stencil, src, use_src, out)
    else:
        _interior_kernel(z, stencil, src, use_src, out)
    _perimeter_kernel(z, perimeter[0], perimeter[1], perimeter[2], flags[1], flags[2],
                      src, use_src, out)


@dataclass
class FieldStepper(SubstepLoop):
    """Advance a field on a grid by whole steps of ``dt``, substepping where needed.

    Build it with :func:`make_stepper`. It owns one scratch buffer of the grid's shape and
    allocates nothing per step.

    Attributes
    ----------
    grid : Grid
        The node grid.
    coefficients : Coefficients
        Coefficients of one substep.
    substeps : int
        Substeps per step of ``dt`` (1 when ``dt`` is within the stability limit).
    dt : float
        Step length, time units.
    stability_limit : float
        Largest stable substep, time units.
    boundary : str
        "dirichlet", "neumann" or "outflow".
    """

    grid: Grid
    coefficients: Coefficients
    substeps: int
    dt: float
    stability_limit: float
    boundary: str
    source_per_substep: FloatArray | None = None
    _stencil: FloatArray = field(init=False, repr=False)
    _scratch: FloatArray = field(init=False, repr=False)
    _src: FloatArray = field(init=False, repr=False)
    _perimeter: FloatArray = field(init=False, repr=False)
    _flags: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c = self.coefficients
        self._stencil = interior_stencil(c)
        self._perimeter = np.array([c.d, c.cx, c.cy])
        five_point = not self._stencil[::2, ::2].any()
        use_src = self.source_per_substep is not None
        self._flags = np.array([five_point, _SCHEME_CODES[c.scheme],
                                BOUNDARIES.index(self.boundary), use_src], dtype=np.int64)
        self._scratch = np.zeros(self.grid.shape)
        self._src = (np.ascontiguousarray(self.source_per_substep) if use_src
                     else np.zeros((1, 1)))

    @property
    def scheme(self) -> str:
        """The resolved scheme name."""
        return self.coefficients.scheme

    def set_release(self, rate: FloatArray | None) -> None:
        """Make ``rate`` the source term from the next substep on (None: no source).

        Parameters
        ----------
        rate : ndarray, shape (nx, ny), or None
            Source term s, concentration per unit time.
        """
        if rate is None:
            self.source_per_substep = None
            self._src = np.zeros((1, 1))
        else:
            self.source_per_substep = np.ascontiguousarray(rate, dtype=np.float64) * (
                self.dt / self.substeps)
            self._src = self.source_per_substep
        self._flags[3] = rate is not None

    def substep(self, z: FloatArray, out: FloatArray) -> FloatArray:
        """Apply one substep from ``z`` into ``out`` (distinct arrays of the grid's shape)."""
        _substep_kernel(z, self._stencil, self._perimeter, self._flags, self._src, out)
        return out


def make_stepper(
    grid: Grid,
    diffusion: float,
    advection: FloatArray | tuple[float, float] = (0.0, 0.0),
    dt: float = 1.0,
    boundary: str = "dirichlet",
    scheme: str = "auto",
    source: FloatArray | None = None,
) -> FieldStepper:
    """Build the compiled stepper of ``∂z/∂t = θ∇²z − v·∇z + s``.

    Parameters
    ----------
    grid : Grid
        The node grid.
    diffusion : float
        θ ≥ 0, domain units² per unit time.
    advection : array_like, shape (2,)
        Wind velocity v, domain units per unit time.
    dt : float
        Step length t_s, time units (> 0).
    boundary : {"dirichlet", "neumann", "outflow"}
        z = 0 on ∂Ω (the paper's (3)), zero flux through walls, or zero-gradient walls that
        the wind carries mass out through (see the module docstring).
    scheme : {"auto", "upwind", "central", "lax-wendroff"}
        Advection scheme (see the module docstring).
    source : ndarray, shape (nx, ny), optional
        Source term s, concentration per unit time.

    Returns
    -------
    FieldStepper
        The stepper; ``stepper.substeps`` tells how many substeps one ``dt`` takes.
    """
    if boundary not in BOUNDARIES:
        raise ValueError(f"unknown boundary {boundary!r}; expected one of {BOUNDARIES}")
    adv = np.asarray(advection, dtype=np.float64).reshape(2)
    resolved = resolve_scheme(scheme, diffusion, adv, grid.spacing, dt)
    limit = stable_dt(diffusion, adv, grid.spacing, resolved)
    if limit == 0.0:
        raise ValueError(
            f"scheme {resolved!r} is unstable for every dt with diffusion={diffusion} and "
            f"advection={adv.tolist()}; use scheme 'upwind' or 'lax-wendroff'"
        )
    substeps = 1 if dt <= limit else math.ceil(dt / (STABILITY_SAFETY * limit))
    if substeps > MAX_SUBSTEPS:
        raise ValueError(f"dt = {dt:g} needs {substeps} substeps (stability limit "
                         f"{limit:.3g}); choose a smaller dt or a coarser grid")
    sub_dt = dt / substeps
    substep_coefficients = coefficients(diffusion, adv, grid.spacing, sub_dt, resolved)
    src = None if source is None else np.asarray(source, dtype=np.float64) * sub_dt
    return FieldStepper(grid, substep_coefficients, substeps, dt, limit, boundary, src)


def _face_fluxes_reference(z: FloatArray, c: Coefficients) -> tuple[FloatArray, FloatArray]:
    """Fluxes through the interior faces.

    ``fx[i, j]`` flows from (i, j) to (i+1, j), shape (nx-1, ny); ``fy[i, j]`` from (i, j)
    to (i, j+1), shape (nx, ny-1).
    """
    padded = np.pad(z, 1, mode="edge")
    a_x, b_x = z[:-1, :], z[1:, :]
    a_y, b_y = z[:, :-1], z[:, 1:]
    fx = -c.d * (b_x - a_x)
    fy = -c.d * (b_y - a_y)
    if c.scheme == "upwind":
        fx += np.where(c.cx >= 0.0, c.cx * a_x, c.cx * b_x)
        fy += np.where(c.cy >= 0.0, c.cy * a_y, c.cy * b_y)
        return fx, fy
    fx += c.cx * 0.5 * (a_x + b_x)
    fy += c.cy * 0.5 * (a_y + b_y)
    if c.scheme == "lax-wendroff":
        fx -= 0.5 * c.cx**2 * (b_x - a_x)
        fy -= 0.5 * c.cy**2 * (b_y - a_y)
        up, down = padded[1:-1, 2:], padded[1:-1, :-2]          # z[i, j±1], shape (nx, ny)
        dzdy = 0.25 * (up[:-1] + up[1:] - down[:-1] - down[1:])
        right, left = padded[2:, 1:-1], padded[:-2, 1:-1]       # z[i±1, j]
        dzdx = 0.25 * (right[:, :-1] + right[:, 1:] - left[:, :-1] - left[:, 1:])
        fx -= 0.5 * c.cx * c.cy * dzdy
        fy -= 0.5 * c.cx * c.cy * dzdx
    return fx, fy


def substep_reference(z: FloatArray, stepper: FieldStepper) -> FloatArray:
    """Readable numpy version of :meth:`FieldStepper.substep`, used to check the kernel.

    Parameters
    ----------
    z : ndarray, shape (nx, ny)
        The field before the substep.
    stepper : FieldStepper
        Supplies the coefficients, the boundary and the source.

    Returns
    -------
    ndarray, shape (nx, ny)
        A new array, the field after one substep.
    """
    fx, fy = _face_fluxes_reference(z, stepper.coefficients)
    net = np.zeros_like(z)
    net[1:, :] += fx
    net[:-1, :] -= fx
    net[:, 1:] += fy
    net[:, :-1] -= fy
    if stepper.boundary == "outflow":  # the wind carries z_wall out through outer faces
        c = stepper.coefficients
        net[0, :] -= max(-c.cx, 0.0) * z[0, :]
        net[-1, :] -= max(c.cx, 0.0) * z[-1, :]
        net[:, 0] -= max(-c.cy, 0.0) * z[:, 0]
        net[:, -1] -= max(c.cy, 0.0) * z[:, -1]
    out = z + net
    if stepper.source_per_substep is not None:
        out += stepper.source_per_substep
    if stepper.boundary == "dirichlet":
        out[0, :] = out[-1, :] = 0.0
        out[:, 0] = out[:, -1] = 0.0
    out[np.abs(out) < SUBNORMAL_FLUSH] = 0.0
    return out
