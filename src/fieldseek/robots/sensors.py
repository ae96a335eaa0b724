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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numpy.typing import NDArray

from fieldseek.field.grid import Grid, bilinear_kernel, sample_bilinear

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

SensingMode = Literal["point", "footprint"]
#: Sensing modes accepted by :class:`SensorModel` (``robots.sensing`` in a scenario).
SENSING_MODES: tuple[str, ...] = ("point", "footprint")
#: Tolerance, in cells, on whether a node lies on the edge of a footprint square.
_EDGE_TOL = 1e-9
#: Sub-cell robot positions averaged over by :func:`footprint_variance`.
_VARIANCE_SAMPLES = 256


def _apply_noise_and_faults(
    values: FloatArray,
    noise_std: float,
    rng: np.random.Generator,
    active: BoolArray | None,
    dropout: float,
) -> FloatArray:
    """Add Gaussian noise in place and blank missing readings with NaN."""
    if noise_std < 0.0 or not 0.0 <= dropout <= 1.0:
        raise ValueError(f"need noise_std >= 0 and 0 <= dropout <= 1, got {noise_std}, {dropout}")
    n = values.shape[0]
    normals = np.empty(n)
    rng.standard_normal(out=normals)
    uniforms = np.empty(n if dropout > 0.0 else 0)
    if dropout > 0.0:
        rng.random(out=uniforms)
    reporting = np.ones(n, dtype=np.bool_) if active is None else np.asarray(active, bool)
    noise_and_faults_kernel(values, noise_std, normals, uniforms, dropout, reporting)
    return values


@numba.njit(cache=True)
def noise_and_faults_kernel(values: FloatArray, noise_std: float, normals: FloatArray,
                            uniforms: FloatArray, dropout: float, active: BoolArray) -> None:
    """Compiled core of the noise and fault model, in place on ``values``.

    Parameters
    ----------
    values : ndarray, shape (N,)
        Noise-free readings; receives ``values + noise_std * normals``, NaN where missing.
    noise_std : float
        Standard deviation of the noise, concentration units.
    normals : ndarray, shape (N,)
        Standard normal draws.
    uniforms : ndarray, shape (N,)
        Uniform draws in [0, 1) deciding dropouts (ignored, may be empty, when
        ``dropout == 0``).
    dropout : float
        Probability that a reading goes missing.
    active : ndarray of bool, shape (N,)
        False for robots that stopped reporting.
    """
    for i in range(values.shape[0]):
        values[i] += noise_std * normals[i]
        if (dropout > 0.0 and uniforms[i] < dropout) or not active[i]:
            values[i] = np.nan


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
    return _apply_noise_and_faults(values, noise_std, rng, active, dropout)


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
    return _apply_noise_and_faults(values, noise_std, rng, active, dropout)


@dataclass(frozen=True)
class SensorModel:
    """The team's sensors, as configured by a scenario's ``[robots]`` table.

    Parameters
    ----------
    noise_std : float
        Standard deviation of the reading noise, concentration units.
    sensing : {"point", "footprint"}
        Sensing mode (``robots.sensing``).
    footprint_half_width : float
        Half-width h of the footprint square, domain units (``footprint`` mode only).
    dropout : float
        Per-reading probability of a missing reading.
    """

    noise_std: float
    sensing: SensingMode = "point"
    footprint_half_width: float = 0.0
    dropout: float = 0.0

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

    def read(
        self,
        truth: FloatArray,
        grid: Grid,
        positions: FloatArray,
        rng: np.random.Generator,
        active: BoolArray | None = None,
        out: FloatArray | None = None,
    ) -> FloatArray:
        """Take one reading per robot; see :func:`measure` and :func:`measure_footprint`.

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
            Buffer for the result.

        Returns
        -------
        ndarray, shape (N,)
            Readings, concentration units; NaN where missing.
        """
        if self.sensing == "footprint":
            return measure_footprint(
                truth, grid, positions, self.footprint_half_width, self.noise_std, rng,
                active=active, dropout=self.dropout, out=out,
            )
        return measure(
            truth, grid, positions, self.noise_std, rng,
            active=active, dropout=self.dropout, out=out,
        )
