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
    }


@pytest.fixture(scope="session")
def small_scenario() -> fs.Scenario:
    return fs.load_scenario("paper").with_overrides(small_tree_overrides())
