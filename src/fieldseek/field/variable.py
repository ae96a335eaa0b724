"""The stepper of a field whose θ varies in space and whose wind varies in space or in time.

``∂z/∂t = ∇·(θ(r) ∇z) − ∇·(v z) + s``, written as fluxes through the faces between nodes
(each node the centre of a cell of side Δ), so that with zero-flux walls the sum of ``z`` is
conserved to rounding whatever θ(r) and v. A face carries

* the diffusive flux ``−θ_f (z_b − z_a) / Δ`` with ``θ_f`` the mean of its two nodes' θ;
* the upwind advective flux ``v_f z_upwind`` with ``v_f`` the mean of its two nodes' wind
  component across it.

The scheme is first-order upwind (the constant-coefficient stepper's ``"upwind"``, which it
equals when θ and v are constant; tested), chosen because it stays positive with any
θ(r) ≥ 0 and v: under the substep length of :func:`stable_substep` every node's new value is
a sum of its old value and its neighbours' with weights ≥ 0. Where the wind is
divergence-free (uniform, or a table v(t)) the weights sum to 1 and the maximum principle
holds; a converging wind v(r) concentrates mass, as the equation says it must. That length is
set once from the largest θ and |v| the run can meet (for a wind table, its fastest row),
and ``dt`` is split into equal substeps below it, as :func:`~fieldseek.field.pde.make_stepper`
does. A wind table ``v(t)`` is read at the middle of each substep, linear between its rows
and constant beyond its ends. Walls are those of :mod:`fieldseek.field.pde`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.stepping import SubstepLoop

__all__ = ["VariableStepper", "WindTable", "make_variable_stepper", "stable_substep",
           "variable_substep_reference"]

_BOUNDARY_CODES = {"dirichlet": 0, "neumann": 1, "outflow": 2}
#: Values below this magnitude are flushed to zero (as the constant stepper does).
SUBNORMAL_FLUSH = 1e-300
#: Fraction of the stability limit used when substepping (as the constant stepper does).
STABILITY_SAFETY = 0.95
#: Refuse a dt that needs more substeps than this per step.
MAX_SUBSTEPS = 10_000


@dataclass(frozen=True)
class WindTable:
    """A uniform wind that changes in time: rows ``(t, v_x, v_y)``, linear between them.

    Attributes
    ----------
    times : ndarray, shape (R,)
        Strictly increasing times, time units.
    values : ndarray, shape (R, 2)
        The wind at each time, domain units per unit time.
    """

    times: FloatArray
    values: FloatArray

    def at(self, t: float) -> tuple[float, float]:
        """The wind at time ``t`` (constant before the first row and after the last)."""
        return (float(np.interp(t, self.times, self.values[:, 0])),
                float(np.interp(t, self.times, self.values[:, 1])))

    @property
    def fastest(self) -> FloatArray:
        """The row with the largest ``|v_x| + |v_y|``, shape (2,) (it bounds every time)."""
        return self.values[int(np.argmax(np.abs(self.values).sum(axis=1)))]


def _faces(node: FloatArray, axis: int) -> FloatArray:
    """Mean of the two nodes of each face across ``axis``."""
    a = np.moveaxis(node, axis, 0)
    return np.ascontiguousarray(np.moveaxis(0.5 * (a[:-1] + a[1:]), 0, axis))


def _face_sides(axis: int) -> tuple[tuple[slice, ...], tuple[slice, ...]]:
    """Index of the nodes below and above each face across ``axis``."""
    below, above = slice(None, -1), slice(1, None)
    return ((below, slice(None)), (above, slice(None))) if axis == 0 else (
        (slice(None), below), (slice(None), above))


def _walls(axis: int) -> tuple[tuple[int | slice, ...], tuple[int | slice, ...]]:
    """Index of the first and last node rows across ``axis`` (the two walls)."""
    every = slice(None)
    return ((0, every), (-1, every)) if axis == 0 else ((every, 0), (every, -1))


def stable_substep(theta: FloatArray, vx: FloatArray, vy: FloatArray, spacing: float,
                   boundary: str) -> float:
    """Largest substep under which every node's update is a mean with weights ≥ 0.

    Parameters
    ----------
    theta : ndarray, shape (nx, ny)
        θ at the nodes, length² per unit time (≥ 0).
    vx, vy : ndarray, shape (nx, ny)
        Wind components at the nodes, length per unit time.
    spacing : float
        Δ, domain units.
    boundary : str
        "dirichlet", "neumann" or "outflow" (outflow faces carry mass out too).

    Returns
    -------
    float
        ``1 / max_r (Σ_faces θ_f / Δ² + Σ_outward faces |v_f| / Δ)``, time units (``inf``
        when nothing moves).
    """
    rate = np.zeros(theta.shape)
    for axis, v in ((0, vx), (1, vy)):
        d = _faces(theta, axis) / spacing**2
        c = _faces(v, axis) / spacing
        lo, hi = _face_sides(axis)
        rate[lo] += d + np.maximum(c, 0.0)    # face above a node, flow leaving upward
        rate[hi] += d + np.maximum(-c, 0.0)   # face below a node, flow leaving downward
        if boundary == "outflow":
            first, last = _walls(axis)
            rate[first] += np.maximum(-v[first], 0.0) / spacing
            rate[last] += np.maximum(v[last], 0.0) / spacing
    top = float(rate.max())
    return math.inf if top == 0.0 else 1.0 / top


@numba.njit(cache=True)
def _variable_kernel(z: FloatArray, dfx: FloatArray, dfy: FloatArray, cfx: FloatArray,
                     cfy: FloatArray, cnx: FloatArray, cny: FloatArray, boundary: int,
                     src: FloatArray, use_src: bool, out: FloatArray) -> None:
    # Each node: the sum of its faces' fluxes (dimensionless d = θ_f h/Δ², c = v_f h/Δ).
    nx, ny = z.shape
    for i in range(nx):
        for j in range(ny):
            zc = z[i, j]
            net = 0.0
            if i > 0:
                a, c = z[i - 1, j], cfx[i - 1, j]
                net += -dfx[i - 1, j] * (zc - a) + (c * a if c >= 0.0 else c * zc)
            if i < nx - 1:
                b, c = z[i + 1, j], cfx[i, j]
                net -= -dfx[i, j] * (b - zc) + (c * zc if c >= 0.0 else c * b)
            if j > 0:
                a, c = z[i, j - 1], cfy[i, j - 1]
                net += -dfy[i, j - 1] * (zc - a) + (c * a if c >= 0.0 else c * zc)
            if j < ny - 1:
                b, c = z[i, j + 1], cfy[i, j]
                net -= -dfy[i, j] * (b - zc) + (c * zc if c >= 0.0 else c * b)
            if boundary == 2:
                if i == 0:
                    net -= max(-cnx[i, j], 0.0) * zc
                if i == nx - 1:
                    net -= max(cnx[i, j], 0.0) * zc
                if j == 0:
                    net -= max(-cny[i, j], 0.0) * zc
                if j == ny - 1:
                    net -= max(cny[i, j], 0.0) * zc
            v = zc + net
            if use_src:
                v += src[i, j]
            if boundary == 0 and (i == 0 or j == 0 or i == nx - 1 or j == ny - 1):
                v = 0.0
            out[i, j] = v if abs(v) >= SUBNORMAL_FLUSH else 0.0


@dataclass
class VariableStepper(SubstepLoop):
    """Advance a field with θ(r) and v(r) or v(t) by whole steps of ``dt``.

    Build it with :func:`make_variable_stepper`. It keeps its own clock (for a wind table)
    and starts at time 0: build a new one per run. Its interface is that of
    :class:`~fieldseek.field.pde.FieldStepper` (``advance``, ``advance_into``, ``substep``,
    ``substeps``, ``dt``, ``scheme``, ``stability_limit``, ``set_release``).

    Attributes
    ----------
    grid : Grid
        The node grid.
    theta : ndarray, shape (nx, ny)
        θ at the nodes, length² per unit time.
    wind : ndarray, shape (2, nx, ny)
        The wind at the nodes (the table's value at the current substep, with ``table``).
    table : WindTable or None
        A wind that changes in time, uniform in space.
    dt : float
        Step length, time units.
    substeps : int
        Substeps per step.
    stability_limit : float
        Largest stable substep, time units.
    boundary : str
        "dirichlet", "neumann" or "outflow".
    """

    grid: Grid
    theta: FloatArray
    wind: FloatArray
    table: WindTable | None
    dt: float
    substeps: int
    stability_limit: float
    boundary: str
    scheme: str = "upwind"
    substep_index: int = 0
    source_per_substep: FloatArray | None = None
    _d: tuple[FloatArray, FloatArray] = field(init=False, repr=False)
    _c: tuple[FloatArray, FloatArray] = field(init=False, repr=False)
    _cn: FloatArray = field(init=False, repr=False)
    _scratch: FloatArray = field(init=False, repr=False)
    _src: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h, spacing = self.dt / self.substeps, self.grid.spacing
        self._d = (_faces(self.theta, 0) * (h / spacing**2),
                   _faces(self.theta, 1) * (h / spacing**2))
        self._c = (np.empty_like(self._d[0]), np.empty_like(self._d[1]))
        self._cn = np.empty((2, *self.grid.shape))
        self._scratch = np.zeros(self.grid.shape)
        self._src = np.zeros((1, 1))
        self._set_wind_courants()

    @property
    def h(self) -> float:
        """Substep length, time units."""
        return self.dt / self.substeps

    def _set_wind_courants(self) -> None:
        k = self.h / self.grid.spacing
        for axis in (0, 1):
            if self.table is None:
                self._c[axis][...] = _faces(self.wind[axis], axis) * k
            else:  # uniform: every face the same
                self._c[axis].fill(self.wind[axis, 0, 0] * k)
        np.multiply(self.wind, k, out=self._cn)

    def _follow_table(self) -> None:
        if self.table is None:
            return
        vx, vy = self.table.at((self.substep_index + 0.5) * self.h)
        if vx != self.wind[0, 0, 0] or vy != self.wind[1, 0, 0]:
            self.wind[0].fill(vx)
            self.wind[1].fill(vy)
            self._set_wind_courants()

    def set_release(self, rate: FloatArray | None) -> None:
        """Make ``rate`` (shape (nx, ny), per unit time; None: none) the source term."""
        if rate is None:
            self.source_per_substep, self._src = None, np.zeros((1, 1))
        else:
            self.source_per_substep = np.ascontiguousarray(rate, dtype=np.float64) * self.h
            self._src = self.source_per_substep

    def substep(self, z: FloatArray, out: FloatArray) -> FloatArray:
        """One substep from ``z`` into ``out`` (distinct arrays); the clock moves on."""
        self._follow_table()
        _variable_kernel(z, self._d[0], self._d[1], self._c[0], self._c[1], self._cn[0],
                         self._cn[1], _BOUNDARY_CODES[self.boundary], self._src,
                         self.source_per_substep is not None, out)
        self.substep_index += 1
        return out


def make_variable_stepper(grid: Grid, theta: FloatArray, wind: FloatArray | WindTable,
                          dt: float, boundary: str,
                          source: FloatArray | None = None) -> VariableStepper:
    """Build the stepper of a field with θ(r) and a wind v(r) or v(t).

    Parameters
    ----------
    grid : Grid
        The node grid.
    theta : ndarray, shape (nx, ny)
        θ ≥ 0 at the nodes, length² per unit time.
    wind : ndarray, shape (2, nx, ny), or WindTable
        The wind at the nodes, or a uniform wind changing in time.
    dt : float
        Step length, time units (> 0).
    boundary : {"dirichlet", "neumann", "outflow"}
        The walls (see :mod:`fieldseek.field.pde`).
    source : ndarray, shape (nx, ny), optional
        Source term s, concentration per unit time.

    Returns
    -------
    VariableStepper
        The stepper; ``substeps`` tells how many substeps one ``dt`` takes.

    Raises
    ------
    ValueError
        When θ is negative somewhere, or ``dt`` needs more than ``MAX_SUBSTEPS`` substeps.
    """
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    if theta.shape != grid.shape or not np.all(theta >= 0.0):
        raise ValueError("θ must be >= 0 at every node, on the grid's shape")
    table = wind if isinstance(wind, WindTable) else None
    if table is not None:
        fastest = table.fastest
        nodes = np.broadcast_to(fastest[:, None, None], (2, *grid.shape))
        now = np.array(table.at(0.5 * dt))  # replaced at the first substep
        field_now = np.ascontiguousarray(np.broadcast_to(now[:, None, None], (2, *grid.shape)))
    else:
        nodes = field_now = np.ascontiguousarray(wind, dtype=np.float64)
    limit = stable_substep(theta, nodes[0], nodes[1], grid.spacing, boundary)
    substeps = 1 if dt <= limit else math.ceil(dt / (STABILITY_SAFETY * limit))
    if substeps > MAX_SUBSTEPS:
        raise ValueError(f"dt = {dt:g} needs {substeps} substeps (stability limit "
                         f"{limit:.3g} from the largest θ and |v|); choose a smaller dt")
    stepper = VariableStepper(grid, theta, np.array(field_now), table, float(dt), substeps,
                              limit, boundary)
    if source is not None:
        stepper.set_release(source)
    return stepper


def variable_substep_reference(z: FloatArray, stepper: VariableStepper) -> FloatArray:
    """Readable numpy version of :meth:`VariableStepper.substep` (at the stepper's wind).

    Parameters
    ----------
    z : ndarray, shape (nx, ny)
        The field before the substep.
    stepper : VariableStepper
        Supplies θ, the wind (its current value), the walls and the source.

    Returns
    -------
    ndarray, shape (nx, ny)
        A new array, the field after one substep (the stepper's clock does not move).
    """
    h, spacing = stepper.h, stepper.grid.spacing
    net = np.zeros_like(z)
    for axis in (0, 1):
        d = _faces(stepper.theta, axis) * (h / spacing**2)
        c = _faces(stepper.wind[axis], axis) * (h / spacing)
        a = np.take(z, np.arange(z.shape[axis] - 1), axis=axis)
        b = np.take(z, np.arange(1, z.shape[axis]), axis=axis)
        flux = -d * (b - a) + np.where(c >= 0.0, c * a, c * b)
        lo, hi = _face_sides(axis)
        net[lo] -= flux
        net[hi] += flux
        if stepper.boundary == "outflow":
            cn = stepper.wind[axis] * (h / spacing)
            first, last = _walls(axis)
            net[first] -= np.maximum(-cn[first], 0.0) * z[first]
            net[last] -= np.maximum(cn[last], 0.0) * z[last]
    out = z + net
    if stepper.source_per_substep is not None:
        out += stepper.source_per_substep
    if stepper.boundary == "dirichlet":
        out[0, :] = out[-1, :] = 0.0
        out[:, 0] = out[:, -1] = 0.0
    out[np.abs(out) < SUBNORMAL_FLUSH] = 0.0
    return out
