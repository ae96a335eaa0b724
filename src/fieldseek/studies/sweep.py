"""Parameter sweeps: a grid of scenario overrides x seeds, run resumably on any back-end.

A sweep file is TOML::

    name = "team-size"                 # optional; default: the file's stem
    scenario = "paper"                 # a built-in name, or a path relative to this file
    seeds = 10                         # a count (seeds 0..9) or a list [0, 5, 7]

    [overrides]                        # optional: fixed changes to the base scenario
    "run.steps" = 150

    [axes]                             # any scenario key by its dotted path
    "robots.count" = [3, 4, 6]
    "planner.strategy" = ["proposed", "lawnmower", "random"]

The grid is the cartesian product of the axes (in file order, the last varying fastest) times the
seeds. Every value is validated through :meth:`Scenario.with_overrides` before any run starts;
a bad axis raises :class:`~fieldseek.scenario.ScenarioError` naming it.

Each run is keyed by :func:`run_key`, the SHA-256 of the canonical JSON of the base scenario's
key tree, the run's overrides and its seed (not of the fieldseek version), and its record goes to
``DIR/runs/<key>.json`` (written atomically by :mod:`fieldseek.studies.sweep_runs`).
Re-running skips the runs whose record is complete,
so a killed sweep resumes where it stopped, and extending an axis reuses the runs already done.

A record is the run's summary (the keys of ``summary.json``) plus ``status`` (``"ok"``),
``key``, ``params`` (the cell's axis values) and ``seed``; a run that raised is recorded as
``{"status": "error", "error": "...", "traceback": "...", "key", "params", "seed"}`` and does
not stop the others.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fieldseek.scenario import Scenario, ScenarioError, builtin_scenarios, load_scenario

__all__ = [
    "MANIFEST",
    "RunSpec",
    "Sweep",
    "SweepError",
    "cell_scenario",
    "load_sweep",
    "run_key",
    "sweep_from_dict",
    "value_label",
]

#: The sweep definition written into the output folder (read back by ``fieldseek report``).
MANIFEST = "sweep.json"

_SWEEP_KEYS = ("name", "scenario", "seeds", "overrides", "axes")



class SweepError(RuntimeError):
    """A sweep could not run (folder locked, back-end lost); completed runs are kept."""


# ---------------------------------------------------------------------------------------------
# Keys and labels


def canonical_json(data: Any) -> str:
    """Canonical JSON text: sorted keys, no whitespace, NaN refused.

    Parameters
    ----------
    data : JSON-ready object
        Dicts, lists, strings, numbers, booleans and None.

    Returns
    -------
    str
        The text hashed by :func:`run_key`.
    """
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)


def run_key(base_tree: Mapping[str, Any], overrides: Mapping[str, Any], seed: int) -> str:
    """The stable key of one run: hex SHA-256 of its full parameter set.

    Parameters
    ----------
    base_tree : mapping
        The base scenario's raw key tree (``Scenario.raw``).
    overrides : mapping
        Dotted key paths to values (fixed overrides and the cell's axis values).
    seed : int
        The run's seed.

    Returns
    -------
    str
        64 hex digits; independent of the fieldseek version and of dict order.
    """
    text = canonical_json({"scenario": dict(base_tree), "overrides": dict(overrides),
                           "seed": int(seed)})
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def value_label(value: Any) -> str:
    """How an axis value is shown in tables and figures (strings bare, others as JSON)."""
    return value if isinstance(value, str) else json.dumps(value)


# ---------------------------------------------------------------------------------------------
# The sweep definition


@dataclass(frozen=True)
class RunSpec:
    """One run of the grid.

    Attributes
    ----------
    key : str
        :func:`run_key` of the run.
    cell : dict
        The cell's axis values, dotted key -> value (no seed).
    cell_index : int
        Position of the cell in the grid, 0-based.
    seed : int
        The run's seed.
    """

    key: str
    cell: dict[str, Any]
    cell_index: int
    seed: int


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: a base scenario, fixed overrides, axes and seeds.

    Attributes
    ----------
    name : str
        Sweep name.
    base : Scenario
        The base scenario (before the fixed overrides).
    base_ref : str
        How the base was named: a built-in name or a resolved path.
    overrides : dict
        Fixed dotted-key overrides applied to every run.
    axes : tuple of (str, tuple)
        Each axis' dotted key and its values, in grid order (the last varies fastest).
    seeds : tuple of int
        The seeds every cell is run with.
    episode_bytes : int
        Memory one episode of the largest cell preallocates, bytes
        (:func:`fieldseek.experiment.limits.episode_bytes`; 0 when not known).
    """

    name: str
    base: Scenario
    base_ref: str
    overrides: dict[str, Any] = field(default_factory=dict)
    axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    seeds: tuple[int, ...] = (0,)
    episode_bytes: int = field(default=0, compare=False)

    @property
    def axis_names(self) -> list[str]:
        """The dotted keys of the axes, in grid order."""
        return [name for name, _ in self.axes]

    @property
    def n_cells(self) -> int:
        """Number of parameter cells (product of the axis lengths; 1 without axes)."""
        return math.prod(len(values) for _, values in self.axes)

    @property
    def n_runs(self) -> int:
        """Number of runs: cells x seeds."""
        return self.n_cells * len(self.seeds)

    def cells(self) -> Iterator[dict[str, Any]]:
        """Yield every cell's axis values, dotted key -> value, in grid order (lazily)."""
        names = self.axis_names
        for combo in itertools.product(*(values for _, values in self.axes)):
            yield dict(zip(names, combo, strict=True))

    def run_overrides(self, cell: Mapping[str, Any]) -> dict[str, Any]:
        """The overrides of a run of ``cell``: the fixed ones, then the cell's."""
        return {**self.overrides, **cell}

    def specs(self) -> Iterator[RunSpec]:
        """Yield every run, cell-major and seed-minor, lazily (memory stays flat)."""
        for index, cell in enumerate(self.cells()):
            overrides = self.run_overrides(cell)
            for seed in self.seeds:
                yield RunSpec(run_key(self.base.raw, overrides, seed), cell, index, seed)

    def scenario(self, cell: Mapping[str, Any]) -> Scenario:
        """The validated scenario of ``cell`` (raises :class:`ScenarioError`)."""
        return cell_scenario(self.base, self.run_overrides(cell))

    def to_manifest(self) -> dict[str, Any]:
        """JSON-ready definition, enough to rebuild the sweep without its file."""
        return {
            "format": 1,
            "name": self.name,
            "scenario": self.base_ref,
            "scenario_tree": self.base.raw,
            "base_dir": None if self.base.base_dir is None else str(self.base.base_dir),
            "overrides": self.overrides,
            "axes": [[name, list(values)] for name, values in self.axes],
            "seeds": list(self.seeds),
            "runs": self.n_runs,
        }

    @classmethod
    def from_manifest(cls, data: Mapping[str, Any]) -> Sweep:
        """Rebuild a sweep from :meth:`to_manifest` output (cells are not re-validated)."""
        from fieldseek.scenario import scenario_from_dict

        base_dir = None if data.get("base_dir") is None else Path(data["base_dir"])
        base = scenario_from_dict(data["scenario_tree"], base_dir=base_dir)
        return cls(name=str(data["name"]), base=base, base_ref=str(data["scenario"]),
                   overrides=dict(data.get("overrides", {})),
                   axes=tuple((str(n), tuple(v)) for n, v in data.get("axes", [])),
                   seeds=tuple(int(s) for s in data["seeds"]))


#: Cell scenarios kept per process by :func:`cell_scenario` (validation costs ~50 ms each).
CELL_CACHE_SIZE = 16
_CELL_CACHE: OrderedDict[str, Scenario] = OrderedDict()


def cell_scenario(base: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``base.with_overrides(overrides)``, memoised for the last :data:`CELL_CACHE_SIZE` cells.

    Every seed of a cell shares one scenario, so a worker validates each cell once.

    Parameters
    ----------
    base : Scenario
        The base scenario.
    overrides : mapping
        Dotted key paths to values.

    Returns
    -------
    Scenario
        The validated (frozen, shared) scenario.
    """
    key = canonical_json({"scenario": base.raw, "base_dir": str(base.base_dir),
                          "overrides": dict(overrides)})
    scenario = _CELL_CACHE.get(key)
    if scenario is None:
        scenario = base.with_overrides(overrides)
        _CELL_CACHE[key] = scenario
        while len(_CELL_CACHE) > CELL_CACHE_SIZE:
            _CELL_CACHE.popitem(last=False)
    else:
        _CELL_CACHE.move_to_end(key)
    return scenario


def _flatten(table: Mapping[str, Any], prefix: str = "", section: str = "axes",
             seen: dict[str, str] | None = None) -> dict[str, Any]:
    """``{"robots": {"count": [...]}}`` and ``{"robots.count": [...]}`` both -> dotted keys.

    A key given both ways (``"robots.count" = [...]`` and ``[axes.robots] count = [...]``)
    raises :class:`ScenarioError` instead of one silently replacing the other.
    """
    seen = {} if seen is None else seen
    out: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, dotted + ".", section, seen))
            continue
        spelled = (f'"{dotted}"' if not prefix else
                   f"[{section}.{prefix.rstrip('.')}] {key}" if "." not in key else
                   f'[{section}.{prefix.rstrip(".")}] "{key}"')
        if dotted in seen:
            raise ScenarioError(f'sweep: {section}."{dotted}": given twice (as {seen[dotted]} '
                                f"and as {spelled}); keep one")
        seen[dotted] = spelled
        out[dotted] = value
    return out


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    from fieldseek.experiment.limits import MAX_SEED, MAX_SWEEP_SEEDS

    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ScenarioError(f"{where}seeds = {value}: a count must be an integer >= 1")
        if value > MAX_SWEEP_SEEDS:
            raise ScenarioError(f"{where}seeds = {value}: at most {MAX_SWEEP_SEEDS:,} seeds")
        return tuple(range(value))
    if isinstance(value, list) and value and all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= MAX_SEED
            for s in value):
        if len(value) > MAX_SWEEP_SEEDS:
            raise ScenarioError(f"{where}seeds: a list of {len(value):,} seeds; at most "
                                f"{MAX_SWEEP_SEEDS:,}")
        if len(set(value)) != len(value):
            raise ScenarioError(f"{where}seeds = {value}: repeated seed")
        return tuple(value)
    shown = repr(value) if len(repr(value)) <= 120 else repr(value)[:117] + "..."
    raise ScenarioError(f"{where}seeds = {shown}: must be a count >= 1 or a non-empty list "
                        f"of distinct integers from 0 to 2**63 - 1")


def _json_ready(value: Any, where: str) -> None:
    try:
        canonical_json(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where} = {value!r}: not representable in a run key "
                            "(dates and non-finite numbers are not allowed)") from None


def _blame(fixed: Scenario, cell: Mapping[str, Any], message: str) -> str:
    """The message for a cell that failed: name the axis whose value alone gives the error."""
    for key, value in cell.items():
        try:
            fixed.with_overrides({key: value})
        except ScenarioError as err:
            if str(err) == message:
                return f'sweep: axes."{key}" = {value!r}: {message}'
    shown = ", ".join(f"{k} = {value_label(v)}" for k, v in cell.items())
    return f"sweep: cell ({shown}): {message}"


def sweep_from_dict(tree: Mapping[str, Any], *, base_dir: Path | None = None,
                    name: str = "sweep", check_strategies: bool = True) -> Sweep:
    """Validate a sweep key tree (as parsed from TOML) into a :class:`Sweep`.

    Parameters
    ----------
    tree : mapping
        ``scenario``, ``seeds``, ``[axes]`` and optionally ``name`` and ``[overrides]``.
    base_dir : Path, optional
        Folder a relative ``scenario`` path is resolved against (default: the working folder).
    name : str, optional
        Name used when the tree has none.
    check_strategies : bool, optional
        Refuse ``planner.strategy`` values that are not registered strategies (default True;
        turn off for a custom run function with its own strategy names).

    Returns
    -------
    Sweep
        The validated sweep; every cell's scenario has been built once.

    Raises
    ------
    ScenarioError
        On the first bad key or value, naming it (``axes."robots.count" = 2: ...``).
    """
    unknown = sorted(set(tree) - set(_SWEEP_KEYS))
    if unknown:
        raise ScenarioError(f"sweep: {unknown[0]}: unknown key (known: {', '.join(_SWEEP_KEYS)})")
    sweep_name = tree.get("name", name)
    if not isinstance(sweep_name, str) or not sweep_name:
        raise ScenarioError(f"sweep: name = {sweep_name!r}: must be a non-empty string")
    ref = tree.get("scenario")
    if not isinstance(ref, str) or not ref:
        raise ScenarioError("sweep: scenario: missing (a built-in name or a path to a .toml)")
    if ref not in builtin_scenarios():
        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        ref = str(path.resolve()) if path.is_file() else str(path)
    base = load_scenario(ref)
    seeds = _seeds(tree.get("seeds", 1), "sweep: ")

    overrides_table = tree.get("overrides", {})
    axes_table = tree.get("axes", {})
    for section, table in (("overrides", overrides_table), ("axes", axes_table)):
        if not isinstance(table, dict):
            raise ScenarioError(f"sweep: {section}: must be a table ([{section}])")
    overrides = _flatten(overrides_table, section="overrides")
    for key, value in overrides.items():
        _json_ready(value, f"sweep: overrides.{key}")
    try:
        fixed = cell_scenario(base, overrides)
    except ScenarioError as err:
        raise ScenarioError(f"sweep: overrides: {err}") from None

    axes: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in _flatten(axes_table, section="axes").items():
        where = f'sweep: axes."{key}"'
        if key == "run.seed":
            raise ScenarioError(f"{where}: not sweepable (use seeds = ... for the seeds)")
        if key in overrides:
            raise ScenarioError(f"{where}: also set in [overrides]; keep one")
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} = {values!r}: must be a non-empty list of values")
        for value in values:
            _json_ready(value, where)
        if len({canonical_json(v) for v in values}) != len(values):
            raise ScenarioError(f"{where} = {values!r}: repeated value")
        if key == "planner.strategy" and check_strategies:
            from fieldseek.planning.registry import available_strategies

            known = available_strategies()
            for value in values:
                if value not in known:
                    raise ScenarioError(f"{where} = {value!r}: unknown strategy "
                                        f"(known: {', '.join(known)})")
        axes.append((key, tuple(values)))

    sweep = Sweep(name=sweep_name, base=base, base_ref=ref, overrides=overrides,
                  axes=tuple(axes), seeds=seeds)
    from fieldseek.experiment.limits import MAX_SWEEP_RUNS

    if sweep.n_runs > MAX_SWEEP_RUNS:
        raise ScenarioError(f"sweep: {sweep.n_cells:,} cells x {len(seeds):,} seeds = "
                            f"{sweep.n_runs:,} runs, more than the {MAX_SWEEP_RUNS:,} allowed")
    from fieldseek.experiment.limits import episode_bytes

    peak = 0
    for cell in sweep.cells():  # every cell, since values may be valid alone but not together
        try:
            peak = max(peak, episode_bytes(sweep.scenario(cell)))
        except ScenarioError as err:
            raise ScenarioError(_blame(fixed, cell, str(err))) from None
    sweep = dataclasses.replace(sweep, episode_bytes=peak)
    if (check_strategies and "planner.strategy" not in sweep.axis_names):
        from fieldseek.planning.registry import available_strategies

        if fixed.planner.strategy not in available_strategies():
            raise ScenarioError(f"sweep: planner.strategy = {fixed.planner.strategy!r}: unknown "
                                f"strategy (known: {', '.join(available_strategies())})")
    return sweep


def load_sweep(path: str | Path, *, check_strategies: bool = True) -> Sweep:
    """Read and validate a sweep TOML file.

    Parameters
    ----------
    path : str or Path
        The sweep file; a relative ``scenario`` path in it is relative to the file's folder.
    check_strategies : bool, optional
        See :func:`sweep_from_dict`.

    Returns
    -------
    Sweep
        The validated sweep.

    Raises
    ------
    ScenarioError
        When the file is missing or not TOML, or a key or value is bad (one line naming it).
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"sweep {str(path)!r}: no such file")
    try:
        tree = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"sweep {path}: invalid TOML: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"sweep {path}: unreadable: {err}") from None
    return sweep_from_dict(tree, base_dir=path.resolve().parent, name=path.stem,
                           check_strategies=check_strategies)


# ---------------------------------------------------------------------------------------------
# One run, executed wherever the back-end puts it
