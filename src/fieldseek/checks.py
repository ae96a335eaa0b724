"""Value checks for scenario keys and method options: one rule, one message.

A check is a pair ``(convert, rule)``: ``convert(value)`` returns the value normalised (an
``int`` given for a float becomes a ``float``, a list of two becomes a tuple) or raises
``TypeError`` / ``ValueError``; ``rule`` is the text of the one-line error message, e.g.
``"must be an integer >= 3"``. The scenario's sections and every method's options
(:mod:`fieldseek.options`) are validated with these, so a key refused in a file is refused in
the same words from ``--set`` and from the Python API. numpy scalars and arrays pass as the
Python numbers and lists they hold.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["MAX_REAL", "MIN_POSITIVE", "Check", "between", "boolean", "choice", "fraction",
           "integer", "pair", "positive_list", "real", "subset", "text"]

#: ``(convert, rule)``: the normalising converter and the text of its error message.
Check = tuple[Callable[[Any], Any], str]

#: Largest magnitude of a real value whose check gives no upper bound of its own: far above
#: any physical scale of a scenario, low enough that its square, its product with another
#: such value and a sum over a large grid stay finite in float64 (1e12² · 1e12 < 1e308).
MAX_REAL = 1e12
#: Smallest value of a real that must be positive (``real(0.0, strict=True)``) and has no
#: bound of its own: divisions by it and its square stay finite (1 / 1e-12² = 1e24).
MIN_POSITIVE = 1e-12


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


def _number(value: Any) -> float:
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise TypeError
    value = float(value)
    if not math.isfinite(value):
        raise ValueError
    return value


def real(lo: float | None = None, *, strict: bool = False, hi: float | None = None) -> Check:
    """A finite real number, at least (or above, with ``strict``) ``lo``, at most ``hi``.

    Without ``hi`` the value is at most :data:`MAX_REAL` (and at least ``-MAX_REAL`` without
    ``lo``); a value that must be above 0 is at least :data:`MIN_POSITIVE`. The rule's text
    states the bounds that apply.

    Parameters
    ----------
    lo : float, optional
        Lower bound (``-MAX_REAL`` by default).
    strict : bool, optional
        Refuse ``lo`` itself (with ``lo = 0``: the value is at least ``MIN_POSITIVE``).
    hi : float, optional
        Upper bound, inclusive (``MAX_REAL`` by default).

    Returns
    -------
    tuple of (callable, str)
        The check and the text of the error message.
    """
    most = MAX_REAL if hi is None else hi
    least = -MAX_REAL if lo is None else lo
    if strict and lo == 0.0:
        least, strict = MIN_POSITIVE, False

    def check(v: Any) -> float:
        x = _number(v)
        if x < least or (strict and x == least) or x > most:
            raise ValueError
        return x
    return check, f"must be a finite number {'>' if strict else '>='} {least:g} and <= {most:g}"


def between(lo: float, hi: float) -> Check:
    """A finite real number strictly between ``lo`` and ``hi``.

    Parameters
    ----------
    lo, hi : float
        The open interval's ends.

    Returns
    -------
    tuple of (callable, str)
        The check and the text of the error message.
    """
    def check(v: Any) -> float:
        x = _number(v)
        if not lo < x < hi:
            raise ValueError
        return x
    return check, f"must be a finite number > {lo:g} and < {hi:g}"


def integer(lo: int | None, hi: int | None = None) -> Check:
    """An integer at least ``lo`` (and at most ``hi``).

    Parameters
    ----------
    lo : int or None
        Smallest value (None: any, down to the int64 range).
    hi : int, optional
        Largest value (none by default).

    Returns
    -------
    tuple of (callable, str)
        The check and the text of the error message.
    """
    def check(v: Any) -> int:
        if _is_bool(v) or not isinstance(v, numbers.Integral):
            raise ValueError
        n = int(v)
        if n < least or n > most:
            raise ValueError
        return n
    least = -(2**63) if lo is None else lo
    most = 2**63 - 1 if hi is None else hi
    if lo is None:
        return check, "must be an integer" + ("" if hi is None else f" <= {hi}")
    if hi is None:
        return check, f"must be an integer >= {lo}"
    return check, f"must be an integer >= {lo} and <= {hi}"


def choice(*options: str) -> Check:
    """One of the given strings (``options``)."""
    def check(v: Any) -> str:
        if v not in options:
            raise ValueError
        return str(v)
    return check, "must be one of " + ", ".join(repr(o) for o in options)


def pair(item: Check) -> Check:
    """A list of two values, each passing the check ``item``."""
    inner, rule = item
    def check(v: Any) -> tuple[Any, Any]:
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if not isinstance(v, list | tuple) or len(v) != 2:
            raise ValueError
        return (inner(v[0]), inner(v[1]))
    return check, "must be a list of two values, each " + rule.removeprefix("must be ")


def subset(*options: str) -> Check:
    """A list of distinct strings, each one of ``options``."""
    def check(v: Any) -> tuple[str, ...]:
        if not isinstance(v, list | tuple) or len(set(v)) != len(v) or any(
                not isinstance(x, str) or x not in options for x in v):
            raise ValueError
        return tuple(str(x) for x in v)
    return check, "must be a list of distinct names from " + ", ".join(repr(o) for o in options)


def positive_list(hi: float = MAX_REAL, most: int = 64) -> Check:
    """A list of 1 to ``most`` finite numbers, each in [MIN_POSITIVE, ``hi``], as a tuple."""
    def check(v: Any) -> tuple[float, ...]:
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if not isinstance(v, list | tuple) or not 1 <= len(v) <= most:
            raise ValueError
        values = tuple(_number(x) for x in v)
        if min(values) < MIN_POSITIVE or max(values) > hi:
            raise ValueError
        return values
    return check, (f"must be a list of 1 to {most} numbers, each >= {MIN_POSITIVE:g} "
                   f"and <= {hi:g}")


def boolean() -> Check:
    """A TOML boolean."""
    def check(v: Any) -> bool:
        if not _is_bool(v):
            raise ValueError
        return bool(v)
    return check, "must be true or false"


def text() -> Check:
    """A non-empty string."""
    def check(v: Any) -> str:
        if not isinstance(v, str) or not v:
            raise ValueError
        return v
    return check, "must be a non-empty string"


def fraction(*, below_one: bool = False) -> Check:
    """A number in [0, 1] (or [0, 1) with ``below_one``)."""
    def check(v: Any) -> float:
        x = _number(v)
        if x < 0.0 or x > 1.0 or (below_one and x == 1.0):
            raise ValueError
        return x
    return check, f"must be a number in [0, 1{')' if below_one else ']'}"
