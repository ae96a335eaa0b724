"""The team's filter fed readings from outside: what the observe step does with readings.

:class:`TeamFilter` is the cooperative Kalman filter with the frozen-sensor test, on buffers
of its own (offline reconstruction) or on a loop's (the live session). One step's readings
go through :meth:`TeamFilter.observe` exactly as the runner's compiled observe call takes
them (``frozen_check_kernel``, ``update_in_place`` with its gate, ``remember_model_kernel``),
and :meth:`TeamFilter.predict` carries the belief across the team's move as ``move_kernel``
does. Both call the same compiled cores, so a run's readings fed here give the run's filter,
bit for bit (``tests/experiment/test_reconstruct.py``, ``test_live.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fieldseek.estimation.kalman import (
    CAMERA_MODEL_ERROR,
    CooperativeKF,
    predict_in_place,
    update_in_place,
)
from fieldseek.estimation.kalman import init as kf_init
from fieldseek.experiment.readings import READING_MISSING, READING_REJECTED, READING_USED
from fieldseek.field.grid import BoolArray, FloatArray
from fieldseek.robots.sensor_health import SensorHealth
from fieldseek.robots.sensors import SensingMode, SensorModel
from fieldseek.scenario import Scenario

__all__ = ["MIN_FILTER_NOISE_STD", "TeamFilter", "reading_status", "team_centre"]

#: Smallest measurement standard deviation given to the filter (as the runner's: a noiseless
#: reading would make the innovation covariance singular), concentration units.
MIN_FILTER_NOISE_STD = 1e-4


def team_centre(positions: FloatArray, active: BoolArray) -> tuple[float, float]:
    """Mean position of the active robots, summed in index order as the step kernel sums.

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Robot positions, domain units.
    active : ndarray of bool, shape (N,)
        The robots that count (at least one).

    Returns
    -------
    tuple of float
        ``(x, y)`` of the centre, domain units.
    """
    sx, sy, m = 0.0, 0.0, 0
    for i in np.flatnonzero(active):
        sx += float(positions[i, 0])
        sy += float(positions[i, 1])
        m += 1
    return sx / m, sy / m


def reading_status(reported: FloatArray, kept: FloatArray) -> np.ndarray:
    """Each reading's status from its value as reported and as the filter kept it.

    Parameters
    ----------
    reported : ndarray, shape (M,)
        Values before the frozen-sensor test and the gate (NaN: missing).
    kept : ndarray, shape (M,)
        The same after them (NaN: missing or rejected).

    Returns
    -------
    ndarray of int8, shape (M,)
        ``READING_MISSING``, ``READING_REJECTED`` or ``READING_USED``.
    """
    return np.where(np.isnan(reported), READING_MISSING,
                    np.where(np.isnan(kept), READING_REJECTED, READING_USED)).astype(np.int8)


@dataclass
class TeamFilter:
    """The cooperative filter and the frozen-sensor test of a team, stepped from outside.

    Attributes
    ----------
    kf : CooperativeKF
        The filter's hyperparameters.
    mean, cov, centre : ndarray, shapes (6,), (6, 6), (2,)
        The belief (updated in place).
    scratch_mean, scratch_cov : ndarray, shapes (6,), (6, 6)
        Work buffers.
    health : SensorHealth
        The frozen-sensor test's memory.
    wind : tuple of float
        The wind v the prediction shifts the field by, domain units per unit time.
    dt : float
        Step length, time units.
    theta_dt : float
        θ dt, length².
    """

    kf: CooperativeKF
    mean: FloatArray
    cov: FloatArray
    centre: FloatArray
    scratch_mean: FloatArray
    scratch_cov: FloatArray
    health: SensorHealth
    wind: tuple[float, float]
    dt: float
    theta_dt: float

    @classmethod
    def build(cls, sc: Scenario, noise_std: float, start: FloatArray,
              per_robot: int) -> TeamFilter:
        """The filter of ``sc``'s team as the runner builds it, its belief at ``start``.

        Parameters
        ----------
        sc : Scenario
            Sensing, team size, field parameters.
        noise_std : float
            The readings' noise standard deviation, concentration units.
        start : ndarray, shape (2,)
            The team's centre at step 0, domain units.
        per_robot : int
            Reading slots per robot.

        Returns
        -------
        TeamFilter
            A fresh belief and test.
        """
        robots, f = sc.robots, sc.field
        sensing: SensingMode = ("footprint" if robots.sensing == "footprint" else
                                "camera" if robots.sensing == "camera" else "point")
        sensor = SensorModel(robots.noise_std, sensing, robots.footprint_half_width,
                             robots.dropout, robots.camera_half_width)
        kf = CooperativeKF(measurement_std=max(noise_std, MIN_FILTER_NOISE_STD),
                           footprint_variance=sensor.footprint_variance(sc.grid.spacing),
                           model_error=CAMERA_MODEL_ERROR if robots.sensing == "camera"
                           else 0.0)
        belief = kf_init(kf, np.asarray(start, dtype=np.float64))
        return cls(kf, belief.mean, belief.cov, belief.centre, np.empty_like(belief.mean),
                   np.empty_like(belief.cov),
                   SensorHealth(robots.count, per_robot, robots.noise_std),
                   (float(f.advection[0]), float(f.advection[1])), float(f.dt),
                   float(f.diffusion * f.dt))

    def observe(self, k: int, positions: FloatArray, active: BoolArray, sensed: FloatArray,
                values: FloatArray, noise_std: float | None = None) -> tuple[float, float, int]:
        """Absorb one step's readings: the frozen-sensor test, the gated update, the memory.

        Parameters
        ----------
        k : int
            Step index.
        positions : ndarray, shape (N, 2)
            Robot positions, domain units.
        active : ndarray of bool, shape (N,)
            The robots that report (at least one).
        sensed : ndarray, shape (N·S, 2)
            Where each slot's reading was taken, domain units.
        values : ndarray, shape (N·S,)
            The readings as reported (NaN: missing); a reading the test or the gate rejects
            is set to NaN here.
        noise_std : float, optional
            This step's noise std (default: the filter's).

        Returns
        -------
        tuple
            ``(cx, cy, rejected)``: the team's centre and the readings the gate rejected.
        """
        self.health.check(values, positions, active, self.mean, self.centre, k)
        cx, cy = team_centre(positions, active)
        std = self.kf.measurement_std if noise_std is None else max(noise_std,
                                                                    MIN_FILTER_NOISE_STD)
        kf = self.kf
        _, _, rejected = update_in_place(
            self.mean, self.cov, self.centre, cx, cy, sensed, values, std * std,
            kf.footprint_variance, kf.min_readings, kf.gate2, kf.model_var,
            self.scratch_mean, self.scratch_cov)
        self.health.remember(self.mean, self.centre, positions, values)
        return cx, cy, int(rejected)

    def predict(self, move_x: float, move_y: float) -> None:
        """Carry the belief across the centre's move ``(move_x, move_y)`` and one step dt.

        Parameters
        ----------
        move_x, move_y : float
            The team centre's displacement, domain units.
        """
        wx, wy = self.wind
        predict_in_place(self.mean, self.cov, self.centre, move_x, move_y,
                         move_x - wx * self.dt, move_y - wy * self.dt, self.theta_dt,
                         self.kf.intensity * self.dt, self.scratch_mean, self.scratch_cov)
