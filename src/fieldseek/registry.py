"""One registry for every kind of method chosen by name: planners, mappers, plugins alike.

A registry maps a name to a **method class** (a frozen dataclass whose fields are its options,
:mod:`fieldseek.options`) or, for plugins written before options lived with their methods, to
a **factory** ``factory(options) -> method`` that is handed its own table as a plain dict.
Built-ins are registered lazily (their modules import this one's users), installed packages
through an entry-point group (:mod:`fieldseek.plugins`), loaded the first time they are
needed, in whatever process needs them.

The two registries of the package are :data:`fieldseek.planning.registry.STRATEGIES`
(``[planner] strategy``, group ``fieldseek.planners``) and
:data:`fieldseek.estimation.registry.MAPPERS` (``[estimation] method``, group
``fieldseek.mappers``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from typing import Any

from fieldseek.errors import ScenarioError
from fieldseek.options import OptionInfo, build_options, options_of

__all__ = ["Registry", "check_method", "is_method_class"]

#: A method's name: it is a key of the scenario's tables (``[planner.<name>]``).
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


def is_method_class(obj: Any) -> bool:
    """True when ``obj`` is a dataclass type (its fields are its options)."""
    return isinstance(obj, type) and dataclasses.is_dataclass(obj)


def check_method(obj: Any, role: str, protocol: str, members: tuple[str, ...]) -> Any:
    """``obj`` when it has every member of its protocol; else a TypeError naming them.

    Parameters
    ----------
    obj : object
        A planner or mapper object given in Python.
    role : str
        The argument's name, for the message (``"planner"``).
    protocol : str
        The protocol's dotted name, for the message.
    members : tuple of str
        The attributes it needs (a string ``name``, callables for the others).

    Returns
    -------
    object
        ``obj``.

    Raises
    ------
    TypeError
        Naming the argument, the protocol and the members it lacks.
    """
    missing = [m for m in members if not hasattr(obj, m)
               or (m == "name" and not isinstance(getattr(obj, m), str))
               or (m != "name" and not callable(getattr(obj, m)))]
    if missing:
        raise TypeError(f"{role}={type(obj).__name__} object: not a {protocol} (it lacks "
                        f"{', '.join(missing)})")
    return obj


class Registry:
    """Methods of one kind by name.

    Parameters
    ----------
    kind : str
        What a name names, for messages (``"strategy"``, ``"estimation method"``).
    plural : str
        Its plural, for messages (``"strategies"``).
    section : str
        The scenario section whose subtables hold the methods' options (``"planner"``).
    builtins : callable
        ``builtins() -> {name: class}``, called once, on first use.
    entry_points : str, optional
        An entry-point group of installed plugins (method name = ``module:object``).
    """

    def __init__(self, kind: str, plural: str, section: str,
                 builtins: Callable[[], Mapping[str, Any]],
                 entry_points: str | None = None) -> None:
        from fieldseek.plugins import EntryPointGroup

        self.kind, self.plural, self.section = kind, plural, section
        self._builtins = builtins
        self._methods: dict[str, Any] | None = None
        self._builtin_set: frozenset[str] | None = None
        self._plugins = None if entry_points is None else EntryPointGroup(entry_points)

    def _table(self) -> dict[str, Any]:
        if self._methods is None:
            self._methods = dict(self._builtins())
            self._builtin_set = frozenset(self._methods)
        return self._methods

    def register(self, name: str, method: Any, *, replace: bool = False) -> None:
        """Register the method called ``name``.

        Parameters
        ----------
        name : str
            The name, as used in the scenario and on the command line: a letter or ``_``,
            then letters, digits, ``_`` or ``-`` (it is a key of the scenario's tables).
        method : type or callable
            A method class (a dataclass: its fields are its options) or a factory
            ``factory(options: dict) -> method``.
        replace : bool, optional
            Allow replacing a built-in or an installed entry point of that name (a name
            registered before in this process is replaced without it).

        Raises
        ------
        ValueError
            For a name that is not such a string, a method that is neither, or the name of a
            built-in or an entry point without ``replace``.
        """
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ValueError(f"{self.kind} name must be a string of letters, digits, '_' or "
                             f"'-' starting with a letter or '_', got {name!r}")
        if not callable(method):
            raise ValueError(f"{self.kind} {name!r}: a method class or a factory is needed, "
                             f"got {method!r}")
        builtin = name in self._builtin_names()
        group = None if self._plugins is None else self._plugins.group
        if not replace and (builtin or (self._plugins is not None
                                        and name in self._plugins.names())):
            where = "built-in" if builtin else f"entry point of {group!r}"
            raise ValueError(f"{self.kind} {name!r} is a {where} {self.kind}; choose another "
                             "name, or pass replace=True to replace it")
        self._table()[name] = method

    def _builtin_names(self) -> frozenset[str]:
        self._table()
        return self._builtin_set or frozenset()

    def names(self) -> list[str]:
        """The registered names and those of the entry points, sorted."""
        plugins = [] if self._plugins is None else self._plugins.names()
        return sorted({*self._table(), *plugins})

    def get(self, name: str) -> Any:
        """The class (or factory) registered as ``name``, loading its entry point on first use.

        Parameters
        ----------
        name : str
            A registered name.

        Returns
        -------
        type or callable
            What was registered.

        Raises
        ------
        ValueError
            For an unknown name (listing the known ones) or an entry point that cannot be
            loaded.
        """
        table = self._table()
        if name not in table and self._plugins is not None:
            from fieldseek.plugins import PluginError

            try:
                loaded = self._plugins.load(name)
            except PluginError as err:
                raise ValueError(f"{self.kind} {name!r}: {err}") from None
            if loaded is not None:
                if not callable(loaded):
                    raise ValueError(f"{self.kind} {name!r}: entry point of group "
                                     f"{self._plugins.group!r} is not a class or a factory")
                table[name] = loaded
        if name not in table:
            raise ValueError(f"unknown {self.kind} {name!r}; known {self.plural}: "
                             f"{', '.join(self.names())}")
        return table[name]

    def options(self, name: str) -> dict[str, OptionInfo]:
        """The options of method ``name`` by key (empty for a factory)."""
        method = self.get(name)
        return options_of(method) if is_method_class(method) else {}

    def build(self, name: str, table: Mapping[str, Any],
              shared: Mapping[type, Any] | None = None) -> Any:
        """Build method ``name`` from its own table.

        Parameters
        ----------
        name : str
            A registered name.
        table : mapping
            The method's table (``[planner.<name>]``), key → value; empty for the defaults.
        shared : mapping of type to object, optional
            The section's shared options by dataclass, for the class's shared fields.

        Returns
        -------
        object
            The method object.

        Raises
        ------
        ScenarioError
            For an unknown name, an unknown key or a bad value, naming it.
        """
        where = f"{self.section}.{name}"
        try:
            method = self.get(name)
        except ValueError as err:
            raise ScenarioError(f"{where}: {err}") from None
        if is_method_class(method):
            return build_options(method, table, where, shared)
        try:
            return method(dict(table))
        except ScenarioError:
            raise
        except (TypeError, ValueError) as err:
            raise ScenarioError(f"{where}: {err}") from None
