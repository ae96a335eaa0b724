"""One episode step as two compiled calls: the runner's fast path.

The readable path is the components' public functions in the order of DESIGN.md §1:
``SensorModel.read`` → ``kalman.update`` → ``polygon_mask`` → ``VisitedMap.mark_mask`` →
``ViewScopeFill.apply`` → ``mapping_errors`` → the planner → ``FormationController.control``
→ ``FirstOrderDynamics.step`` → ``kalman.predict`` → the two PDE steps. Called one by one
from Python on arrays of 4 to 36 elements, those calls cost ~60 µs per step in call overhead
alone (argument conversion, small allocations, dispatch), more than the numerics. So the
runner calls :func:`observe_kernel` before the planner and :func:`move_kernel` after it.
Both only *sequence* the compiled cores that the public functions use
(``clean_reading_kernel`` or ``camera_kernel``, ``fault_kernel``, ``frozen_check_kernel``,
``update_in_place``, ``polygon_mask_kernel``, ``mark_kernel``, ``fill_kernel``,
``overwrite_nodes_kernel``, ``error_sums_kernel``,
``control_kernel``, ``euler_kernel``, ``predict_in_place``), so every numerical step has one
implementation. ``tests/experiment/test_step_kernels.py`` checks that episodes run through
these kernels equal episodes composed from the public functions.

The kernels take their buffers grouped in named tuples, each named for what it holds:
:class:`Team`, :class:`SensorBuffers`, :class:`FilterBuffers`,
:class:`~fieldseek.robots.sensor_health.HealthBuffers`,
:class:`~fieldseek.planning.visited.VisitedBuffers`, :class:`Record` and
:class:`KernelSettings`, built once where the buffers are allocated. Compiled callers (the
batched environment's kernel) pass the tuples as they are. From Python a named tuple is dear:
numba's dispatcher reads its class and field names on every call, ~1 µs per tuple against
~0.05 µs per array (and ~0.15 µs plus ~0.025 µs per item for a plain tuple), which would add
~6 µs to the observe call (~8 µs) and ~3 µs to the move call (~1.5 µs). So the runner calls
:func:`observe_entry` and :func:`move_entry`, which take the groups' fields one by one (in
the order :func:`spread` lays them out, once per episode) and build the tuples in compiled
code, where they cost nothing (the kernels are inlined there).

Scalars travel in two small settings arrays (numba's dispatcher costs ~0.17 µs per scalar
argument against ~0.08 µs per array), indexed by the names below; :func:`settings` builds
them. Per-step results go to one row of the runner's table, indexed by :data:`COLUMNS`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from fieldseek.estimation.kalman import predict_in_place, update_in_place
from fieldseek.estimation.paper.fill import fill_kernel, overwrite_nodes_kernel
from fieldseek.experiment.metrics import error_sums_kernel
from fieldseek.experiment.readings import (
    READING_ABSENT,
    READING_MISSING,
    READING_REJECTED,
    READING_USED,
)
from fieldseek.field.grid import BoolArray, FloatArray, bilinear_kernel, polygon_mask_kernel
from fieldseek.planning.visited import VisitedBuffers, mark_kernel
from fieldseek.robots.dynamics import euler_kernel
from fieldseek.robots.faults import (
    STUCK_CAPTURE,
    STUCK_FROZEN,
    STUCK_NONE,
    STUCK_ROBOT,
    burst_transition,
    fault_kernel,
)
from fieldseek.robots.formation import control_kernel
from fieldseek.robots.sensor_health import (
    HealthBuffers,
    frozen_check_kernel,
    remember_model_kernel,
)
from fieldseek.robots.sensors import camera_kernel, clean_reading_kernel

__all__ = ["COLUMNS", "FilterBuffers", "KernelSettings", "Record", "SensorBuffers", "Team",
           "error_row_kernel", "move_entry", "move_kernel", "observe_entry", "observe_kernel",
           "settings", "spread"]

#: Per-step quantities in the columns of the runner's table (one row per step).
COLUMNS = ("mapping_error", "normalized_error", "rmse", "centre_x", "centre_y",
           "value_estimate", "value_std", "gradient_x", "gradient_y", "gradient_std_x",
           "gradient_std_y", "value_true", "gradient_true_x", "gradient_true_y", "coverage",
           "diffusion_estimate", "advection_estimate_x", "advection_estimate_y",
           "expected_error", "rejected_readings")
(MAPPING_ERROR, NORMALIZED_ERROR, RMSE, CENTRE_X, CENTRE_Y, VALUE, VALUE_STD, GRAD_X, GRAD_Y,
 GRAD_STD_X, GRAD_STD_Y, VALUE_TRUE, GRAD_TRUE_X, GRAD_TRUE_Y, COVERAGE, DIFFUSION, ADVECTION_X,
 ADVECTION_Y, EXPECTED_ERROR, REJECTED) = range(len(COLUMNS))

#: Indices of the float settings; the filter's six process-noise terms follow ``PROCESS_NOISE``.
(SPACING, HALF_WIDTH, NOISE_STD, DROPOUT, MEASUREMENT_VAR, FOOTPRINT_VAR, GAIN, MAX_SPEED, DT,
 EXTENT_X, EXTENT_Y, THETA_DT, WIND_X, WIND_Y, GATE2, MODEL_VAR, OUTLIER_RATE, OUTLIER_AMP,
 BURST_FRACTION, BURST_ENTER, BURST_LEAVE, FROZEN_RATIO, PROCESS_NOISE) = range(23)
#: Indices of the integer settings. ``BURST_STATE`` is the one the kernel writes: whether the
#: last step was in a burst.
(FOOTPRINT, MIN_READINGS, FILL_MODE, CAMERA, SIDE, STUCK_STEP, MIN_TRUSTED,
 BURST_STATE) = range(8)



class Team(NamedTuple):
    """The robots as the step kernels move and read them.

    The batched environment keeps these groups with a leading B (slots) on every array.

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Robot positions, domain units (moved in place by the move kernels).
    offsets : ndarray, shape (N, 2)
        Formation slots about the centre, domain units.
    active : ndarray of bool, shape (N,)
        Robots still moving and reporting.
    """

    positions: FloatArray
    offsets: FloatArray
    active: BoolArray


class SensorBuffers(NamedTuple):
    """One step's sensor draws, the readings they make and the sensors' work memory.

    S is the reading slots per robot (1, or a camera patch's side²).

    Parameters
    ----------
    normals : ndarray, shape (N·S,)
        This step's standard normal draws for the reading noise (filled by the caller).
    uniforms : ndarray, shape (N·S,) or (0,)
        This step's dropout draws (empty when the dropout is 0).
    fault_draws : ndarray, shape (F + N·S',)
        The fault stream's draws: the burst chain's (F = 1 when bursts are on, else 0), then
        one per reading for the outliers (S' = S when they are on, else 0).
    readings : ndarray, shape (N·S,)
        Receives the readings, concentration units; NaN where missing (and for excluded
        robots).
    sensed_at : ndarray, shape (N·S, 2)
        Receives where each reading is taken, domain units: the robots, or the camera's
        nodes.
    frozen : ndarray, shape (S,)
        The stuck sensor's frozen reading, concentration units.
    origins : ndarray of int64, shape (N, 2)
        Work buffer: the camera patches' lowest node indices.
    seen : ndarray of bool, shape (side, side)
        Work buffer for marking a camera patch visited (side 1 without a camera).
    """

    normals: FloatArray
    uniforms: FloatArray
    fault_draws: FloatArray
    readings: FloatArray
    sensed_at: FloatArray
    frozen: FloatArray
    origins: np.ndarray
    seen: BoolArray


class FilterBuffers(NamedTuple):
    """The cooperative filter's belief, updated in place, and its work buffers.

    Parameters
    ----------
    mean : ndarray, shape (6,)
        ``[z, z_x, z_y, z_xx, z_xy, z_yy]`` at ``centre``: concentration units, per domain
        unit for the gradient, per domain unit² for the curvatures.
    cov : ndarray, shape (6, 6)
        Its covariance (the mean's units, squared).
    centre : ndarray, shape (2,)
        The expansion point (the formation centre), domain units.
    scratch_mean : ndarray, shape (6,)
        Work buffer.
    scratch_cov : ndarray, shape (6, 6)
        Work buffer.
    """

    mean: FloatArray
    cov: FloatArray
    centre: FloatArray
    scratch_mean: FloatArray
    scratch_cov: FloatArray


class Record(NamedTuple):
    """What the observe kernel records of each step.

    The reading log (``log_values``, ``log_at``, ``log_status``) may have zero rows
    (shape ``(0, 0)``, ``(0, 0, 2)``, ``(0, 0)``): nothing is logged then.

    Parameters
    ----------
    table : ndarray, shape (K+1, len(COLUMNS))
        One row per step of the quantities :data:`COLUMNS` names.
    robots : ndarray, shape (K+1, N, 2)
        The robot positions at each step, domain units.
    log_values : ndarray, shape (K+1, N·S)
        Each slot's reading as the sensor reported it (before the sensor-health test and
        the filter's gate), concentration units; NaN where missing.
    log_at : ndarray, shape (K+1, N·S, 2)
        Where each slot's reading was taken, domain units.
    log_status : ndarray of int8, shape (K+1, N·S)
        A status of :mod:`fieldseek.experiment.readings`, or ``READING_ABSENT`` (no
        reading: a lost robot's slot, or a camera slot outside Ω).
    """

    table: FloatArray
    robots: FloatArray
    log_values: FloatArray
    log_at: FloatArray
    log_status: np.ndarray


class KernelSettings(NamedTuple):
    """An episode's scalars for the step kernels, built by :func:`settings`.

    Parameters
    ----------
    floats : ndarray, shape (28,)
        Indexed by ``SPACING`` … ``FROZEN_RATIO`` (units as the arguments of
        :func:`settings`), then the filter's process noise in
        ``floats[PROCESS_NOISE:PROCESS_NOISE + 6]``.
    ints : ndarray of int64, shape (8,)
        Indexed by ``FOOTPRINT`` … ``BURST_STATE`` (the observe kernel writes
        ``BURST_STATE``).
    """

    floats: FloatArray
    ints: np.ndarray


def settings(*, spacing: float, half_width: float, noise_std: float, dropout: float,
             measurement_var: float, footprint_var: float, gain: float, max_speed: float,
             dt: float, extent: tuple[float, float], theta_dt: float,
             wind: tuple[float, float], footprint: bool, min_readings: int,
             fill_mode: int, process_noise: FloatArray, gate2: float = np.inf,
             model_var: float = 0.0, camera_side: int = 0, outlier_rate: float = 0.0,
             outlier_amplitude: float = 0.0,
             burst: tuple[float, float, float] = (0.0, 0.0, 1.0), stuck_step: int = 0,
             frozen_ratio: float = 0.0, min_trusted: int = 3) -> KernelSettings:
    """Pack an episode's constants for the kernels.

    Parameters
    ----------
    spacing : float
        Grid spacing, domain units.
    half_width : float
        Footprint (or camera) half-width, domain units.
    noise_std : float
        Reading noise standard deviation, concentration units.
    dropout : float
        Per-reading probability of a missing reading.
    measurement_var : float
        The filter's measurement variance.
    footprint_var : float
        The filter's footprint variance σ_f², length².
    gain : float
        Formation gain K, 1 / time.
    max_speed : float
        Robot speed limit, domain units per time.
    dt : float
        Step length, time units.
    extent : tuple of float
        ``(x_max, y_max)`` of Ω, domain units.
    theta_dt : float
        θ dt, length².
    wind : tuple of float
        Wind velocity v, domain units per time.
    footprint : bool
        Footprint sensing instead of point sensing.
    min_readings : int
        Fewest valid readings for a filter update.
    fill_mode : int
        ``FILL_CODES`` of the view-scope fill (``NO_FILL`` when the mapper is not ``paper``).
    process_noise : ndarray, shape (6,)
        The filter's process-noise intensity times dt.
    gate2 : float, optional
        Square of the filter's innovation gate (``inf``: none).
    model_var : float, optional
        The filter's model-error variance per ρ⁶.
    camera_side : int, optional
        Slots per side of a camera patch (0: no camera).
    outlier_rate : float, optional
        Per-reading spike probability.
    outlier_amplitude : float, optional
        Spike size, concentration units.
    burst : tuple of float, optional
        ``(fraction, enter, leave)`` of the burst chain (fraction 0: no bursts).
    stuck_step : int, optional
        Step from which robot ``STUCK_ROBOT``'s sensor repeats itself (0: never).
    frozen_ratio : float, optional
        The frozen-sensor test's ratio (0: no test).
    min_trusted : int, optional
        Robots the frozen-sensor test keeps in use.

    Returns
    -------
    KernelSettings
        ``floats`` (shape (28,)) and ``ints`` (shape (8,)).
    """
    floats = np.array([spacing, half_width, noise_std, dropout, measurement_var, footprint_var,
                       gain, max_speed, dt, extent[0], extent[1], theta_dt, wind[0], wind[1],
                       gate2, model_var, outlier_rate, outlier_amplitude, burst[0], burst[1],
                       burst[2], frozen_ratio, *process_noise], dtype=np.float64)
    ints = np.array([int(footprint), min_readings, fill_mode, int(camera_side > 0),
                     max(camera_side, 1), stuck_step, min_trusted, 0], dtype=np.int64)
    return KernelSettings(floats, ints)


@numba.njit(cache=True)
def _centre_of(positions: FloatArray, active: BoolArray) -> tuple[float, float]:
    """Mean position of the active robots (summed in index order, as numpy does for N < 8)."""
    sx, sy, n = 0.0, 0.0, 0
    for i in range(positions.shape[0]):
        if active[i]:
            sx += positions[i, 0]
            sy += positions[i, 1]
            n += 1
    return sx / n, sy / n


@numba.njit(cache=True)
def _active_rows(a: FloatArray, active: BoolArray) -> FloatArray:
    return a[active]


@numba.njit(cache=True)
def _log_raw(readings: FloatArray, sensed_at: FloatArray, k: int, record: Record) -> None:
    """Copy step ``k``'s readings as reported, and where they were taken, into the log."""
    for s in range(readings.shape[0]):
        record.log_values[k, s] = readings[s]
        record.log_at[k, s, 0], record.log_at[k, s, 1] = sensed_at[s, 0], sensed_at[s, 1]


@numba.njit(cache=True)
def _log_status(readings: FloatArray, sensed_at: FloatArray, active: BoolArray, per: int,
                k: int, record: Record) -> None:
    """Each logged slot's status once the health test and the filter's gate have run."""
    status = record.log_status
    for s in range(readings.shape[0]):
        if not active[s // per] or np.isnan(sensed_at[s, 0]):
            status[k, s] = READING_ABSENT
        elif np.isnan(record.log_values[k, s]):
            status[k, s] = READING_MISSING
        elif np.isnan(readings[s]):
            status[k, s] = READING_REJECTED
        else:
            status[k, s] = READING_USED


@numba.njit(cache=True, inline="always")
def observe_kernel(truth: FloatArray, estimate: FloatArray, k: int, team: Team,
                   sensors: SensorBuffers, belief: FilterBuffers, health: HealthBuffers,
                   visited: VisitedBuffers, record: Record, settings: KernelSettings) -> None:
    """Sense, update the filter, mark and fill Γ, and write row ``k`` of the record.

    Parameters
    ----------
    truth, estimate : ndarray, shape (nx, ny)
        True field and reconstruction (the fill writes into ``estimate``).
    k : int
        Step index.
    team : Team
        The robots (read: their positions and which are active).
    sensors : SensorBuffers
        This step's draws (filled by the caller); receives the readings and where they are
        taken.
    belief : FilterBuffers
        The filter's belief, updated in place.
    health : HealthBuffers
        The frozen-sensor test's memory, updated in place.
    visited : VisitedBuffers
        The visited flags and their sums, updated in place.
    record : Record
        Receives row ``k`` of the table and the positions of step ``k``.
    settings : KernelSettings
        The episode's settings (``ints[BURST_STATE]`` is updated).
    """
    floats, ints = settings.floats, settings.ints
    positions, active = team.positions, team.active
    readings, sensed_at = sensors.readings, sensors.sensed_at
    spacing = floats[SPACING]
    n = positions.shape[0]
    camera = ints[CAMERA] != 0
    per = ints[SIDE] * ints[SIDE] if camera else 1
    if camera:
        camera_kernel(truth, positions, spacing, floats[HALF_WIDTH], ints[SIDE], sensed_at,
                      sensors.origins, readings)
    else:
        clean_reading_kernel(truth, positions, spacing, ints[FOOTPRINT] != 0,
                             floats[HALF_WIDTH], readings)
        for i in range(n):
            sensed_at[i, 0], sensed_at[i, 1] = positions[i, 0], positions[i, 1]
    burst, first = False, 0
    fault_draws = sensors.fault_draws
    if floats[BURST_FRACTION] > 0.0:
        u = fault_draws[0]
        burst = u < floats[BURST_FRACTION] if k == 0 else burst_transition(
            ints[BURST_STATE] != 0, u, floats[BURST_ENTER], floats[BURST_LEAVE])
        ints[BURST_STATE] = int(burst)
        first = 1
    stuck, phase = STUCK_ROBOT if ints[STUCK_STEP] > 0 else -1, STUCK_NONE
    if stuck >= 0 and k >= ints[STUCK_STEP]:
        phase = STUCK_CAPTURE if k == ints[STUCK_STEP] else STUCK_FROZEN
    fault_kernel(readings, per, floats[NOISE_STD], sensors.normals, sensors.uniforms,
                 floats[DROPOUT], active, fault_draws[first:], floats[OUTLIER_RATE],
                 floats[OUTLIER_AMP], stuck, phase, sensors.frozen, burst)
    logging = record.log_values.shape[0] > 0
    if logging:
        _log_raw(readings, sensed_at, k, record)
    if floats[FROZEN_RATIO] > 0.0:
        frozen_check_kernel(readings, per, positions, active, health.trusted, health.previous,
                            health.model_previous, health.ring, health.ring_head,
                            health.ring_fill, belief.mean, belief.centre,
                            floats[NOISE_STD] ** 2, floats[FROZEN_RATIO], ints[MIN_TRUSTED],
                            health.excluded_step, k)
    cx, cy = _centre_of(positions, active)
    _, _, rejected = update_in_place(
        belief.mean, belief.cov, belief.centre, cx, cy, sensed_at, readings,
        floats[MEASUREMENT_VAR], floats[FOOTPRINT_VAR], ints[MIN_READINGS], floats[GATE2],
        floats[MODEL_VAR], belief.scratch_mean, belief.scratch_cov)
    if logging:
        _log_status(readings, sensed_at, active, per, k, record)
    if floats[FROZEN_RATIO] > 0.0:
        remember_model_kernel(belief.mean, belief.centre, positions, readings, per,
                              health.model_previous)
    alive = _active_rows(positions, active)
    i0, j0, mask = polygon_mask_kernel(alive, spacing, truth.shape[0], truth.shape[1])
    if mask.size > 0:
        mark_kernel(visited.mask, visited.sums, i0, j0, mask)
    if camera:
        side, seen, origins = ints[SIDE], sensors.seen, sensors.origins
        for i in range(n):
            for a in range(side):
                for b in range(side):
                    seen[a, b] = not np.isnan(readings[i * per + a * side + b])
            mark_kernel(visited.mask, visited.sums, origins[i, 0], origins[i, 1], seen)
        corners = np.full(alive.shape[0], np.nan)  # the fan's corners: the filter's model
    else:
        corners = readings[active]
    fill_kernel(ints[FILL_MODE], estimate, i0, j0, mask, spacing, np.array([cx, cy]),
                belief.mean, alive, corners, truth)
    if camera and ints[FILL_MODE] >= 0:
        overwrite_nodes_kernel(estimate, sensed_at, readings, spacing)
    table = record.table
    _record_row(truth, estimate, belief.mean, belief.cov, cx, cy, spacing, visited.sums,
                table[k])
    table[k, REJECTED] = rejected
    robots = record.robots
    for i in range(positions.shape[0]):
        robots[k, i, 0], robots[k, i, 1] = positions[i, 0], positions[i, 1]


@numba.njit(cache=True)
def observe_entry(truth: FloatArray, estimate: FloatArray, k: int, positions: FloatArray,
                  offsets: FloatArray, active: BoolArray, normals: FloatArray,
                  uniforms: FloatArray, fault_draws: FloatArray, readings: FloatArray,
                  sensed_at: FloatArray, frozen: FloatArray, origins: np.ndarray,
                  seen: BoolArray, mean: FloatArray, cov: FloatArray, centre: FloatArray,
                  scratch_mean: FloatArray, scratch_cov: FloatArray, trusted: BoolArray,
                  excluded_step: np.ndarray, previous: FloatArray, model_previous: FloatArray,
                  ring: FloatArray, ring_head: np.ndarray, ring_fill: np.ndarray,
                  mask: BoolArray, sums: np.ndarray, table: FloatArray, robots: FloatArray,
                  log_values: FloatArray, log_at: FloatArray, log_status: np.ndarray,
                  floats: FloatArray, ints: np.ndarray) -> None:
    """:func:`observe_kernel` called from Python: its groups come as their fields, in order.

    See the module docstring for why (``observe_entry(truth, estimate, k, *fields)`` with
    ``fields = spread(team, sensors, belief, health, visited, record, settings)``).

    Parameters
    ----------
    truth, estimate : ndarray, shape (nx, ny)
        As :func:`observe_kernel`.
    k : int
        Step index.
    positions, offsets, active : ndarray
        The fields of :class:`Team`.
    normals, uniforms, fault_draws, readings, sensed_at, frozen, origins, seen : ndarray
        The fields of :class:`SensorBuffers`.
    mean, cov, centre, scratch_mean, scratch_cov : ndarray
        The fields of :class:`FilterBuffers`.
    trusted, excluded_step, previous, model_previous, ring, ring_head, ring_fill : ndarray
        The fields of :class:`~fieldseek.robots.sensor_health.HealthBuffers`.
    mask, sums : ndarray
        The fields of :class:`~fieldseek.planning.visited.VisitedBuffers`.
    table, robots, log_values, log_at, log_status : ndarray
        The fields of :class:`Record`.
    floats, ints : ndarray
        The fields of :class:`KernelSettings`.
    """
    observe_kernel(truth, estimate, k, Team(positions, offsets, active),
                   SensorBuffers(normals, uniforms, fault_draws, readings, sensed_at, frozen,
                                 origins, seen),
                   FilterBuffers(mean, cov, centre, scratch_mean, scratch_cov),
                   HealthBuffers(trusted, excluded_step, previous, model_previous, ring,
                                 ring_head, ring_fill),
                   VisitedBuffers(mask, sums),
                   Record(table, robots, log_values, log_at, log_status),
                   KernelSettings(floats, ints))


@numba.njit(cache=True)
def error_row_kernel(truth: FloatArray, estimate: FloatArray, row: FloatArray) -> None:
    """Write the mapping error, its normalised value and the RMSE of ``estimate`` into ``row``.

    Parameters
    ----------
    truth, estimate : ndarray, shape (nx, ny)
        True field and map.
    row : ndarray, shape (len(COLUMNS),)
        One row of the runner's table; columns ``MAPPING_ERROR``, ``NORMALIZED_ERROR`` and
        ``RMSE`` are written.
    """
    abs_err, sq_err, mass = error_sums_kernel(truth, estimate)
    row[MAPPING_ERROR] = abs_err
    row[NORMALIZED_ERROR] = abs_err / mass if mass > 0.0 else np.nan
    row[RMSE] = np.sqrt(sq_err / truth.size)


#: E|e| = √(2/π) σ for a zero-mean Gaussian error of standard deviation σ.
MEAN_ABS_PER_SIGMA = float(np.sqrt(2.0 / np.pi))


@numba.njit(cache=True)
def expected_error_kernel(std: FloatArray, estimate: FloatArray) -> float:
    """The map's own estimate of its normalised mapping error, √(2/π) Σσ / Σ|ẑ|.

    Parameters
    ----------
    std, estimate : ndarray, shape (nx, ny)
        The mapper's per-node standard deviation and its map.

    Returns
    -------
    float
        Expected e_M / Σ|z| if the errors are Gaussian with that σ (NaN when ẑ is zero).
    """
    s, m = 0.0, 0.0
    for i in range(std.shape[0]):
        for j in range(std.shape[1]):
            s += std[i, j]
            m += abs(estimate[i, j])
    return MEAN_ABS_PER_SIGMA * s / m if m > 0.0 else np.nan


def expected_error(estimate: FloatArray, std: FloatArray, missing: float = 0.0) -> float:
    """The map's expected normalised e_M: (√(2/π) Σσ + missing) / Σ|ẑ|.

    Parameters
    ----------
    estimate : ndarray, shape (nx, ny)
        The map ẑ.
    std : ndarray, shape (nx, ny)
        σ of its modelled (Gaussian) error, concentration units.
    missing : float, optional
        Expected Σ|z − ẑ| of what the map leaves out (sources not yet found), concentration
        units summed over the nodes.

    Returns
    -------
    float
        Expected e_M / Σ|z| (NaN when ẑ is zero or σ is NaN).
    """
    base = expected_error_kernel(std, estimate)
    if missing == 0.0 or not np.isfinite(base):
        return base
    return base + missing / float(np.abs(estimate).sum())


@numba.njit(cache=True)
def _record_row(truth: FloatArray, estimate: FloatArray, kf_mean: FloatArray,
                kf_cov: FloatArray, cx: float, cy: float, spacing: float,
                visited_sums: np.ndarray, row: FloatArray) -> None:
    error_row_kernel(truth, estimate, row)
    row[CENTRE_X], row[CENTRE_Y] = cx, cy
    row[VALUE], row[VALUE_STD] = kf_mean[0], np.sqrt(kf_cov[0, 0])
    row[GRAD_X], row[GRAD_Y] = kf_mean[1], kf_mean[2]
    row[GRAD_STD_X], row[GRAD_STD_Y] = np.sqrt(kf_cov[1, 1]), np.sqrt(kf_cov[2, 2])
    # True value and central-difference gradient (width 2Δ) at the centre, bilinear.
    pts = np.empty((5, 2))
    for n in range(5):
        pts[n, 0], pts[n, 1] = cx, cy
    pts[1, 0] += spacing
    pts[2, 0] -= spacing
    pts[3, 1] += spacing
    pts[4, 1] -= spacing
    v = np.empty(5)
    bilinear_kernel(truth, pts, spacing, v)
    row[VALUE_TRUE] = v[0]
    row[GRAD_TRUE_X] = (v[1] - v[2]) / (2.0 * spacing)
    row[GRAD_TRUE_Y] = (v[3] - v[4]) / (2.0 * spacing)
    row[COVERAGE] = visited_sums[0] / truth.size


@numba.njit(cache=True, inline="always")
def move_kernel(team: Team, velocity: FloatArray, belief: FilterBuffers, table: FloatArray,
                k: int, settings: KernelSettings) -> None:
    """Formation control, one Euler step of the robots and the filter's prediction.

    Parameters
    ----------
    team : Team
        The robots; their positions are moved in place (inactive robots stay put).
    velocity : ndarray, shape (2,)
        The planner's centre velocity v_c, domain units per time.
    belief : FilterBuffers
        The filter's belief, predicted in place across the move.
    table : ndarray, shape (K+1, len(COLUMNS))
        Per-step table (``Record.table``); the centre of row ``k`` is where the move starts.
    k : int
        Step index.
    settings : KernelSettings
        The episode's settings.
    """
    floats, positions, active = settings.floats, team.positions, team.active
    cx, cy = table[k, CENTRE_X], table[k, CENTRE_Y]
    # The slots are about the centre of the robots that still move: a stopped robot's
    # position must not pull the formation's reference.
    u = np.empty_like(positions)
    control_kernel(positions, team.offsets, velocity, np.array([cx, cy]), floats[GAIN],
                    floats[MAX_SPEED], u)
    moved = np.empty_like(positions)
    dt = floats[DT]
    euler_kernel(positions, u, dt, floats[MAX_SPEED], active, floats[EXTENT_X],
                  floats[EXTENT_Y], moved)
    for i in range(positions.shape[0]):
        positions[i, 0], positions[i, 1] = moved[i, 0], moved[i, 1]
    nx, ny = _centre_of(positions, active)
    mx, my = nx - cx, ny - cy
    predict_in_place(belief.mean, belief.cov, belief.centre, mx, my,
                     mx - floats[WIND_X] * dt, my - floats[WIND_Y] * dt, floats[THETA_DT],
                     floats[PROCESS_NOISE:PROCESS_NOISE + 6], belief.scratch_mean,
                     belief.scratch_cov)


@numba.njit(cache=True)
def move_entry(velocity: FloatArray, k: int, positions: FloatArray, offsets: FloatArray,
               active: BoolArray, mean: FloatArray, cov: FloatArray, centre: FloatArray,
               scratch_mean: FloatArray, scratch_cov: FloatArray, table: FloatArray,
               floats: FloatArray, ints: np.ndarray) -> None:
    """:func:`move_kernel` called from Python: its groups come as their fields, in order.

    ``move_entry(velocity, k, *fields)`` with ``fields = spread(team, belief, (table,),
    settings)`` (see the module docstring).

    Parameters
    ----------
    velocity : ndarray, shape (2,)
        The planner's centre velocity v_c, domain units per time.
    k : int
        Step index.
    positions, offsets, active : ndarray
        The fields of :class:`Team`.
    mean, cov, centre, scratch_mean, scratch_cov : ndarray
        The fields of :class:`FilterBuffers`.
    table : ndarray, shape (K+1, len(COLUMNS))
        ``Record.table``.
    floats, ints : ndarray
        The fields of :class:`KernelSettings`.
    """
    move_kernel(Team(positions, offsets, active), velocity,
                FilterBuffers(mean, cov, centre, scratch_mean, scratch_cov), table, k,
                KernelSettings(floats, ints))


def spread(*groups: tuple[Any, ...]) -> tuple[Any, ...]:
    """The fields of ``groups``, in order: an ``*_entry``'s arguments after the per-call ones.

    Parameters
    ----------
    *groups : tuple
        Named tuples (or plain tuples) of buffers.

    Returns
    -------
    tuple
        Their fields, concatenated.
    """
    return tuple(field for group in groups for field in group)
