"""Robot sensors: noisy readings of the truth field, with faults (paper eq. (4)).

Each robot ``i`` reports ``p_i = z(r_i, k) + n_i`` with ``n_i ~ N(0, noise_std²)`` i.i.d.,
drawn from the generator passed in (never a global one). Two sensing modes:

- ``"point"`` (the paper): ``z(r_i)`` is interpolated bilinearly from the truth grid.
- ``"footprint"``: the mean of the truth at the nodes of the square of half-width ``h``
  about ``r_i`` (nodes with ``|x − x_i| <= h`` and ``|y − y_i| <= h``, clipped to the grid).
  A square that holds no node (``h`` below half a cell) falls back to the point reading.

Faults are modelled, not raised: a reading is missing (NaN) when the robot is inactive
(``active[i]`` False: it stopped reporting) or, independently, with probability ``dropout``.
Random numbers consumed per call: ``N`` standard normals, then ``N`` uniforms only when
``dropout > 0``, so a fixed seed reproduces a run bit for bit.

Camera sensing (``"camera"``): each robot reads *every* node of the square of half-width
``camera_half_width`` about it (the same node set as a footprint), each node reading with its
own noise and its own dropout. A robot's patch occupies a fixed block of
``S = camera_patch_side(h, spacing)²`` slots of the readings (``S = 1`` for the other modes),
slot ``(a, b)`` ↔ node ``(i0 + a, j0 + b)`` with ``(i0, j0)`` the lowest node index inside the
square; slots past the square or outside the grid are NaN (value and position). Per call:
``N·S`` normals, then ``N·S`` uniforms when ``dropout > 0``.

Faults beyond dropout (outliers, a stuck sensor, bursts of missing readings) are modelled in
:mod:`fieldseek.robots.faults`, drawn from their own generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numpy.typing import NDArray

from fieldseek.field.grid import Grid, bilinear_kernel, sample_bilinear
from fieldseek.robots.faults import (
    STUCK_ROBOT,
    FaultState,
    SensorFaults,
    apply_noise_and_faults,
    burst_transition,
    fault_kernel,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

SensingMode = Literal["point", "footprint", "camera"]
#: Sensing modes accepted by :class:`SensorModel` (``robots.sensing`` in a scenario).
SENSING_MODES: tuple[str, ...] = ("point", "footprint", "camera")
#: Tolerance, in cells, on whether a node lies on the edge of a footprint square.
_EDGE_TOL = 1e-9
#: Sub-cell robot positions averaged over by :func:`footprint_variance`.
_VARIANCE_SAMPLES = 256




@numba.njit(cache=True)
def _footprint_kernel(
    field: FloatArray, points: FloatArray, spacing: float, half_width: float, out: FloatArray
) -> None:
    nx, ny = field.shape
    for k in range(points.shape[0]):
        gx = points[k, 0] / spacing
        gy = points[k, 1] / spacing
        hw = half_width / spacing
        i0 = max(int(math.ceil(gx - hw - _EDGE_TOL)), 0)
        i1 = min(int(math.floor(gx + hw + _EDGE_TOL)), nx - 1)
        j0 = max(int(math.ceil(gy - hw - _EDGE_TOL)), 0)
        j1 = min(int(math.floor(gy + hw + _EDGE_TOL)), ny - 1)
        total = 0.0
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                total += field[i, j]
        count = max(i1 - i0 + 1, 0) * max(j1 - j0 + 1, 0)
        out[k] = total / count if count > 0 else np.nan


@numba.njit(cache=True)
def clean_reading_kernel(truth: FloatArray, positions: FloatArray, spacing: float,
                         footprint: bool, half_width: float, out: FloatArray) -> None:
    """Noise-free readings: bilinear point values, or footprint means (see the module doc).

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field, concentration units.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    spacing : float
        Grid spacing, domain units.
    footprint : bool
        Footprint sensing instead of point sensing.
    half_width : float
        Footprint half-width h, domain units (footprint sensing only).
    out : ndarray, shape (N,)
        Receives the readings, concentration units.
    """
    if not footprint:
        bilinear_kernel(truth, positions, spacing, out)
        return
    _footprint_kernel(truth, positions, spacing, half_width, out)
    for k in range(out.shape[0]):
        if np.isnan(out[k]):  # the square holds no node: the point reading
            bilinear_kernel(truth, positions[k : k + 1], spacing, out[k : k + 1])


def measure(
    truth: FloatArray,
    grid: Grid,
    positions: FloatArray,
    noise_std: float,
    rng: np.random.Generator,
    *,
    active: BoolArray | None = None,
    dropout: float = 0.0,
    out: FloatArray | None = None,
) -> FloatArray:
    """Noisy point readings ``p_i = z(r_i) + n_i`` (bilinear interpolation of the truth).

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field at the current step, concentration units.
    grid : Grid
        Its grid.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    noise_std : float
        Standard deviation of ``n_i``, concentration units.
    rng : numpy.random.Generator
        Source of the noise and of the dropouts.
    active : ndarray of bool, shape (N,), optional
        False for robots that stopped reporting (their reading is NaN). All active by default.
    dropout : float, optional
        Probability that a reading goes missing (NaN), independently per reading.
    out : ndarray, shape (N,), optional
        Buffer for the result.

    Returns
    -------
    ndarray, shape (N,)
        Readings, concentration units; NaN where missing.
    """
    values = sample_bilinear(truth, grid, positions, out=out)
    return apply_noise_and_faults(values, noise_std, rng, active, dropout)


def footprint_mean(
    truth: FloatArray, grid: Grid, positions: FloatArray, half_width: float,
    out: FloatArray | None = None,
) -> FloatArray:
    """Noise-free footprint reading: mean of the nodes in the square about each robot.

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field, concentration units.
    grid : Grid
        Its grid.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    half_width : float
        Half-width h of the square, domain units (>= 0).
    out : ndarray, shape (N,), optional
        Buffer for the result.

    Returns
    -------
    ndarray, shape (N,)
        Mean over the nodes of each square; the bilinear point value where a square holds
        no node. Concentration units.
    """
    if half_width < 0.0:
        raise ValueError(f"footprint half_width must be >= 0, got {half_width!r}")
    pts = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    if out is None:
        out = np.empty(pts.shape[0], dtype=np.float64)
    clean_reading_kernel(truth, pts, float(grid.spacing), True, float(half_width), out)
    return out


def footprint_variance(half_width: float, spacing: float) -> float:
    """Mean squared per-axis offset of a footprint's nodes from the robot.

    A footprint reading of a quadratic field is ``z + ½ σ_f² ∇²z`` on average (plus a
    zero-mean linear term when the node set is lopsided); this is that ``σ_f²``, averaged
    over the robot's position within a cell. It tends to ``h²/3`` for ``h ≫ spacing``.

    Parameters
    ----------
    half_width : float
        Half-width h of the square, domain units.
    spacing : float
        Grid spacing, domain units.

    Returns
    -------
    float
        ``σ_f²``, domain units² (0 when the square falls back to point sensing).
    """
    hw = half_width / spacing
    total = 0.0
    for u in (np.arange(_VARIANCE_SAMPLES) + 0.5) / _VARIANCE_SAMPLES:
        nodes = np.arange(np.ceil(u - hw - _EDGE_TOL), np.floor(u + hw + _EDGE_TOL) + 1)
        total += float(np.mean((nodes - u) ** 2)) if nodes.size else 0.0
    return total / _VARIANCE_SAMPLES * spacing**2


def measure_footprint(
    truth: FloatArray,
    grid: Grid,
    positions: FloatArray,
    half_width: float,
    noise_std: float,
    rng: np.random.Generator,
    *,
    active: BoolArray | None = None,
    dropout: float = 0.0,
    out: FloatArray | None = None,
) -> FloatArray:
    """Noisy footprint readings: :func:`footprint_mean` plus ``n_i``, with faults.

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field, concentration units.
    grid : Grid
        Its grid.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    half_width : float
        Half-width h of each robot's square, domain units.
    noise_std : float
        Standard deviation of ``n_i``, concentration units.
    rng : numpy.random.Generator
        Source of the noise and of the dropouts.
    active : ndarray of bool, shape (N,), optional
        False for robots that stopped reporting.
    dropout : float, optional
        Per-reading probability of a missing reading.
    out : ndarray, shape (N,), optional
        Buffer for the result.

    Returns
    -------
    ndarray, shape (N,)
        Readings, concentration units; NaN where missing.
    """
    values = footprint_mean(truth, grid, positions, half_width, out=out)
    return apply_noise_and_faults(values, noise_std, rng, active, dropout)


def camera_patch_side(half_width: float, spacing: float) -> int:
    """Nodes per side of the largest camera patch (the square of half-width h about a robot).

    Parameters
    ----------
    half_width : float
        Half-width h of the square, domain units (>= 0).
    spacing : float
        Grid spacing, domain units.

    Returns
    -------
    int
        ``floor(2h / spacing) + 1`` (with the edge tolerance): 7 for h = 3 cells.
    """
    return int(math.floor(2.0 * half_width / spacing + 2.0 * _EDGE_TOL)) + 1


@numba.njit(cache=True)
def camera_kernel(truth: FloatArray, positions: FloatArray, spacing: float, half_width: float,
                  side: int, nodes: FloatArray, origins: np.ndarray, out: FloatArray) -> None:
    """Noise-free camera readings: the truth at every node of each robot's square.

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field, concentration units.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    spacing : float
        Grid spacing, domain units.
    half_width : float
        Half-width h of the square, domain units.
    side : int
        Slots per side, :func:`camera_patch_side`.
    nodes : ndarray, shape (N·side², 2)
        Receives each slot's node position, domain units (NaN: no node in the square there).
    origins : ndarray of int64, shape (N, 2)
        Receives each patch's lowest node index ``(i0, j0)`` (it may lie outside the grid).
    out : ndarray, shape (N·side²,)
        Receives the truth at each slot's node (NaN where there is none).
    """
    nx, ny = truth.shape
    hw = half_width / spacing
    per = side * side
    for k in range(positions.shape[0]):
        gx, gy = positions[k, 0] / spacing, positions[k, 1] / spacing
        i0 = int(math.ceil(gx - hw - _EDGE_TOL))
        j0 = int(math.ceil(gy - hw - _EDGE_TOL))
        i1 = min(int(math.floor(gx + hw + _EDGE_TOL)), nx - 1)
        j1 = min(int(math.floor(gy + hw + _EDGE_TOL)), ny - 1)
        origins[k, 0], origins[k, 1] = i0, j0
        for a in range(side):
            i = i0 + a
            for b in range(side):
                j = j0 + b
                s = k * per + a * side + b
                if 0 <= i <= i1 and 0 <= j <= j1:
                    nodes[s, 0], nodes[s, 1] = i * spacing, j * spacing
                    out[s] = truth[i, j]
                else:
                    nodes[s, 0], nodes[s, 1] = np.nan, np.nan
                    out[s] = np.nan


def camera_patch(truth: FloatArray, grid: Grid, positions: FloatArray, half_width: float,
                 ) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Noise-free camera patches of the robots (see the module doc for the slot layout).

    Parameters
    ----------
    truth : ndarray, shape (nx, ny)
        True field, concentration units.
    grid : Grid
        Its grid.
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    half_width : float
        Half-width h of each square, domain units (>= 0).

    Returns
    -------
    values : ndarray, shape (N·S,)
        The truth at each slot's node, concentration units (NaN: no node).
    nodes : ndarray, shape (N·S, 2)
        Each slot's node position, domain units (NaN: no node).
    origins : ndarray of int64, shape (N, 2)
        Each patch's lowest node index ``(i0, j0)``.
    """
    if half_width < 0.0:
        raise ValueError(f"camera half_width must be >= 0, got {half_width!r}")
    pts = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    side = camera_patch_side(half_width, grid.spacing)
    n = pts.shape[0] * side * side
    values, nodes = np.empty(n), np.empty((n, 2))
    origins = np.empty((pts.shape[0], 2), dtype=np.int64)
    camera_kernel(truth, pts, float(grid.spacing), float(half_width), side, nodes, origins,
                  values)
    return values, nodes, origins


@dataclass(frozen=True)
class SensorModel:
    """The team's sensors, as configured by a scenario's ``[robots]`` table.

    Parameters
    ----------
    noise_std : float
        Standard deviation of the reading noise, concentration units.
    sensing : {"point", "footprint", "camera"}
        Sensing mode (``robots.sensing``).
    footprint_half_width : float
        Half-width h of the footprint square, domain units (``footprint`` mode only).
    dropout : float
        Per-reading probability of a missing reading.
    camera_half_width : float
        Half-width of the camera's square, domain units (``camera`` mode only).
    faults : SensorFaults
        Outliers, stuck sensor and bursts (none by default).
    """

    noise_std: float
    sensing: SensingMode = "point"
    footprint_half_width: float = 0.0
    dropout: float = 0.0
    camera_half_width: float = 0.0
    faults: SensorFaults = SensorFaults()

    def __post_init__(self) -> None:
        if self.sensing not in SENSING_MODES:
            raise ValueError(f"robots.sensing must be one of {SENSING_MODES}, got {self.sensing!r}")

    def footprint_variance(self, spacing: float) -> float:
        """Per-axis second moment of the sensed nodes about the robot, domain units².

        See :func:`footprint_variance`; 0 for point sensing. Pass it to
        :class:`fieldseek.estimation.CooperativeKF` as ``footprint_variance``.

        Parameters
        ----------
        spacing : float
            Grid spacing, domain units.

        Returns
        -------
        float
            The variance, domain units².
        """
        if self.sensing != "footprint":
            return 0.0
        return footprint_variance(self.footprint_half_width, spacing)

    def slots_per_robot(self, spacing: float) -> int:
        """Readings per robot and step: ``camera_patch_side²`` for a camera, else 1.

        Parameters
        ----------
        spacing : float
            Grid spacing, domain units.

        Returns
        -------
        int
            The slots S per robot.
        """
        if self.sensing != "camera":
            return 1
        return camera_patch_side(self.camera_half_width, spacing) ** 2

    def fault_state(self, spacing: float) -> FaultState:
        """A fresh :class:`FaultState` for an episode (nothing frozen, no burst).

        Parameters
        ----------
        spacing : float
            Grid spacing, domain units.

        Returns
        -------
        FaultState
            The state :meth:`read` updates.
        """
        return FaultState(np.full(self.slots_per_robot(spacing), np.nan))

    def reading_positions(self, grid: Grid, positions: FloatArray) -> FloatArray:
        """Where each reading of :meth:`read` is taken.

        Parameters
        ----------
        grid : Grid
            The grid.
        positions : ndarray, shape (N, 2)
            Robot positions, domain units.

        Returns
        -------
        ndarray, shape (N·S, 2)
            The robots themselves (S = 1), or each camera slot's node (NaN: no node).
        """
        if self.sensing != "camera":
            return np.array(positions, dtype=np.float64).reshape(-1, 2)
        return camera_patch(np.zeros(grid.shape), grid, positions, self.camera_half_width)[1]

    def read(
        self,
        truth: FloatArray,
        grid: Grid,
        positions: FloatArray,
        rng: np.random.Generator,
        active: BoolArray | None = None,
        out: FloatArray | None = None,
        *,
        step: int = 0,
        fault_rng: np.random.Generator | None = None,
        state: FaultState | None = None,
    ) -> FloatArray:
        """Take one step's readings; see :func:`measure`, :func:`measure_footprint`, the camera.

        Parameters
        ----------
        truth : ndarray, shape (nx, ny)
            True field, concentration units.
        grid : Grid
            Its grid.
        positions : ndarray, shape (N, 2)
            Robot positions, domain units.
        rng : numpy.random.Generator
            Source of noise and dropouts.
        active : ndarray of bool, shape (N,), optional
            False for robots that stopped reporting.
        out : ndarray, shape (N,), optional
            Buffer for the result (point and footprint sensing without faults only).
        step : int, optional
            Step index k (the stuck sensor and the bursts depend on it).
        fault_rng : numpy.random.Generator, optional
            Source of the outlier and burst draws; needed when those faults are on.
        state : FaultState, optional
            The faults' memory (from :meth:`fault_state`); needed when any fault is on.

        Returns
        -------
        ndarray, shape (N·S,)
            Readings, concentration units; NaN where missing (S = 1 but for a camera).
        """
        f = self.faults
        plain = (f.outlier_rate == 0.0 and f.stuck_step == 0 and f.burst_dropout == 0.0
                 and self.sensing != "camera")
        if plain and self.sensing == "footprint":
            return measure_footprint(
                truth, grid, positions, self.footprint_half_width, self.noise_std, rng,
                active=active, dropout=self.dropout, out=out,
            )
        if plain:
            return measure(
                truth, grid, positions, self.noise_std, rng,
                active=active, dropout=self.dropout, out=out,
            )
        pts = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
        if self.sensing == "camera":
            values = camera_patch(truth, grid, pts, self.camera_half_width)[0]
        elif self.sensing == "footprint":
            values = footprint_mean(truth, grid, pts, self.footprint_half_width)
        else:
            values = sample_bilinear(truth, grid, pts)
        n, per = values.shape[0], self.slots_per_robot(grid.spacing)
        normals = np.empty(n)
        rng.standard_normal(out=normals)
        uniforms = np.empty(n if self.dropout > 0.0 else 0)
        if self.dropout > 0.0:
            rng.random(out=uniforms)
        if state is None:
            raise ValueError("sensor faults need the episode's FaultState "
                             "(SensorModel.fault_state)")
        burst, spikes = False, np.empty(0)
        if f.burst_dropout > 0.0 or f.outlier_rate > 0.0:
            if fault_rng is None:
                raise ValueError("outliers and bursts need their generator (fault_rng)")
            if f.burst_dropout > 0.0:
                u = float(fault_rng.random())
                state.burst = burst = bool(u < f.burst_dropout) if step == 0 else bool(
                    burst_transition(state.burst, u, f.burst_enter, f.burst_leave))
            if f.outlier_rate > 0.0:
                spikes = np.empty(n)
                fault_rng.random(out=spikes)
        reporting = np.ones(pts.shape[0], dtype=np.bool_) if active is None else np.asarray(
            active, bool)
        fault_kernel(values, per, self.noise_std, normals, uniforms, self.dropout, reporting,
                     spikes, f.outlier_rate, f.outlier_scale * self.noise_std,
                     STUCK_ROBOT if f.stuck_step > 0 else -1, f.stuck_phase(step),
                     state.frozen, burst)
        return values
