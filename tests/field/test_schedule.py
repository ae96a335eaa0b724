"""Sources that start late and stop: the release and the puff obey the clock."""

import numpy as np
import pytest

from fieldseek.field.grid import Grid
from fieldseek.field.schedule import SourceSchedule, stop_times
from fieldseek.field.simulation import truth_stepper_from
from fieldseek.field.sources import gaussian_sources

GRID = Grid(40, 40, 1.0)
POS = np.array([[20.0, 20.0]])


def _stepper(amplitude, rate, start, stop, dt=1.0, wind=(0.0, 0.0), boundary="neumann"):
    schedule = SourceSchedule(POS, np.array([amplitude]), np.array([rate]), np.array([3.0]),
                              np.array([start]), stop_times(np.array([stop])))
    return truth_stepper_from(GRID, 0.1, wind, dt, boundary, "auto", POS, np.array([rate]),
                              np.array([3.0]), schedule)


def test_release_runs_between_start_and_stop_only():
    rate_mass = gaussian_sources(GRID, POS, np.array([2.0]), np.array([3.0])).sum()
    stepper = _stepper(0.0, 2.0, start=10.0, stop=25.0)
    z = np.zeros(GRID.shape)
    masses = []
    for _ in range(40):
        stepper.advance(z, 1)
        masses.append(z.sum())
    masses = np.array(masses)  # after steps 1..40, i.e. at times 1..40
    assert np.all(masses[:10] == 0.0)                              # nothing before t = 10
    np.testing.assert_allclose(np.diff(masses[9:25]), rate_mass, rtol=1e-9)  # 10 <= t < 25
    np.testing.assert_allclose(masses[24:], masses[24], rtol=1e-12)  # stopped; walls hold it
    assert masses[24] == pytest.approx(15 * rate_mass, rel=1e-9)


def test_a_late_puff_appears_at_its_start_and_substeps_resolve_it():
    puff_mass = gaussian_sources(GRID, POS, np.array([5.0]), np.array([3.0])).sum()
    stepper = _stepper(5.0, 0.0, start=2.5, stop=0.0, dt=1.0, wind=(4.0, 0.0))
    assert stepper.substeps > 1
    z = np.zeros(GRID.shape)
    stepper.advance(z, 2)
    assert z.sum() == 0.0
    stepper.advance(z, 1)
    assert z.sum() == pytest.approx(puff_mass, rel=1e-9)  # Neumann walls: nothing leaves


def test_a_schedule_without_times_is_the_plain_stepper():
    schedule = SourceSchedule(POS, np.ones(1), np.ones(1), np.ones(1), np.zeros(1),
                              stop_times(np.zeros(1)))
    assert not schedule.timed
    plain = truth_stepper_from(GRID, 0.1, (0.0, 0.0), 1.0, "neumann", "auto", POS, np.ones(1),
                               np.ones(1), schedule)
    assert type(plain).__name__ == "FieldStepper"
