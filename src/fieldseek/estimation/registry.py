"""Mappers by method name (``[estimation] method``), each a class whose fields are its options.

Built-ins: ``paper`` (the paper's reconstruction, eq. 10), ``plume`` (source-term estimation,
the default), ``enkf`` (a shape-free ensemble Kalman filter). A method's own options are the
fields of its class, read from ``[estimation.<method>]``. Installed packages add mappers
through the entry-point group ``fieldseek.mappers`` (:mod:`fieldseek.plugins`). It sits above
the protocol (:mod:`fieldseek.estimation.mapper`) and the methods, as
:mod:`fieldseek.planning.registry` does for planners.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fieldseek.estimation.mapper import Mapper
from fieldseek.registry import Registry

__all__ = ["MAPPERS", "available_mappers", "build_mapper", "register_mapper"]


def _builtins() -> dict[str, type]:
    # imported when a mapper is first named: ``import fieldseek`` does not pay for scipy's
    # optimisers and filters until a run needs them
    from fieldseek.estimation.enkf import EnKFMapper
    from fieldseek.estimation.paper import PaperMapper
    from fieldseek.estimation.plume import PlumeMapper

    return {"paper": PaperMapper, "plume": PlumeMapper, "enkf": EnKFMapper}


MAPPERS = Registry("estimation method", "methods", "estimation", _builtins,
                   entry_points="fieldseek.mappers")
"""The process-wide registry of mappers (registration is a process-wide act by design)."""


def register_mapper(name: str, mapper: Any, *, replace: bool = False) -> None:
    """Register a mapper under ``name``.

    Parameters
    ----------
    name : str
        Method name, as used in ``[estimation] method`` and ``--methods``.
    mapper : type or callable
        A mapper class (a frozen dataclass whose fields are its options, read from
        ``[estimation.<name>]``), or a factory ``factory(options: dict) -> Mapper`` handed
        that table as a plain dict.
    replace : bool, optional
        Allow replacing a built-in or an installed entry point of that name.

    Raises
    ------
    ValueError
        For a name that is not identifier-like (letters, digits, ``_``, ``-``), or a
        built-in's or an entry point's name without ``replace``.
    """
    MAPPERS.register(name, mapper, replace=replace)


def available_mappers() -> list[str]:
    """Return the names of the registered mappers, sorted."""
    return MAPPERS.names()


def build_mapper(name: str, options: Mapping[str, Any] | None = None) -> Mapper:
    """Build the mapper of method ``name`` from its own options.

    Parameters
    ----------
    name : str
        A registered method name.
    options : mapping, optional
        The method's own table (``[estimation.<name>]``), key → value; its defaults when
        absent.

    Returns
    -------
    Mapper
        A frozen mapper object.

    Raises
    ------
    ScenarioError
        For an unknown name (the message lists the known ones), an unknown key or a bad
        value (the message names the key).
    """
    mapper: Mapper = MAPPERS.build(name, options or {})
    return mapper
