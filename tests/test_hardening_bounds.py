"""Every numeric option is bounded, its rule says its range, and a run honours the range.

The values are drawn across and beyond each option's declared range, read from the option
tables themselves (:func:`fieldseek.options.options_of`): out of range ⇒ ScenarioError naming
the key; in range ⇒ the scenario loads (or a cross-key check names the key) and a short run
ends with finite numbers or one EpisodeError line.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fieldseek as fs
from fieldseek.checks import MAX_REAL, MIN_POSITIVE
from fieldseek.errors import EpisodeError
from fieldseek.options import options_of
from fieldseek.scenario.config import (
    DomainConfig,
    EstimationConfig,
    FieldConfig,
    PlannerConfig,
    RobotsConfig,
    RunConfig,
    SourceConfig,
)


def _tables() -> list[tuple[str, type]]:
    from fieldseek.estimation.registry import MAPPERS
    from fieldseek.planning.registry import SHARED, STRATEGIES

    out = [("domain", DomainConfig), ("field", FieldConfig), ("field.sources", SourceConfig),
           ("robots", RobotsConfig), ("planner", PlannerConfig), ("estimation", EstimationConfig),
           ("run", RunConfig)]
    out += [("planner", cls) for cls in SHARED]
    out += [(f"planner.{n}", STRATEGIES.get(n)) for n in STRATEGIES.names()
            if STRATEGIES.options(n)]
    out += [(f"estimation.{n}", MAPPERS.get(n)) for n in MAPPERS.names() if MAPPERS.options(n)]
    return out


#: A numeric range read from a rule's text: (integer?, lo, lo included, hi, hi included).
_NUM = r"(-?[0-9.]+(?:e[+-]?[0-9]+)?)"


def _range(rule: str) -> tuple[bool, float, bool, float, bool] | None:
    if m := re.search(r"an integer >= (-?[0-9]+)(?: and <= ([0-9]+))?", rule):
        return True, int(m[1]), True, int(m[2]) if m[2] else 2**63 - 1, True
    if m := re.search(rf"number (>=|>) {_NUM} and (<=|<) {_NUM}", rule):
        return False, float(m[2]), m[1] == ">=", float(m[4]), m[3] == "<="
    if m := re.search(rf"numbers?, each >= {_NUM} and <= {_NUM}", rule):
        return False, float(m[1]), True, float(m[2]), True
    if "a number in [0, 1]" in rule:
        return False, 0.0, True, 1.0, True
    if "a number in [0, 1)" in rule:
        return False, 0.0, True, 1.0, False
    return None


NUMERIC = [(table, info) for table, cls in _tables() for info in options_of(cls).values()
           if _range(info.rule) is not None]


def test_every_option_table_is_read_and_every_number_has_a_range():
    """No numeric option is left without a stated range (a rule the parser cannot read
    would hide an unbounded one)."""
    keys = {(t, i.key) for t, i in NUMERIC}
    assert ("planner.informative", "radii") in keys and ("robots", "outlier_scale") in keys
    assert ("estimation.plume", "discrepancy") in keys and ("run", "seed") in keys
    for table, cls in _tables():
        for info in options_of(cls).values():
            if "number" in info.rule or "integer" in info.rule:
                assert _range(info.rule) is not None, (table, info.key, info.rule)
                _, lo, _, hi, _ = _range(info.rule)
                assert lo >= -MAX_REAL and hi <= 2.0**63, (table, info.key, info.rule)


def _wrap(info, v):
    rule = info.rule
    if "list of two" in rule:
        return [v, v]
    if "list of 1 to" in rule:
        return [v]
    return v


def _inside(rng, v) -> bool:
    is_int, lo, lo_in, hi, hi_in = rng
    if not is_int:
        v = float(v)
    return (v > lo or (lo_in and v == lo)) and (v < hi or (hi_in and v == hi))


def _overrides(table: str, key: str, value) -> tuple[dict, str]:
    if table == "field.sources":
        return {"field.sources": [{"position": [12.0, 12.0], key: value}]}, \
            f"field.sources[0].{key}"
    out = {f"{table}.{key}": value}
    if table.startswith("planner."):
        out["planner.strategy"] = table.split(".")[1]
    if table.startswith("estimation."):
        out["estimation.method"] = table.split(".")[1]
    return out, f"{table}.{key}"


TINY = {"domain.size": [24, 24], "field.sources": [{"position": [12.0, 12.0]}],
        "robots.start": [6.0, 6.0], "run.steps": 3, "run.record_every": 2}

_WIDE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, MIN_POSITIVE, MIN_POSITIVE / 2, MAX_REAL,
                     MAX_REAL * 1.0001, 1e300, -1e300, 1e308, 2.0**63, 0.5, 1.0, 9.0]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([2**63 - 1, 2**63, 2**64, -1, 0, 1, 3, 10**9]),
)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(NUMERIC), _WIDE)
def test_a_value_is_refused_naming_its_key_exactly_when_outside_its_stated_range(row, v):
    table, info = row
    rng = _range(info.rule)
    is_int = rng[0]
    typed = isinstance(v, int) if is_int else True
    in_range = (typed and not (isinstance(v, float) and not math.isfinite(v))
                and _inside(rng, v) and (is_int or abs(float(v)) <= MAX_REAL))
    value = _wrap(info, v)
    try:
        info.check[0](value)
        accepted = True
    except (TypeError, ValueError, OverflowError):
        accepted = False
    assert accepted == in_range, (table, info.key, info.rule, v)
    overrides, dotted = _overrides(table, info.key, value)
    try:
        fs.load_scenario("paper", {**TINY, **overrides})
    except fs.ScenarioError as err:
        text = str(err)
        assert "\n" not in text
        if not accepted:  # refused by its own check: the message starts with the key
            assert text.startswith(f"{dotted} = "), text
        else:  # a cross-key check: it starts with the key it names
            assert re.match(r"^[a-z][\w\[\]]*(\.[\w\[\]]+)+", text), text
    else:
        assert accepted, (dotted, v)


def _edges(row):
    table, info = row
    is_int, lo, lo_in, hi, hi_in = _range(info.rule)
    low = lo if lo_in else (lo + 1 if is_int else math.nextafter(lo, math.inf))
    high = hi if hi_in else (hi - 1 if is_int else math.nextafter(hi, -math.inf))
    if is_int:
        return st.sampled_from([low, high, min(low + 1, high)])
    return st.one_of(st.sampled_from([low, high]),
                     st.floats(min_value=low, max_value=high, allow_nan=False))


@pytest.mark.slow
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(st.sampled_from(NUMERIC).flatmap(lambda row: st.tuples(st.just(row), _edges(row))))
def test_a_value_in_its_range_runs_to_finite_numbers_or_one_episode_error(drawn):
    (table, info), v = drawn
    overrides, dotted = _overrides(table, info.key, _wrap(info, v))
    try:
        sc = fs.load_scenario("paper", {**TINY, **overrides})
    except fs.ScenarioError as err:  # a cross-key check, in one line
        assert "\n" not in str(err)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning is a number the run did not earn
        try:
            r = fs.run_episode(sc)
        except EpisodeError as err:
            assert "\n" not in str(err)
            return
        except fs.ScenarioError as err:  # e.g. the memory limit of run.steps = 2**63 - 1
            assert "\n" not in str(err)
            return
    for name in ("mapping_error", "estimate_final"):
        assert np.isfinite(getattr(r, name)).all(), (dotted, v, name)
    assert np.all(r.mapping_error <= 1e100), (dotted, v)  # not a 1e300 "result"
