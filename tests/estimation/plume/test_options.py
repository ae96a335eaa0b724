"""The plume mapper's options live in its fields: a check, a doc and today's default each."""

import dataclasses

import pytest

from fieldseek.errors import ScenarioError
from fieldseek.estimation.plume.mapper import PlumeMapper
from fieldseek.estimation.plume.options import GateOptions, PlumeOptions
from fieldseek.options import build_options, option_rows, options_of

#: The defaults as they were before the options moved into field metadata (the episodes
#: are bit-identical only with these).
DEFAULTS = {
    "fill": "local-model", "max_sources": 8, "fit_window": 800, "initial_width": 5.0,
    "width_bounds": (0.5, 30.0),
    "quadrature_order": 12, "iterations": 1, "search_every": 5, "search_iterations": 3,
    "add_iterations": 3, "bic_margin": 10.0, "add_threshold": 6.0, "gate_low": 0.3,
    "gate_high": 1.0, "gate_seen": 2.0, "discrepancy": 0.0005, "discrepancy_power": 0.8,
    "wall_discrepancy": 0.0, "max_wind": 1.0,
    "misfit_radius": 3.0, "misfit_low": 6.0, "misfit_high": 24.0, "misfit_min_readings": 20,
    "growth_low": 0.1, "growth_high": 0.5, "stale_low": 0.25, "stale_high": 0.5,
    "stale_floor": 0.01, "unseen_sigmas": 3.0, "unseen_prior": 1.0, "unseen_every": 10,
    "unseen_floor": 1.0,
}


def test_every_field_but_the_name_is_an_option_with_a_doc_and_its_old_default():
    infos = options_of(PlumeMapper)
    assert infos == options_of(PlumeOptions)
    assert "name" not in infos
    fields = {f.name for f in dataclasses.fields(PlumeMapper) if f.init} - {"name", "checks"}
    gate = {f.name for f in dataclasses.fields(GateOptions)}
    assert set(infos) == fields | gate
    assert {key: info.default for key, info in infos.items()} == DEFAULTS
    for key, info in infos.items():
        assert info.doc and "\n" not in info.doc, key
        assert info.path == (("checks", key) if key in gate else (key,))
    mapper = PlumeMapper()
    assert mapper.name == "plume" and mapper.checks == GateOptions()
    for key, default in DEFAULTS.items():
        value = getattr(mapper.checks if key in gate else mapper, key)
        assert value == default and type(value) is type(default), key
    assert len(option_rows(PlumeMapper)) == len(DEFAULTS)


@pytest.mark.parametrize(("cls", "key", "value"), [
    (PlumeMapper, "max_sources", 0), (PlumeMapper, "max_sources", 65),
    (PlumeMapper, "iterations", 101), (PlumeMapper, "search_iterations", 0),
    (PlumeMapper, "add_iterations", 1000), (PlumeMapper, "quadrature_order", 0),
    (PlumeMapper, "quadrature_order", 10_000), (PlumeMapper, "search_every", 0),
    (PlumeMapper, "initial_width", 0.0), (PlumeMapper, "width_bounds", (0.0, 30.0)),
    (PlumeMapper, "width_bounds", (0.5,)), (PlumeMapper, "discrepancy_power", 0.0),
    (PlumeMapper, "discrepancy_power", 1.5), (PlumeMapper, "discrepancy", -1.0),
    (PlumeMapper, "max_wind", 1e6), (PlumeMapper, "fill", "nearest"),
    (PlumeMapper, "bic_margin", float("nan")), (PlumeMapper, "iterations", 2.0),
    (GateOptions, "unseen_sigmas", 0.0), (GateOptions, "stale_floor", 0.0),
    (GateOptions, "unseen_every", 0), (GateOptions, "misfit_radius", -1.0),
])
def test_a_value_outside_its_range_is_refused_naming_the_field(cls, key, value):
    with pytest.raises(ScenarioError, match=f"{cls.__name__}.{key} = "):
        cls(**{key: value})


@pytest.mark.parametrize(("cls", "low", "high"), [
    (PlumeMapper, "gate_low", "gate_high"), (GateOptions, "misfit_low", "misfit_high"),
    (GateOptions, "growth_low", "growth_high"), (GateOptions, "stale_low", "stale_high"),
])
def test_a_low_threshold_must_be_below_its_high_one(cls, low, high):
    with pytest.raises(ScenarioError, match=f"{low} = 2.0 must be below {high} = 1.0"):
        cls(**{low: 2.0, high: 1.0})
    with pytest.raises(ScenarioError, match=f"{low} = 1.0 must be below {high} = 1.0"):
        cls(**{low: 1.0, high: 1.0})  # the ramp between them would divide by zero


def test_the_width_bounds_are_ordered_and_the_checks_a_group():
    with pytest.raises(ScenarioError, match="width_bounds = .* low < high"):
        PlumeMapper(width_bounds=(30.0, 0.5))
    with pytest.raises(ScenarioError, match="checks = .* GateOptions"):
        PlumeMapper(checks={"misfit_radius": 2.0})


def test_values_are_normalised_as_a_scenario_table_would_be():
    mapper = PlumeMapper(initial_width=4, width_bounds=[1, 20], checks=GateOptions(
        misfit_low=5))
    assert mapper.initial_width == 4.0 and type(mapper.initial_width) is float
    assert mapper.width_bounds == (1.0, 20.0) and type(mapper.width_bounds) is tuple
    assert type(mapper.checks.misfit_low) is float
    # A switched-off test is a large finite threshold.
    assert PlumeMapper(gate_low=1e9, gate_high=2e9, gate_seen=1e9).gate_seen == 1e9


def test_a_table_builds_the_mapper_with_its_group_keys_in_the_same_table():
    mapper = build_options(PlumeMapper, {"max_sources": 2, "misfit_radius": 2.0,
                                         "unseen_every": 5, "fill": "interpolate"},
                           "estimation.plume")
    assert mapper == PlumeMapper(max_sources=2, fill="interpolate",
                                 checks=GateOptions(misfit_radius=2.0, unseen_every=5))
    with pytest.raises(ScenarioError, match="estimation.plume.max_sources = 65"):
        build_options(PlumeMapper, {"max_sources": 65}, "estimation.plume")
    with pytest.raises(ScenarioError, match="estimation.plume.sources: unknown key"):
        build_options(PlumeMapper, {"sources": 2}, "estimation.plume")
    with pytest.raises(ScenarioError, match="misfit_low = 30.0 must be below"):
        build_options(PlumeMapper, {"misfit_low": 30}, "estimation.plume")
