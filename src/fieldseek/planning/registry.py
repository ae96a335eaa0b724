"""Planners by strategy name, built from a scenario's ``[planner]`` table.

Each factory takes the option keys it knows from the mapping and ignores the rest, so one
``[planner]`` table can hold the options of several strategies. Built-ins: ``proposed``,
``gradient``, ``lawnmower``, ``random``. Installed packages add strategies through the
entry-point group ``fieldseek.planners`` (see :mod:`fieldseek.plugins`), loaded on first use.

Option keys (type, default, valid range):

=========================  =======  ==========  ===========================================
key                        type     default     valid / meaning
=========================  =======  ==========  ===========================================
destination_distance       float    30.0        > 0; d of Algorithm 1, domain units
candidates                 int      36          >= 1; K
temperature                float    1.0         > 0; T of Eq. (8), domain units
similarity                 str      "centre"    "centre" (angle at r_c) | "printed" (Eq. 6)
distance_growth            float    1.5         > 1; growth of d when no candidate is left
stop_at_declared           bool     true        abandon ascent toward a declared source
revisit_angle              float    20.0        (0, 180) degrees
revisit_slope              float    0.05        >= 0; relative rise per step needed by it
duplicate_radius           float    2 x width   > 0 domain units (absent: 2 scope widths)
gradient_significance      float    3.0         >= 0; Mahalanobis norm of ∇ẑ to trust it
window                     int      12          >= 4 steps; source test and stall rule
oscillation_ratio          float    0.35        (0, 1); net / path length at a maximum
rise_tolerance             float    0.02        >= 0; relative rise of ẑ at a maximum
lawnmower_direction        str      "x"         "x" | "y"; axis the lanes run along
lawnmower_repeat           bool     false       retrace the sweep instead of ending
informative_radii          list     [.5,1,1.5]  > 0; candidate rings, fractions of d
informative_candidates     int      36          >= 1; candidates per ring
informative_temperature    float    0.0         >= 0; 0 takes the best candidate
informative_unseen         float    0.0         >= 0; σ floor off Γ's trail, × peak |ẑ|
informative_detection      float    20.0        > 0 domain units; detection radius R
informative_prior          float    1.0         >= 0; sources not yet found expected in Ω
informative_wall           float    1.0         >= 0; prior taper at the walls, × R
informative_lookahead      int      12          >= 0; second-leg directions (0: one leg)
informative_adopt          bool     true        declare the mapper's settled sources
informative_interrupt      bool     true        a new plume's gradient ends an EXPLORE leg
informative_settle         int      5           >= 1 steps a mapped source must stay put
informative_patience       int      2           >= 0 steps to wait for a gradient on arrival
=========================  =======  ==========  ===========================================

``proposed`` uses the Algorithm 1 and seeking keys, ``informative`` those and its twelve
``informative_*`` keys, ``gradient`` the seeking keys except ``stop_at_declared`` /
``revisit_*``, ``lawnmower`` its two keys, ``random`` none.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from fieldseek.planning.base import Planner
from fieldseek.planning.baselines import LawnmowerPlanner, RandomPlanner
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.informative import InformativeParams, InformativePlanner
from fieldseek.planning.proposed import GradientPlanner, ProposedPlanner
from fieldseek.planning.seeking import SeekParams

__all__ = [
    "PlannerFactory",
    "StrategyRegistry",
    "available_strategies",
    "build_planner",
    "register_strategy",
]

PlannerFactory = Callable[[Mapping[str, Any]], Planner]
"""Builds a planner from the options mapping (unknown keys ignored)."""

_SEEK_KEYS: dict[str, type] = {
    "gradient_significance": float,
    "window": int,
    "oscillation_ratio": float,
    "rise_tolerance": float,
    "stop_at_declared": bool,
    "revisit_angle": float,
    "revisit_slope": float,
    "duplicate_radius": float,
}
_DESTINATION_KEYS: dict[str, tuple[str, type]] = {
    "destination_distance": ("distance", float),
    "candidates": ("candidates", int),
    "temperature": ("temperature", float),
    "similarity": ("similarity", str),
    "distance_growth": ("growth", float),
}


def _convert(key: str, value: Any, kind: type) -> Any:
    """Convert one option, raising ``ValueError`` naming the key on a wrong type."""
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"planner option {key} must be true or false, got {value!r}")
        return value
    if kind is int and (isinstance(value, bool) or int(value) != value):
        raise ValueError(f"planner option {key} must be an integer, got {value!r}")
    if kind is float and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise ValueError(f"planner option {key} must be a number, got {value!r}")
    if kind is str and not isinstance(value, str):
        raise ValueError(f"planner option {key} must be a string, got {value!r}")
    return kind(value)


def seek_params(options: Mapping[str, Any]) -> SeekParams:
    """Build :class:`SeekParams` from the option keys it knows."""
    kw = {k: _convert(k, options[k], t) for k, t in _SEEK_KEYS.items() if k in options}
    return SeekParams(**kw)


def destination_params(options: Mapping[str, Any]) -> DestinationParams:
    """Build :class:`DestinationParams` from the option keys it knows."""
    kw = {
        field: _convert(key, options[key], kind)
        for key, (field, kind) in _DESTINATION_KEYS.items()
        if key in options
    }
    return DestinationParams(**kw)


def _proposed(options: Mapping[str, Any]) -> Planner:
    return ProposedPlanner(seek=seek_params(options), destination=destination_params(options))


def _informative(options: Mapping[str, Any]) -> Planner:
    kw: dict[str, Any] = {}
    if "informative_radii" in options:
        radii = options["informative_radii"]
        if not isinstance(radii, list | tuple) or not radii:
            raise ValueError(f"planner option informative_radii must be a list of numbers, "
                             f"got {radii!r}")
        kw["radii"] = tuple(_convert("informative_radii", r, float) for r in radii)
    if "informative_candidates" in options:
        kw["candidates"] = _convert("informative_candidates",
                                    options["informative_candidates"], int)
    if "informative_temperature" in options:
        kw["temperature"] = _convert("informative_temperature",
                                     options["informative_temperature"], float)
    for key, kind in (("unseen", float), ("detection", float), ("prior", float),
                      ("wall", float), ("adopt", bool), ("interrupt", bool), ("lookahead", int),
                      ("settle", int), ("patience", int)):
        if f"informative_{key}" in options:
            kw[key] = _convert(f"informative_{key}", options[f"informative_{key}"], kind)
    return InformativePlanner(seek=seek_params(options), destination=destination_params(options),
                              informative=InformativeParams(**kw))


def _gradient(options: Mapping[str, Any]) -> Planner:
    return GradientPlanner(seek=seek_params(options))


def _lawnmower(options: Mapping[str, Any]) -> Planner:
    direction = _convert("lawnmower_direction", options.get("lawnmower_direction", "x"), str)
    repeat = _convert("lawnmower_repeat", options.get("lawnmower_repeat", False), bool)
    return LawnmowerPlanner(direction=direction, repeat=repeat)


def _random(options: Mapping[str, Any]) -> Planner:
    return RandomPlanner()


class StrategyRegistry:
    """A name → planner-factory table, with the factories of installed plugins.

    Parameters
    ----------
    builtins : bool, optional
        Start with ``proposed``, ``gradient``, ``lawnmower`` and ``random`` (default True).
    entry_points : str, optional
        An entry-point group whose entries (strategy name = ``module:factory``) are listed by
        :meth:`names` and loaded the first time :meth:`build` needs them; a factory registered
        by :meth:`register` under the same name wins.
    """

    def __init__(self, builtins: bool = True, entry_points: str | None = None) -> None:
        from fieldseek.plugins import EntryPointGroup

        self._factories: dict[str, PlannerFactory] = {}
        self._plugins = None if entry_points is None else EntryPointGroup(entry_points)
        if builtins:
            for name, factory in (("proposed", _proposed), ("gradient", _gradient),
                                  ("lawnmower", _lawnmower), ("random", _random),
                                  ("informative", _informative)):
                self.register(name, factory)

    def register(self, name: str, factory: PlannerFactory) -> None:
        """Register (or replace) the factory of strategy ``name``."""
        if not name:
            raise ValueError("strategy name must be a non-empty string")
        self._factories[name] = factory

    def names(self) -> list[str]:
        """Return the registered strategy names and those of the entry points, sorted."""
        plugins = [] if self._plugins is None else self._plugins.names()
        return sorted({*self._factories, *plugins})

    def factory(self, name: str) -> PlannerFactory:
        """The factory of strategy ``name``, loading its entry point on first use.

        Parameters
        ----------
        name : str
            Strategy name.

        Returns
        -------
        callable
            ``factory(options) -> Planner``.

        Raises
        ------
        ValueError
            For an unknown name (listing the known ones), or an entry point that fails to load
            (:class:`fieldseek.plugins.PluginError`).
        """
        if name not in self._factories and self._plugins is not None:
            from fieldseek.plugins import PluginError

            try:
                loaded = self._plugins.load(name)
            except PluginError as err:
                raise ValueError(f"strategy {name!r}: {err}") from None
            if loaded is not None:
                if not callable(loaded):
                    raise ValueError(f"strategy {name!r}: entry point of group "
                                     f"{self._plugins.group!r} is not a factory (callable)")
                self._factories[name] = loaded
        if name not in self._factories:
            known = ", ".join(self.names())
            raise ValueError(f"unknown planner strategy {name!r}; known strategies: {known}")
        return self._factories[name]

    def build(self, name: str, options: Mapping[str, Any]) -> Planner:
        """Build strategy ``name`` from ``options``; ``ValueError`` for an unknown name."""
        return self.factory(name)({k: v for k, v in options.items() if k != "strategy"})


DEFAULT_REGISTRY = StrategyRegistry(entry_points="fieldseek.planners")
"""The process-wide registry behind the module-level functions (the one deliberate
module-level mutable object: registration is a process-wide act by design)."""


def register_strategy(name: str, factory: PlannerFactory) -> None:
    """Register a planner factory under ``name`` in the default registry.

    Parameters
    ----------
    name : str
        Strategy name, as used in ``[planner] strategy`` and ``--strategy``.
    factory : callable
        ``factory(options) -> Planner``; must ignore the option keys it does not know.
    """
    DEFAULT_REGISTRY.register(name, factory)


def available_strategies() -> list[str]:
    """Return the names of the registered strategies, sorted."""
    return DEFAULT_REGISTRY.names()


def build_planner(name: str, options: Mapping[str, Any]) -> Planner:
    """Build the planner of strategy ``name``.

    Parameters
    ----------
    name : str
        A registered strategy name.
    options : mapping
        The scenario's ``[planner]`` table (a ``strategy`` key, if present, is ignored).

    Returns
    -------
    Planner
        A frozen planner object.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or a bad option value
        (the message names the key).
    """
    return DEFAULT_REGISTRY.build(name, options)
