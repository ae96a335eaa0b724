"""The true field of a scenario: its initial state, its stepper, and whole simulations.

The functional spelling of ``Scenario.initial_field`` and ``Scenario.truth_stepper``, and
:func:`simulate_field`, which runs the field alone. :mod:`fieldseek.field` takes plain
parameters; the scenario composes them; this module and the experiments sit above both.
"""

from __future__ import annotations

from fieldseek.field.grid import FloatArray
from fieldseek.field.replay import ReplayStepper
from fieldseek.field.simulation import TruthStepper, simulate, snapshot_steps
from fieldseek.scenario import Scenario

__all__ = ["initial_field", "make_truth_stepper", "simulate_field", "snapshot_steps"]


def initial_field(scenario: Scenario) -> FloatArray:
    """The scenario's true field at step 0, shape (nx, ny) (see ``Scenario.initial_field``)."""
    return scenario.initial_field()


def make_truth_stepper(scenario: Scenario) -> TruthStepper | ReplayStepper:
    """The stepper of the scenario's true field (see ``Scenario.truth_stepper``)."""
    return scenario.truth_stepper()


def simulate_field(scenario: Scenario, steps: int | None = None,
                   record_every: int | None = None) -> FloatArray:
    """Simulate the true field with no robots.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int, optional
        Number of steps of ``field.dt`` (default: ``run.steps``).
    record_every : int, optional
        When given, return snapshots every ``record_every`` steps instead of the last field.

    Returns
    -------
    ndarray, shape (nx, ny), or (T, nx, ny) with ``record_every``
        The field after ``steps`` steps; or the snapshots at steps 0, r, 2r, ... (and the last).
    """
    steps = scenario.run.steps if steps is None else int(steps)
    return simulate(scenario.truth_stepper(), scenario.initial_field(), steps, record_every)
