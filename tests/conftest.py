"""Shared fixtures: small scenarios that run an episode in well under a second."""

import pytest

import fieldseek as fs


def small_tree_overrides() -> dict:
    return {
        "domain.size": [50, 50],
        "field.sources": [{"position": [15.0, 18.0], "amplitude": 10.0, "width": 5.0},
                          {"position": [38.0, 36.0], "amplitude": 8.0, "width": 5.0}],
        "robots.start": [6.0, 6.0],
        "planner.destination_distance": 15.0,
        "run.steps": 80,
        "run.record_every": 20,
        # The paper's reconstruction (the compiled one): the fixture's tests are about the
        # loop; the other mappers' tests ask for theirs.
        "estimation.method": "paper",
    }


@pytest.fixture(scope="session")
def small_scenario() -> fs.Scenario:
    return fs.load_scenario("paper").with_overrides(small_tree_overrides())


class _Overflowing:
    """A truth stepper that puts an inf into the field from its ``at``-th step on."""

    def __init__(self, inner, at):
        self.inner, self.at, self.calls = inner, at, 0
        self.source_per_substep = inner.source_per_substep

    def advance_into(self, z, spare):
        self.calls += 1
        z, spare = self.inner.advance_into(z, spare)
        if self.calls >= self.at:
            z[3, 3] = float("inf")
        return z, spare


@pytest.fixture
def overflowing_truth(monkeypatch):
    """``overflowing_truth(at=k)``: the episode's true field overflows at step k (whatever the
    scenario's bounds allow, the runner's own guard is what is tested)."""
    from fieldseek.experiment import runner

    runner.load_step_kernels()  # the warm-up episode must not meet the overflow
    real = runner.make_truth_stepper

    def install(at):
        monkeypatch.setattr(runner, "make_truth_stepper", lambda sc: _Overflowing(real(sc), at))

    return install
