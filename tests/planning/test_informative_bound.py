"""The oracle tour of ``informative_bound.py`` and the layouts of ``informative_layouts.py``."""

import sys
from pathlib import Path

import numpy as np
import pytest

import fieldseek as fs

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture(scope="module")
def bench(monkeypatch_module):
    monkeypatch_module.syspath_prepend(str(BENCHMARKS))
    import informative_bound
    import informative_layouts
    return informative_bound, informative_layouts


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()
    for name in ("informative_bound", "informative_layouts", "informative_study"):
        sys.modules.pop(name, None)


def test_the_oracle_visits_the_sources_in_the_shortest_order(bench, small_scenario):
    bound, _ = bench
    sc = small_scenario.with_overrides({
        "field.sources": [{"position": [40.0, 8.0], "amplitude": 5.0, "width": 4.0},
                          {"position": [12.0, 8.0], "amplitude": 5.0, "width": 4.0}],
        "run.steps": 60})
    sources = np.array([[40.0, 8.0], [12.0, 8.0]])
    planner = bound.OraclePlanner(sources, np.zeros((2, 2)), reach=2.0)
    res = fs.run_episode(sc, planner=planner, seed=0)
    speed = sc.robots.speed * sc.field.dt
    gap_near = np.hypot(*(res.center - sources[1]).T)
    gap_far = np.hypot(*(res.center - sources[0]).T)
    # First the near source (6, 6) → (12, 8), at full speed, until within the reach...
    first = int(np.argmax(gap_near <= 2.0))
    assert 0 < first <= int(np.ceil((gap_near[0] - 2.0) / speed)) + 1
    np.testing.assert_allclose(np.diff(gap_near[:first]), -speed, atol=0.05)
    # ...then the far one, and it holds there once within reach of it.
    last = int(np.argmax(gap_far <= 2.0))
    assert last > first
    assert np.all(np.diff(gap_far[first + 1:last]) < 0.0)
    assert np.allclose(res.center[last + 1:], res.center[last])


def test_the_oracle_aims_at_a_plume_where_the_wind_has_carried_it(bench, small_scenario):
    bound, _ = bench
    sc = small_scenario.with_overrides({"run.steps": 30})
    planner = bound.OraclePlanner(np.array([[30.0, 6.0]]), np.array([[0.0, 0.5]]), reach=1.0)
    res = fs.run_episode(sc, planner=planner, seed=0)
    heading = res.center[20] - res.center[19]
    aim = np.array([30.0, 6.0 + 0.5 * 19 * sc.field.dt]) - res.center[19]
    cos = heading @ aim / np.hypot(*heading) / np.hypot(*aim)
    assert cos > 0.999


def test_layouts_are_reproducible_and_inside_the_stated_ranges(bench):
    _, layouts = bench
    for i in range(6):
        first, again = layouts.layout(i), layouts.layout(i)
        assert first == again and len(first) == 2 + i % 2
        for s in first:
            assert all(15.0 <= x <= 85.0 for x in s["position"])
            assert 3.0 <= s["amplitude"] <= 10.0 and 6.0 <= s["width"] <= 8.0
    assert layouts.layout(0) != layouts.layout(2)


def test_set_values_are_read_as_toml(bench):
    _, layouts = bench
    assert layouts.parse_set(["planner.informative.prior=2", "planner.informative.radii=[1, 2]",
                              "estimation.method=\"enkf\""]) == {
        "planner.informative.prior": 2, "planner.informative.radii": [1, 2],
        "estimation.method": "enkf"}
