"""Planners by strategy name (``[planner] strategy``), each a class whose fields are its options.

Built-ins: ``proposed`` (gradient seeking and Algorithm 1, the paper), ``gradient`` (seeking
alone, the ablation), ``informative`` (destinations where the mapper is uncertain),
``lawnmower`` and ``random`` (the paper's baselines). A strategy's own options are the fields
of its class, read from ``[planner.<strategy>]``; the seeking and Algorithm 1 keys that every
seeking strategy uses stay in ``[planner]`` and reach each class through its shared fields
(:class:`~fieldseek.planning.seeking.SeekParams`,
:class:`~fieldseek.planning.destination.DestinationParams`). Installed packages add
strategies through the entry-point group ``fieldseek.planners`` (:mod:`fieldseek.plugins`).
``fieldseek scenarios --keys`` lists every key with its range and default.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fieldseek.planning.base import Planner
from fieldseek.planning.baselines import LawnmowerPlanner, RandomPlanner
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.informative import InformativePlanner
from fieldseek.planning.proposed import GradientPlanner, ProposedPlanner
from fieldseek.planning.seeking import SeekParams
from fieldseek.registry import Registry

__all__ = ["SHARED", "STRATEGIES", "available_strategies", "build_planner",
           "register_strategy"]

#: The options every seeking strategy shares, read from ``[planner]`` itself.
SHARED = (SeekParams, DestinationParams)


def _builtins() -> dict[str, type]:
    return {"proposed": ProposedPlanner, "gradient": GradientPlanner,
            "informative": InformativePlanner, "lawnmower": LawnmowerPlanner,
            "random": RandomPlanner}


STRATEGIES = Registry("strategy", "strategies", "planner", _builtins,
                      entry_points="fieldseek.planners")
"""The process-wide registry of strategies (registration is a process-wide act by design)."""


def register_strategy(name: str, planner: Any, *, replace: bool = False) -> None:
    """Register a strategy under ``name``.

    Parameters
    ----------
    name : str
        Strategy name, as used in ``[planner] strategy`` and ``--strategy``.
    planner : type or callable
        A planner class (a frozen dataclass whose fields are its options, read from
        ``[planner.<name>]``; a field ``seek = shared(SeekParams)`` receives the shared
        seeking keys), or a factory ``factory(options: dict) -> Planner`` handed that table
        as a plain dict.
    replace : bool, optional
        Allow replacing a built-in or an installed entry point of that name.

    Raises
    ------
    ValueError
        For a name that is not identifier-like (letters, digits, ``_``, ``-``), or a
        built-in's or an entry point's name without ``replace``.
    """
    STRATEGIES.register(name, planner, replace=replace)


def available_strategies() -> list[str]:
    """Return the names of the registered strategies, sorted."""
    return STRATEGIES.names()


def build_planner(name: str, options: Mapping[str, Any] | None = None,
                  shared: Mapping[type, Any] | None = None) -> Planner:
    """Build the planner of strategy ``name`` from its own options.

    Parameters
    ----------
    name : str
        A registered strategy name.
    options : mapping, optional
        The strategy's own table (``[planner.<name>]``), key → value; its defaults when
        absent.
    shared : mapping of type to object, optional
        Shared options by class (``{SeekParams: SeekParams(window=8)}``); defaults when
        absent.

    Returns
    -------
    Planner
        A frozen planner object.

    Raises
    ------
    ScenarioError
        For an unknown name (the message lists the known ones), an unknown key or a bad
        value (the message names the key).
    """
    planner: Planner = STRATEGIES.build(name, options or {}, shared)
    return planner
