"""Method options: a method is a frozen dataclass whose fields are its options.

A planner, a mapper or any other method registered by name declares its options as the fields
of its dataclass, as DAPPER's methods and scikit-learn's estimators do, so that a sweep over
methods is a list of objects and a default lives in one place::

    @dataclass(frozen=True)
    class EnKFMapper:
        ensemble: int = option(32, integer(2, 4096), "members")
        localization: float = option(15.0, real(0.0, strict=True), "Gaspari-Cohn radius, length")

Each field's metadata carries its check (:mod:`fieldseek.checks`) and a one-line doc. The
scenario reads a method's options from its own table (``[estimation.enkf]``,
``[planner.informative]``), validates each key with the field's check and refuses an unknown
key naming the known ones; the key listing of ``fieldseek scenarios --keys`` and the README's
key table are generated from the same metadata (:func:`option_rows`).

Three kinds of field:

* an **option** (:func:`option`, or a plain field whose check is inferred from its annotation:
  ``int``, ``float``, ``bool``, ``str``, a pair of floats, a tuple of floats), a key of the
  method's table;
* a **group** (:func:`group`): a nested options dataclass whose fields are keys of the same
  table (``InformativePlanner.informative``);
* an **internal** field (:func:`internal`), which is not a key;
* a **shared** field (:func:`shared`): options that several methods use, read from the
  section's shared keys (``[planner] destination_distance`` for every seeking strategy) and
  handed to every method that has such a field.

The field ``name`` is the method's registered name and never an option.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fieldseek.checks import Check, boolean, integer, pair, positive_list, real, text
from fieldseek.errors import ScenarioError

__all__ = ["OptionInfo", "build_options", "check_fields", "checked", "group", "internal", "option",
           "option_rows", "options_of", "shared", "shared_fields", "validated"]

_OPTION = "fieldseek.option"
_GROUP = "fieldseek.group"
_SHARED = "fieldseek.shared"
_INTERNAL = "fieldseek.internal"
#: Fields that are never options: a method's registered name.
_NOT_OPTIONS = frozenset({"name"})


@dataclass(frozen=True)
class OptionInfo:
    """One option of a method: its key, check, default and doc.

    Parameters
    ----------
    key : str
        Its key in the method's table (the field's name unless the field says otherwise).
    path : tuple of str
        Field names from the method's class to the option (``("informative", "detection")``).
    default : object
        Its default value.
    check : tuple of (callable, str)
        Converter and rule (:mod:`fieldseek.checks`).
    doc : str
        One line: what it is, with units.
    """

    key: str
    path: tuple[str, ...]
    default: Any
    check: Check
    doc: str

    @property
    def rule(self) -> str:
        """The rule's text, e.g. ``"must be an integer >= 1"``."""
        return self.check[1]


def option(default: Any, check: Check, doc: str, *, key: str | None = None) -> Any:
    """A dataclass field that is an option: its default, check and one-line doc.

    Parameters
    ----------
    default : object
        The default value (immutable: a number, a string, a tuple).
    check : tuple of (callable, str)
        Converter and rule (:mod:`fieldseek.checks`).
    doc : str
        What the option is, with units.
    key : str, optional
        Its key in the scenario when that differs from the field's name.

    Returns
    -------
    dataclasses.Field
        For the class body (``ensemble: int = option(32, integer(2), "members")``).
    """
    return dataclasses.field(default=default,
                             metadata={_OPTION: (check, doc, key)})


def group(cls: type) -> Any:
    """A field holding a nested options dataclass whose fields are keys of the same table.

    Parameters
    ----------
    cls : type
        The nested options dataclass (built with its defaults unless given).

    Returns
    -------
    dataclasses.Field
        For the class body.
    """
    return dataclasses.field(default_factory=cls, metadata={_GROUP: cls})


def shared(cls: type) -> Any:
    """A field holding options shared by several methods, read from the section's own keys.

    Parameters
    ----------
    cls : type
        The shared options dataclass (:class:`~fieldseek.planning.seeking.SeekParams`, say).

    Returns
    -------
    dataclasses.Field
        For the class body.
    """
    return dataclasses.field(default_factory=cls, metadata={_SHARED: cls})


def internal(default: Any = None) -> Any:
    """A field that is not an option (filled by whoever builds the object), hidden from repr.

    Parameters
    ----------
    default : object, optional
        Its default (immutable).

    Returns
    -------
    dataclasses.Field
        For the class body.
    """
    return dataclasses.field(default=default, repr=False, compare=False,
                             metadata={_INTERNAL: True})


def _inferred(annotation: Any) -> Check | None:
    """The check a plain field's annotation implies, or None when none does."""
    if annotation is bool:
        return boolean()
    if annotation is int:
        return integer(None)
    if annotation is float:
        return real()
    if annotation is str:
        return text()
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is tuple and args == (float, float):
        return pair(real())
    if origin is tuple and args == (float, Ellipsis):
        return positive_list()
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return _inferred(rest[0]) if len(rest) == 1 else None
    return None


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # an annotation that cannot be resolved: no inference for it
        return {}


def options_of(cls: type) -> dict[str, OptionInfo]:
    """The options of a method class by key, groups flattened, shared fields left out.

    Parameters
    ----------
    cls : type
        A dataclass (a method's class or an options group).

    Returns
    -------
    dict of str to OptionInfo
        In the order of the fields (a new dict each call; the class is read once).

    Raises
    ------
    TypeError
        When ``cls`` is not a dataclass, or a plain field's type implies no check.
    """
    return dict(_options_of(cls))


@functools.cache
def _options_of(cls: type) -> dict[str, OptionInfo]:
    """The options of ``cls`` (see :func:`options_of`), read once per class."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"{cls!r} is not a dataclass")
    out: dict[str, OptionInfo] = {}
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if (not f.init or f.name in _NOT_OPTIONS or _SHARED in f.metadata
                or _INTERNAL in f.metadata):
            continue
        if _GROUP in f.metadata:
            for name, info in options_of(f.metadata[_GROUP]).items():
                out[name] = dataclasses.replace(info, path=(f.name, *info.path))
            continue
        default = (f.default if f.default is not dataclasses.MISSING
                   else f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else dataclasses.MISSING)
        key: str | None = None
        if _OPTION in f.metadata:
            check, doc, key = f.metadata[_OPTION]
        else:
            inferred = _inferred(hints.get(f.name))
            if inferred is None:
                raise TypeError(f"{cls.__name__}.{f.name}: no check for its type; declare it "
                                "with fieldseek.options.option(default, check, doc)")
            check, doc = inferred, ""
        out[key or f.name] = OptionInfo(key or f.name, (f.name,), default, check, doc)
    return out


def shared_fields(cls: type) -> dict[str, type]:
    """The shared fields of a method class: field name → the shared options dataclass."""
    return {f.name: f.metadata[_SHARED] for f in dataclasses.fields(cls)
            if _SHARED in f.metadata}


def _convert(info: OptionInfo, value: Any, where: str) -> Any:
    convert, rule = info.check
    try:
        return convert(value)
    except (TypeError, ValueError, OverflowError):
        raise ScenarioError(f"{where}.{info.key} = {value!r}: {rule}") from None


def checked(cls: type, key: str, value: Any, where: str) -> Any:
    """One option of ``cls`` checked and normalised, as its table's key would be.

    Parameters
    ----------
    cls : type
        The class that declares the option.
    key : str
        Its key.
    value : object
        The value given.
    where : str
        The table's dotted name for messages (``"run"``).

    Returns
    -------
    object
        The normalised value.

    Raises
    ------
    ScenarioError
        Naming ``where.key`` when the check refuses the value.
    """
    return _convert(options_of(cls)[key], value, where)


def validated(cls: type, table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The keys of a method's table, each checked and normalised.

    Parameters
    ----------
    cls : type
        The method's class.
    table : mapping
        Key → value, as read from the method's table.
    where : str
        The table's dotted name for messages (``"estimation.enkf"``).

    Returns
    -------
    dict
        Key → normalised value.

    Raises
    ------
    ScenarioError
        For a key the class does not have (naming the known ones) or a value its check
        refuses.
    """
    known = options_of(cls)
    out = {}
    for key, value in table.items():
        if key not in known:
            names = ", ".join(known) or "none"
            raise ScenarioError(f"{where}.{key}: unknown key (known: {names})")
        out[key] = _convert(known[key], value, where)
    return out


def build_options(cls: type, table: Mapping[str, Any], where: str,
                  shared_values: Mapping[type, Any] | None = None) -> Any:
    """An instance of ``cls`` from its table: the options given, defaults for the others.

    Parameters
    ----------
    cls : type
        A method's class (or an options group).
    table : mapping
        Key → value, as read from the method's table.
    where : str
        The table's dotted name for messages.
    shared_values : mapping of type to object, optional
        The section's shared options by dataclass (for the shared fields).

    Returns
    -------
    object
        ``cls(...)``.

    Raises
    ------
    ScenarioError
        For an unknown key or a bad value, naming it.
    """
    values = validated(cls, table, where)
    known = options_of(cls)
    kwargs: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        path = known[key].path
        if len(path) == 1:
            kwargs[path[0]] = value
        else:
            nested.setdefault(path[0], {})[path[-1]] = value
    for name, kind in shared_fields(cls).items():
        if shared_values is not None and kind in shared_values:
            kwargs[name] = shared_values[kind]
    groups = [f.metadata[_GROUP] for f in dataclasses.fields(cls) if _GROUP in f.metadata]
    try:
        for f in dataclasses.fields(cls):
            if f.name in nested:
                kwargs[f.name] = f.metadata[_GROUP](**nested[f.name])
        return cls(**kwargs)
    except ScenarioError as err:  # from the class's own checks: name the table's key
        raise ScenarioError(_in_table(str(err), [cls, *groups], where)) from None
    except (TypeError, ValueError) as err:
        raise ScenarioError(f"{where}: {err}") from None


def _in_table(message: str, classes: list[type], where: str) -> str:
    """A class's message (``"PlumeMapper: width_bounds = ..."``) as its table's key's."""
    for cls in classes:
        for prefix in (f"{cls.__name__}.", f"{cls.__name__}: "):
            if message.startswith(prefix):
                rest = message[len(prefix):]
                key = rest.split(" ", 1)[0]
                return f"{where}.{rest}" if key.isidentifier() else f"{where}: {rest}"
    return message


def check_fields(obj: Any) -> None:
    """Check and normalise every option field of a dataclass instance in place.

    Called from ``__post_init__`` so that an object built in Python is held to the same
    ranges as a scenario's table; the message names the class and the field.

    Parameters
    ----------
    obj : dataclass instance
        Frozen or not.

    Raises
    ------
    ScenarioError
        For a value outside its option's range.
    """
    cls = type(obj)
    for f in dataclasses.fields(cls):
        if _OPTION not in f.metadata:
            continue
        check, _, key = f.metadata[_OPTION]
        info = OptionInfo(key or f.name, (f.name,), None, check, "")
        value = getattr(obj, f.name)
        if value is None and f.default is None:
            continue  # an optional option left at "absent"
        object.__setattr__(obj, f.name, _convert(info, value, cls.__name__))


def option_rows(cls: type) -> list[tuple[str, str, str, str]]:
    """Rows for a key table: key, default, rule, doc (:func:`options_of`, formatted).

    Parameters
    ----------
    cls : type
        A method's class or an options group.

    Returns
    -------
    list of tuple of str
        One row per option.
    """
    rows = []
    for info in options_of(cls).values():
        default = info.default
        shown = ("(none)" if default is None or default is dataclasses.MISSING
                 else repr(list(default)) if isinstance(default, tuple)
                 else repr(default).lower() if isinstance(default, bool) else repr(default))
        rows.append((info.key, shown, info.rule.removeprefix("must be "), info.doc))
    return rows
