"""The memory estimates' formulas against an independent computation (issue 26): what each
term holds, how the compare estimate grows with the workers and the runs, and the checks
refusing exactly above the limit."""

import math

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.experiment import limits
from fieldseek.experiment.step_kernels import COLUMNS
from fieldseek.field.simulation import snapshot_steps

FLOAT = 8


def _scenario(**over):
    base = {"domain.size": [37, 29], "robots.count": 5, "run.steps": 123,
            "run.record_every": 7, "robots.start": [8.0, 8.0],
            "field.sources": [{"position": [15.0, 12.0], "amplitude": 5.0, "width": 4.0}]}
    return fs.load_scenario("paper").with_overrides({**base, **over})


def _episode(sc, steps=None):
    """The documented estimate, term by term, from the scenario's own numbers."""
    k = sc.run.steps if steps is None else steps
    nx, ny = sc.grid.shape
    grid = nx * ny * FLOAT
    table = (k + 1) * (2 * len(COLUMNS) + 2 * sc.robots.count + 1) * FLOAT
    snaps = 3 * (len(snapshot_steps(k, sc.run.record_every)) + 1) * grid
    members = 2 * sc.estimation.mapper.ensemble if sc.estimation.method == "enkf" else 0
    # the reading log, one slot per robot (point sensing): while running a value, a position
    # and a status (8 + 16 + 1 bytes), in the result five float64 columns, the robot (int64)
    # and the status (int8)
    readings = (k + 1) * sc.robots.count * ((8 + 16 + 1) + (5 * 8 + 8 + 1))
    return table + snaps + (10 + members) * grid + readings


@pytest.mark.parametrize("over", [{}, {"run.steps": 140, "run.record_every": 7},
                                  {"estimation.method": "enkf", "estimation.enkf.ensemble": 48},
                                  {"robots.count": 9, "domain.size": [50, 20]}])
def test_the_episode_estimate_is_its_documented_sum(over):
    sc = _scenario(**over)
    assert limits.episode_bytes(sc) == _episode(sc)
    assert limits.episode_bytes(sc, 77) == _episode(sc, 77)


def test_the_compare_estimate_scales_with_the_workers_and_the_runs():
    sc = _scenario()
    one = limits.episode_bytes(sc)
    per_run = (sc.run.steps + 1) * 40  # a curve of Python floats and its table row
    for workers in (1, 2, 3, 8):
        for runs in (1, 10, 1000):
            assert limits.comparison_bytes(sc, runs, workers) == workers * one + runs * per_run
    # an extra worker costs one episode, an extra run one curve
    assert limits.comparison_bytes(sc, 10, 4) - limits.comparison_bytes(sc, 10, 3) == one


def test_the_simulation_estimate_is_its_snapshot_stack_and_working_grids():
    sc = _scenario()
    grid = math.prod(sc.grid.shape) * FLOAT
    for steps, every in ((10, 1), (100, 7), (5, 100)):
        expect = (len(snapshot_steps(steps, every)) + 10) * grid
        assert limits.simulation_bytes(sc, steps, every) == expect


def test_check_episode_refuses_exactly_above_the_limit_on_the_workers():
    sc = _scenario()
    need = 3 * _episode(sc)
    assert limits.check_episode(sc, workers=3, limit=need) == need
    with pytest.raises(limits.ResourceLimitError, match="on 3 workers"):
        limits.check_episode(sc, workers=3, limit=need - 1)
    limits.check_memory(need, "x", limit=need)
    with pytest.raises(limits.ResourceLimitError):
        limits.check_memory(need + 1, "x", limit=need)


@pytest.mark.parametrize("steps", range(0, 40))
def test_snapshot_count_is_the_number_of_marked_steps(steps):
    for every in (1, 2, 3, 7, 13, 50):
        marks = np.unique([k for k in range(steps + 1) if k % every == 0] + [steps])
        assert limits.snapshot_count(steps, every) == len(marks)


def test_an_ensemble_mappers_members_are_counted():
    # [estimation.enkf] ensemble is the mapper's option: 2 grids (member, forecast) each.
    # (The estimate once read it from the section, where it no longer is: 0 members.)
    small, large = (_scenario(**{"estimation.method": "enkf", "estimation.enkf.ensemble": n})
                    for n in (48, 96))
    grid = math.prod(small.grid.shape) * FLOAT
    assert limits.episode_bytes(large) - limits.episode_bytes(small) == 2 * 48 * grid
