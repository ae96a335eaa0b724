"""Every numeric bound of every scenario key, generated from the schema itself (issue 26).

The key listing (:func:`fieldseek.scenario.keys.key_rows`, built from the sections' classes
and every registered method's options) states each key's rule; this test reads the bounds
back out of the rule's words and checks, through :func:`fieldseek.load_scenario` as ``--set``
uses it, that a value just inside each bound is not refused by that rule and a value just
outside is refused in one line naming the key and the rule. A bound added, moved or dropped
in a class shows here without editing the test.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fieldseek as fs
from fieldseek.errors import ScenarioError
from fieldseek.scenario.keys import key_rows

_NUMBER = r"(-?[0-9.]+(?:e[+-]?[0-9]+)?)"


@dataclass(frozen=True)
class Bounds:
    """The numeric rule of one key: kind, bounds (None: open) and their strictness."""

    dotted: str
    rule: str
    integer: bool
    lo: float | int | None
    lo_strict: bool
    hi: float | int | None
    hi_strict: bool
    shape: str  # "scalar", "pair" or "list"

    def wrap(self, x: float) -> object:
        """A scenario value holding ``x`` in this key's shape."""
        value: object = int(x) if self.integer else float(x)
        if self.shape == "pair":
            return [value, value]
        if self.shape == "list":
            return [value]
        return value


def _parse(table: str, key: str, rule: str) -> Bounds | None:
    shape, text = "scalar", rule
    if text.startswith("a list of two values, each "):
        shape, text = "pair", text.removeprefix("a list of two values, each ")
    elif m := re.match(r"a list of [0-9]+ to [0-9]+ numbers, each ", text):
        shape, text = "list", "a finite number " + text[m.end():]
    elif text.startswith("a non-empty list of numbers"):
        shape, text = "list", "a finite number" + text.removeprefix("a non-empty list of numbers")
    # a key that also takes a file (field.diffusion): its number's bounds
    text = re.sub(r", or an? [^,]* file name$", "", text)
    text = re.sub(r"^a number ([<>])", r"a finite number \1", text)
    dotted = f"{table}.{key}"
    m = re.fullmatch(r"a number in \[" + _NUMBER + ", " + _NUMBER + r"([\])])", text)
    if m:
        return Bounds(dotted, rule, False, float(m[1]), False, float(m[2]), m[3] == ")", shape)
    m = re.fullmatch(r"(a finite number|an integer)(.*)", text)
    if not m:
        return None
    integer = m[1] == "an integer"
    lo = hi = None
    lo_strict = hi_strict = False
    for op, num in re.findall(r"(>=|>|<=|<) " + _NUMBER, m[2]):
        bound = int(num) if integer else float(num)  # int: 2**63 - 1 is not a float
        if op in (">", ">="):
            lo, lo_strict = bound, op == ">"
        else:
            hi, hi_strict = bound, op == "<"
    return Bounds(dotted, rule, integer, lo, lo_strict, hi, hi_strict, shape)


def _bounded_keys() -> list[Bounds]:
    out = []
    for table, key, _, rule, _ in key_rows():
        if table.startswith("["):
            continue  # the entries of a list of tables ([[field.sources]])
        b = _parse(table, key, rule)
        if b is not None and (b.lo is not None or b.hi is not None):
            out.append(b)
    return out


KEYS = _bounded_keys()


def _inside_outside(b: Bounds) -> list[tuple[float, bool]]:
    """(value, inside) just either side of each bound."""
    cases = []
    for bound, strict, up in ((b.lo, b.lo_strict, False), (b.hi, b.hi_strict, True)):
        if bound is None:
            continue
        if b.integer:
            inside = bound + (-1 if up else 1) if strict else bound
            outside = bound if strict else bound + (1 if up else -1)
        else:
            away = math.inf if up else -math.inf
            toward = -away
            inside = float(np.nextafter(bound, toward)) if strict else bound
            outside = bound if strict else float(np.nextafter(bound, away))
        cases += [(inside, True), (outside, False)]
    return cases


def _own_refusal(b: Bounds, err: ScenarioError) -> bool:
    """Whether the message is this key's own rule (not a cross-section check)."""
    text = str(err)
    return text.startswith(f"{b.dotted} = ") and text.endswith(f": must be {b.rule}")


def test_the_schema_has_bounded_keys_of_every_kind():
    # the parse found the rules (a reworded rule would silently drop keys from the test)
    kinds = {(b.integer, b.shape, b.hi is not None) for b in KEYS}
    assert len(KEYS) >= 60
    assert {(True, "scalar", True), (False, "scalar", True), (True, "pair", True),
            (False, "pair", True), (False, "list", True)} <= kinds
    # every real number has an upper bound (checks.MAX_REAL where a key has none of its own)
    assert [b.dotted for b in KEYS if not b.integer and b.hi is None] == []
    unparsed = [(t, k, r) for t, k, _, r, _ in key_rows()
                if ("number" in r or "integer" in r) and not t.startswith("[")
                and _parse(t, k, r) is None]
    assert unparsed == []


@pytest.mark.parametrize("b", KEYS, ids=[b.dotted for b in KEYS])
def test_just_inside_is_accepted_and_just_outside_refused_naming_the_key(b):
    for x, inside in _inside_outside(b):
        value = b.wrap(x)
        try:
            fs.load_scenario("paper", {b.dotted: value})
        except ScenarioError as err:
            assert not (inside and _own_refusal(b, err)), f"{b.dotted} = {value}: {err}"
            if not inside:
                assert _own_refusal(b, err), str(err)
                assert "\n" not in str(err)
        else:
            assert inside, f"{b.dotted} = {value!r} is outside '{b.rule}' but was accepted"


def _drawn(b: Bounds, data: st.DataObject, inside: bool) -> float:
    lo = -1e9 if b.lo is None else b.lo
    hi = 1e9 if b.hi is None else b.hi
    if b.integer:
        lo_i, hi_i = int(lo), int(hi)
        if inside:
            return data.draw(st.integers(lo_i + b.lo_strict, hi_i - b.hi_strict))
        sides = []
        if b.lo is not None:
            sides.append(st.integers(lo_i - 10**6, lo_i - 1 + b.lo_strict))
        if b.hi is not None:
            sides.append(st.integers(hi_i + 1 - b.hi_strict, hi_i + 10**6))
        return data.draw(st.one_of(sides))
    if inside:
        return data.draw(st.floats(lo, hi, exclude_min=b.lo_strict, exclude_max=b.hi_strict))
    sides = []
    if b.lo is not None:
        sides.append(st.floats(lo - max(1.0, abs(lo)) * 1e3, lo, exclude_max=not b.lo_strict))
    if b.hi is not None:
        sides.append(st.floats(hi, hi + max(1.0, abs(hi)) * 1e3, exclude_min=not b.hi_strict))
    return data.draw(st.one_of(sides))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_value_in_a_keys_range_passes_its_rule_and_any_outside_fails_it(data):
    b = data.draw(st.sampled_from(KEYS))
    inside = data.draw(st.booleans())
    value = b.wrap(_drawn(b, data, inside))
    try:
        fs.load_scenario("paper", {b.dotted: value})
    except ScenarioError as err:
        assert not inside or not _own_refusal(b, err), str(err)
        assert inside or _own_refusal(b, err), str(err)
    else:
        assert inside, f"{b.dotted} = {value!r} accepted outside '{b.rule}'"
