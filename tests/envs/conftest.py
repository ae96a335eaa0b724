"""Small scenarios for the environment tests (episodes of a few dozen steps)."""

import pytest

import fieldseek as fs

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")


def small_overrides(steps: int = 30) -> dict:
    return {
        "domain.size": [40, 40],
        "field.sources": [{"position": [12.0, 14.0], "amplitude": 10.0, "width": 4.0},
                          {"position": [30.0, 28.0], "amplitude": 8.0, "width": 4.0}],
        "robots.start": [8.0, 8.0],
        "run.steps": steps,
        "run.record_every": 10,
        # The cheap mapper, named in the scenario (the envs' default is the scenario's):
        # these tests check the envs' plumbing, which is the same for every mapper.
        "estimation.method": "paper",
    }


@pytest.fixture(scope="session")
def small() -> fs.Scenario:
    return fs.load_scenario("paper").with_overrides(small_overrides())
