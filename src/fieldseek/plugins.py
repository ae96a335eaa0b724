"""Plugins: modules named on the command line, and entry points of installed packages.

Two ways to add a planner or a mapper without editing fieldseek:

* an **entry point** in the group :data:`PLANNERS` (``fieldseek.planners``) of an installed
  package, named after the strategy, whose value is a factory ``options -> Planner``::

      # the plugin package's pyproject.toml
      [project.entry-points."fieldseek.planners"]
      mine = "my_package.planners:make_mine"

  The registry (:mod:`fieldseek.planning.registry`) lists these names and loads a factory only
  when the strategy is first built, in whatever process builds it (so pool and Dask workers
  find it too). Mappers work the same way through the group :data:`MAPPERS`
  (``fieldseek.mappers``, named by ``estimation.method``);
* a **module** given to ``--plugin MODULE`` (``run``, ``compare``, ``sweep``), which calls
  :func:`fieldseek.register_strategy` when imported. :func:`load_plugins` imports it in the
  driver, and the module names travel with each task so that every worker imports them before
  it runs.

:class:`EntryPointGroup` is generic: a registry of another kind of component adds its own
group with one line, e.g. ``MAPPERS = EntryPointGroup("fieldseek.mappers")``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import sys
from collections.abc import Iterable
from types import ModuleType
from typing import Any

__all__ = ["MAPPERS", "PLANNERS", "EntryPointGroup", "PluginError", "load_plugins"]


class PluginError(ValueError):
    """A plugin module or entry point could not be loaded; the message names it."""


def _reason(err: BaseException) -> str:
    if isinstance(err, SystemExit):
        return f"it called sys.exit({err.code!r}) on import"
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


class EntryPointGroup:
    """The entry points of one group, by name, loaded on demand.

    Parameters
    ----------
    group : str
        The entry-point group, e.g. ``"fieldseek.planners"``.
    """

    def __init__(self, group: str) -> None:
        self.group = group

    def _entry_points(self) -> dict[str, importlib.metadata.EntryPoint]:
        # read each time (cheap): a package installed or put on sys.path later is seen
        found: dict[str, importlib.metadata.EntryPoint] = {}
        for ep in importlib.metadata.entry_points(group=self.group):
            found.setdefault(ep.name, ep)  # the first on sys.path wins, as for imports
        return found

    def _conflict(self, name: str) -> str | None:
        """The distributions, when two different ones declare ``name`` in the group."""
        dists: list[str] = []
        for ep in importlib.metadata.entry_points(group=self.group):
            dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
            if ep.name == name and dist not in dists:
                dists.append(dist)
        return None if len(dists) < 2 else " and ".join(repr(d) for d in dists)

    def names(self) -> list[str]:
        """Return the names of the group's entry points, sorted (nothing is imported)."""
        return sorted(self._entry_points())

    def load(self, name: str) -> Any | None:
        """The object entry point ``name`` refers to, imported now.

        Parameters
        ----------
        name : str
            The entry point's name (a strategy name for :data:`PLANNERS`).

        Returns
        -------
        object or None
            The loaded object; None when the group has no such name.

        Raises
        ------
        PluginError
            When the entry point exists but importing it fails (naming it and why; a
            ``sys.exit`` at import too), or two distributions declare the name.
        """
        ep = self._entry_points().get(name)
        if ep is None:
            return None
        both = self._conflict(name)
        if both is not None:
            raise PluginError(f"entry point {name!r} of group {self.group!r} is declared by "
                              f"two distributions, {both}; uninstall one")
        try:
            return ep.load()
        except (Exception, SystemExit) as err:  # noqa: BLE001 - any import-time error
            raise PluginError(f"entry point {name!r} = {ep.value!r} of group {self.group!r}: "
                              f"cannot be loaded ({_reason(err)})") from None


#: Entry points naming planner factories (``options -> Planner``) by strategy name.
PLANNERS = EntryPointGroup("fieldseek.planners")
#: Entry points naming mapper factories (``options -> Mapper``) by ``estimation.method``.
MAPPERS = EntryPointGroup("fieldseek.mappers")


def load_plugins(modules: Iterable[str]) -> list[ModuleType]:
    """Import each plugin module (once per process; importing registers its components).

    Parameters
    ----------
    modules : iterable of str
        Module names, e.g. ``["my_planners"]``; importable from ``sys.path``.

    Returns
    -------
    list of module
        The imported modules.

    Raises
    ------
    PluginError
        When a module cannot be imported, naming it (``--plugin my_planners: ...``).
    """
    loaded = []
    for name in modules:
        if not name or not all(part.isidentifier() for part in name.split(".")):
            raise PluginError(f"--plugin {name!r}: not a module name (e.g. my_planners)")
        if name in sys.modules:
            loaded.append(sys.modules[name])
            continue
        try:
            loaded.append(importlib.import_module(name))
        except (Exception, SystemExit) as err:  # noqa: BLE001 - a plugin's exit() too
            raise PluginError(f"--plugin {name}: cannot be imported ({_reason(err)})") from None
    return loaded
