"""The frozen-sensor test: it flags a frozen reading, and not a robot on a flat field."""

from __future__ import annotations

import numpy as np
import pytest

from fieldseek.robots.sensor_health import FROZEN_WINDOW, SensorHealth

NOISE = 0.05
N = 4


def model_of(slope: float) -> np.ndarray:
    """A filter mean ``[z, ∇z, H]`` at the origin of a tilted plane."""
    return np.array([1.0, slope, 0.0, 0.0, 0.0, 0.0])


def drive(readings_at, steps: int, health: SensorHealth, moving: bool, slope: float) -> None:
    for k in range(steps):
        positions = np.array([[0.5 * k if moving else 0.0, float(i)] for i in range(N)])
        mean = model_of(slope)
        z = readings_at(k, positions)
        health.check(z, positions, np.ones(N, bool), mean, np.zeros(2), k)
        health.remember(mean, np.zeros(2), positions, z)


def test_a_frozen_reading_is_excluded_after_the_window_and_its_readings_blanked():
    rng = np.random.default_rng(0)
    health = SensorHealth(N, 1, NOISE)
    stuck_at = 30
    seen = []

    def readings(k, p):
        z = 1.0 + 0.2 * p[:, 0] + NOISE * rng.standard_normal(N)
        if k > stuck_at:
            z[1] = seen[stuck_at][1]
        seen.append(z.copy())
        return z

    drive(readings, 80, health, moving=True, slope=0.2)
    assert health.excluded_step.tolist() == [-1, stuck_at + FROZEN_WINDOW, -1, -1]
    assert health.trusted.tolist() == [True, False, True, True]
    z = np.ones(N)
    health.check(z, np.zeros((N, 2)), np.ones(N, bool), model_of(0.2), np.zeros(2), 81)
    assert np.isnan(z[1]) and np.isfinite(z[[0, 2, 3]]).all()


def test_a_robot_sitting_still_on_a_flat_field_is_not_flagged():
    rng = np.random.default_rng(1)
    health = SensorHealth(N, 1, NOISE)
    drive(lambda k, p: 2.0 + NOISE * rng.standard_normal(N), 5000, health, moving=False,
          slope=0.0)
    assert health.excluded_step.tolist() == [-1] * N


def test_a_filter_that_predicts_change_wrongly_does_not_flag_healthy_noisy_sensors():
    # After a burst the filter's prediction can be far off; the noise alone sets the bar.
    rng = np.random.default_rng(2)
    health = SensorHealth(N, 1, NOISE)
    drive(lambda k, p: 2.0 + NOISE * rng.standard_normal(N), 200, health, moving=True,
          slope=5.0)
    assert health.excluded_step.tolist() == [-1] * N


def test_without_noise_only_a_predicted_change_can_flag():
    flat = SensorHealth(N, 1, 0.0)
    drive(lambda k, p: np.full(N, 2.0), 100, flat, moving=True, slope=0.0)
    assert flat.excluded_step.tolist() == [-1] * N  # nothing changes, nothing is expected
    tilted = SensorHealth(N, 1, 0.0)

    def readings(k, p):
        z = 1.0 + 0.2 * p[:, 0]
        z[3] = 7.0  # frozen
        return z

    drive(readings, 100, tilted, moving=True, slope=0.2)
    assert tilted.excluded_step.tolist() == [-1, -1, -1, FROZEN_WINDOW]


def test_at_least_min_trusted_robots_stay_in_use():
    health = SensorHealth(N, 1, NOISE)
    drive(lambda k, p: np.full(N, 3.0), 100, health, moving=True, slope=0.2)  # all frozen
    assert (health.excluded_step >= 0).sum() == N - health.min_trusted


@pytest.mark.parametrize("per", [1, 49])
def test_a_frozen_camera_patch_is_flagged_slot_by_slot(per):
    rng = np.random.default_rng(3)
    health = SensorHealth(N, per, NOISE)
    frozen = rng.standard_normal(per)

    def readings(k, p):
        z = 1.0 + NOISE * rng.standard_normal(N * per)
        if k >= 5:
            z[:per] = frozen
        return z

    drive(readings, 40, health, moving=True, slope=0.2)
    assert health.excluded_step.tolist() == [5 + FROZEN_WINDOW, -1, -1, -1]
