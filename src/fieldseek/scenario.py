"""Scenarios: frozen dataclasses read from TOML and validated at the boundary.

A scenario file has the sections ``[domain]``, ``[field]`` (with ``[[field.sources]]``),
``[robots]``, ``[planner]``, ``[estimation]`` and ``[run]`` (DESIGN.md §4). Every key has a
type, a default and a valid range declared once, in the ``_SCHEMA`` table below; a bad key or
value raises :class:`ScenarioError` with one line naming it, e.g.
``robots.count = 2: must be an integer >= 3``.

Built-in scenarios live in ``fieldseek/scenarios/*.toml`` and are loaded by name.
"""

from __future__ import annotations

import copy
import functools
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import FieldStepper, make_stepper
from fieldseek.field.simulation import (
    InitialFieldError,
    initial_field_from,
    load_initial_array,
    truth_stepper_from,
)

#: The filter needs this many robots reporting: ``robots.failure_step`` stops one robot only
#: while more than this many are active, so it needs ``robots.count`` above it.
MIN_ACTIVE_ROBOTS = 3


class ScenarioError(ValueError):
    """A scenario key or value is invalid; the message names it."""


# ---------------------------------------------------------------------------------------------
# The typed configuration


@dataclass(frozen=True)
class SourceConfig:
    """One source: an initial Gaussian plume and an optional continuous release."""

    position: tuple[float, float]
    amplitude: float = 10.0
    width: float = 8.0
    emission: float = 0.0


@dataclass(frozen=True)
class DomainConfig:
    """The node grid and its boundary condition."""

    size: tuple[int, int] = (100, 100)
    spacing: float = 1.0
    boundary: str = "dirichlet"

    @functools.cached_property
    def grid(self) -> Grid:
        """The :class:`~fieldseek.field.grid.Grid` of this domain (built once)."""
        return Grid(self.size[0], self.size[1], self.spacing)


@dataclass(frozen=True)
class FieldConfig:
    """The PDE's coefficients, its time step, the initial field and the sources."""

    diffusion: float = 0.1
    advection: tuple[float, float] = (0.0, 0.0)
    dt: float = 1.0
    scheme: str = "auto"
    initial: str = "sources"
    sources: tuple[SourceConfig, ...] = ()


@dataclass(frozen=True)
class RobotsConfig:
    """The team: count, start, formation, speed, sensing and faults.

    ``speed`` is the formation centre's v_c; each robot may go ``max_speed_ratio`` times
    faster, so that the shape can be corrected while the centre moves. ``dropout`` is the
    per-reading probability of a missing reading; ``failure_step`` > 0 is the step at which
    the last robot stops reporting for good (0: never).

    Sensors as they are in the field (:mod:`fieldseek.robots.sensors`): ``sensing = "camera"``
    reads every node within ``camera_half_width`` of a robot; ``outlier_rate`` and
    ``outlier_scale`` (× noise_std) add spikes; ``stuck_step`` > 0 freezes the first robot's
    reading from that step on; ``burst_dropout`` is the fraction of steps on which every
    reading is missing, in runs of mean length ``burst_length`` steps.
    """

    count: int = 4
    start: tuple[float, float] = (10.0, 10.0)
    formation_radius: float = 3.0
    speed: float = 1.0
    noise_std: float = 0.05
    sensing: str = "point"
    footprint_half_width: float = 0.0
    formation_gain: float = 0.5
    max_speed_ratio: float = 2.0
    dropout: float = 0.0
    failure_step: int = 0
    camera_half_width: float = 0.0
    outlier_rate: float = 0.0
    outlier_scale: float = 50.0
    stuck_step: int = 0
    burst_dropout: float = 0.0
    burst_length: float = 10.0


@dataclass(frozen=True)
class PlannerConfig:
    """The strategy, the episode's source limit, and the strategy's own options.

    Only the option keys the file gives are stored; each planner supplies its own defaults
    (see :mod:`fieldseek.planning.registry`), so a default lives in one place.
    """

    strategy: str = "proposed"
    source_limit: int = 0
    confidence: float = 0.0
    given: tuple[tuple[str, Any], ...] = ()

    def options(self) -> dict[str, Any]:
        """The strategy options given in the scenario, as a plain dict."""
        return dict(self.given)


@dataclass(frozen=True)
class EstimationConfig:
    """Reconstruction settings: the mapper (``method``), what it learns, and its options.

    ``fill`` applies to the ``paper`` mapper; ``ensemble`` and ``localization`` to ``enkf``.
    ``identify`` lists the field parameters learned from the readings, starting from the
    priors; the others are taken from ``[field]``, as the paper does.
    """

    method: str = "plume"
    fill: str = "local-model"
    identify: tuple[str, ...] = ()
    prior_diffusion: float = 0.05
    prior_advection: tuple[float, float] = (0.0, 0.0)
    ensemble: int = 32
    localization: float = 15.0
    given: tuple[tuple[str, Any], ...] = ()

    def options(self) -> dict[str, Any]:
        """The section as a plain dict, as mapper factories take it (method options too)."""
        return {"method": self.method, "fill": self.fill, "identify": self.identify,
                "prior_diffusion": self.prior_diffusion,
                "prior_advection": self.prior_advection, "ensemble": self.ensemble,
                "localization": self.localization, **dict(self.given)}


#: The keys of ``[estimation]`` that are fields of :class:`EstimationConfig`; the others are
#: a method's own options, kept as given (each method owns its defaults).
_ESTIMATION_OWN = frozenset({"method", "fill", "identify", "prior_diffusion",
                             "prior_advection", "ensemble", "localization"})
#: Most members an ensemble method may be asked for.
MAX_ENSEMBLE = 4096


@dataclass(frozen=True)
class RunConfig:
    """Step budget, seed and recording interval."""

    steps: int = 300
    seed: int = 0
    record_every: int = 10


@dataclass(frozen=True)
class Scenario:
    """A whole validated scenario.

    Attributes
    ----------
    name : str
        Scenario name.
    domain, field, robots, planner, estimation, run
        The sections.
    raw : dict
        The normalised key tree it was built from (for overrides and provenance).
    base_dir : Path or None
        Folder that relative paths in the file (``field.initial``) are resolved against.
    """

    name: str
    domain: DomainConfig
    field: FieldConfig
    robots: RobotsConfig
    planner: PlannerConfig
    estimation: EstimationConfig
    run: RunConfig
    raw: dict[str, Any] = dataclass_field(repr=False, compare=False, default_factory=dict)
    base_dir: Path | None = dataclass_field(repr=False, compare=False, default=None)

    @property
    def grid(self) -> Grid:
        """The node grid of the domain."""
        return self.domain.grid

    def source_positions(self) -> FloatArray:
        """Source centres, shape (S, 2), domain units."""
        return np.array([s.position for s in self.field.sources], dtype=np.float64).reshape(-1, 2)

    def initial_field(self) -> FloatArray:
        """The true field at step 0: the plumes, or ``field.initial``'s array.

        Returns
        -------
        ndarray, shape (nx, ny)
            The field, zero on Dirichlet walls.

        Raises
        ------
        ScenarioError
            Naming ``field.initial`` when its file cannot be used.
        """
        srcs, spec = self.field.sources, self.field.initial
        array = None
        if spec != "sources":
            path = Path(spec)
            if not path.is_absolute() and self.base_dir is not None:
                path = self.base_dir / path
            try:
                array = load_initial_array(path, self.grid.shape)
            except InitialFieldError as err:
                raise ScenarioError(f"field.initial = {spec!r}: {err}") from None
        return initial_field_from(self.grid, self.domain.boundary, self.source_positions(),
                                  np.array([s.amplitude for s in srcs]),
                                  np.array([s.width for s in srcs]), array)

    def truth_stepper(self) -> FieldStepper:
        """The stepper of the true field (diffusion, wind, walls, the sources' release).

        Returns
        -------
        FieldStepper
            Substepping where ``field.dt`` exceeds the stability limit.

        Raises
        ------
        ScenarioError
            Naming ``field.scheme`` and ``field.dt`` when no stable step exists.
        """
        f, srcs = self.field, self.field.sources
        try:
            return truth_stepper_from(self.grid, f.diffusion, f.advection, f.dt,
                                      self.domain.boundary, f.scheme, self.source_positions(),
                                      np.array([s.emission for s in srcs]),
                                      np.array([s.width for s in srcs]))
        except ValueError as err:
            raise ScenarioError(f"field.scheme = {f.scheme!r}, field.dt = {f.dt:g}: "
                                f"{err}") from None

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with some keys replaced, validated like a file.

        Parameters
        ----------
        overrides : mapping
            Dotted key paths to new values, e.g. ``{"robots.count": 6, "run.seed": 3}``.

        Returns
        -------
        Scenario
            The new scenario.
        """
        tree = copy.deepcopy(self.raw)
        for dotted, value in overrides.items():
            parts = dotted.split(".")
            node = tree
            for part in parts[:-1]:
                if not isinstance(node.get(part, {}), dict):
                    raise ScenarioError(f"{dotted}: {part} is not a section")
                node = node.setdefault(part, {})
            node[parts[-1]] = value
        return scenario_from_dict(tree, base_dir=self.base_dir)


# ---------------------------------------------------------------------------------------------
# Validation: one table of key -> (checker, description)

Check = Callable[[Any], Any]


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError
    value = float(value)
    if not math.isfinite(value):
        raise ValueError
    return value


def real(lo: float | None = None, *, strict: bool = False,
         hi: float | None = None) -> tuple[Check, str]:
    """A finite real number, at least (or above, with ``strict``) ``lo``, at most ``hi``.

    Parameters
    ----------
    lo : float, optional
        Lower bound (none by default).
    strict : bool, optional
        Refuse ``lo`` itself.
    hi : float, optional
        Upper bound, inclusive (none by default).

    Returns
    -------
    tuple of (callable, str)
        The check and the text of the error message.
    """
    def check(v: Any) -> float:
        x = _number(v)
        if lo is not None and (x < lo or (strict and x == lo)):
            raise ValueError
        if hi is not None and x > hi:
            raise ValueError
        return x
    bound = "" if lo is None else f" {'>' if strict else '>='} {lo:g}"
    if hi is not None:
        bound += f"{' and' if bound else ''} <= {hi:g}"
    return check, f"must be a finite number{bound}"


def integer(lo: int, hi: int | None = None) -> tuple[Check, str]:
    """An integer at least ``lo`` (and at most ``hi``)."""
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo or (hi is not None and v > hi):
            raise ValueError
        return int(v)
    if hi is None:
        return check, f"must be an integer >= {lo}"
    return check, f"must be an integer >= {lo} and <= {hi}"


def choice(*options: str) -> tuple[Check, str]:
    """One of the given strings."""
    def check(v: Any) -> str:
        if v not in options:
            raise ValueError
        return str(v)
    return check, "must be one of " + ", ".join(repr(o) for o in options)


def pair(item: tuple[Check, str]) -> tuple[Check, str]:
    """A list of two items, each passing ``item``."""
    inner, text = item
    def check(v: Any) -> tuple[Any, Any]:
        if not isinstance(v, list | tuple) or len(v) != 2:
            raise ValueError
        return (inner(v[0]), inner(v[1]))
    return check, "must be a list of two values that each " + text.removeprefix("must ")


def subset(*options: str) -> tuple[Check, str]:
    """A list of distinct strings, each one of ``options``."""
    def check(v: Any) -> tuple[str, ...]:
        if not isinstance(v, list | tuple) or len(set(v)) != len(v) or any(
                not isinstance(x, str) or x not in options for x in v):
            raise ValueError
        return tuple(str(x) for x in v)
    return check, "must be a list of distinct names from " + ", ".join(repr(o) for o in options)


def positive_list() -> tuple[Check, str]:
    """A non-empty list of finite numbers > 0."""
    def check(v: Any) -> list[float]:
        if not isinstance(v, list | tuple) or not v:
            raise ValueError
        values = [_number(x) for x in v]
        if min(values) <= 0.0:
            raise ValueError
        return values
    return check, "must be a non-empty list of numbers > 0"


def boolean() -> tuple[Check, str]:
    """A TOML boolean."""
    def check(v: Any) -> bool:
        if not isinstance(v, bool):
            raise ValueError
        return v
    return check, "must be true or false"


def text() -> tuple[Check, str]:
    """A non-empty string."""
    def check(v: Any) -> str:
        if not isinstance(v, str) or not v:
            raise ValueError
        return v
    return check, "must be a non-empty string"


#: Largest seed (``run.seed``, ``--seed``, sweep seeds): stored as a netCDF int64 attribute.
MAX_SEED = 2**63 - 1
#: Largest node count per axis and in all of ``domain.size`` (validation alone allocates a
#: few grids; the memory an episode needs is checked by :mod:`fieldseek.experiment.limits`).
MAX_AXIS_NODES = 100_000
MAX_NODES = 100_000_000
#: Largest source amplitude and emission, and sensor noise std: far above any physical use,
#: low enough that squares and sums over the grid stay finite in float64.
MAX_MAGNITUDE = 1e12
MAX_NOISE_STD = 1e6
#: Largest node spacing (its square and the grid's extent must stay finite).
MAX_SPACING = 1e6
#: Largest team and number of Algorithm 1 candidates (both cost per step, in Python).
MAX_ROBOTS = 10_000
MAX_CANDIDATES = 10_000

_SCHEMA: dict[str, dict[str, tuple[Check, str]]] = {
    "domain": {"size": pair(integer(3, MAX_AXIS_NODES)),
               "spacing": real(0.0, strict=True, hi=MAX_SPACING),
               "boundary": choice("dirichlet", "neumann", "outflow")},
    "field": {"diffusion": real(0.0), "advection": pair(real()), "dt": real(0.0, strict=True),
              "scheme": choice("auto", "upwind", "central", "lax-wendroff"),
              "initial": text()},
    "field.sources": {"position": pair(real()), "amplitude": real(0.0, hi=MAX_MAGNITUDE),
                      "width": real(0.0, strict=True),
                      "emission": real(0.0, hi=MAX_MAGNITUDE)},
    "robots": {"count": integer(3, MAX_ROBOTS), "start": pair(real()),
               "formation_radius": real(0.0, strict=True), "speed": real(0.0, strict=True),
               "noise_std": real(0.0, hi=MAX_NOISE_STD), "sensing": choice("point", "footprint"),
               "footprint_half_width": real(0.0), "formation_gain": real(0.0, strict=True),
               "max_speed_ratio": real(1.0, strict=True), "dropout": real(0.0),
               "failure_step": integer(0)},
    "planner": {"strategy": text(), "source_limit": integer(0),
                "destination_distance": real(0.0, strict=True),
                "candidates": integer(1, MAX_CANDIDATES),
                "temperature": real(0.0, strict=True), "similarity": choice("printed", "centre"),
                "distance_growth": real(1.0, strict=True), "stop_at_declared": boolean(),
                "revisit_angle": real(0.0, strict=True), "revisit_slope": real(0.0),
                "duplicate_radius": real(0.0, strict=True),
                "gradient_significance": real(0.0), "window": integer(4),
                "oscillation_ratio": real(0.0, strict=True), "rise_tolerance": real(0.0),
                "lawnmower_direction": choice("x", "y"), "lawnmower_repeat": boolean(),
                "informative_radii": positive_list(), "informative_candidates": integer(1),
                "informative_temperature": real(0.0), "informative_unseen": real(0.0),
                "informative_detection": real(0.0, strict=True),
                "informative_prior": real(0.0), "informative_wall": real(0.0),
                "informative_adopt": boolean(), "informative_interrupt": boolean(),
                "informative_lookahead": integer(0),
                "informative_settle": integer(1), "informative_patience": integer(0),
                "confidence": real(0.0)},
    "estimation": {"method": text(), "fill": choice("interpolate", "local-model", "truth"),
                   "identify": subset("diffusion", "advection"),
                   "prior_diffusion": real(0.0, strict=True), "prior_advection": pair(real()),
                   "ensemble": integer(2, MAX_ENSEMBLE), "localization": real(0.0, strict=True),
                   # a method's own options: stored only when given, defaulted by the method
                   "prior_length": real(0.0, strict=True),
                   "prior_amplitude": real(0.0, strict=True), "diffusion_spread": real(0.0),
                   "advection_spread": real(0.0), "parameter_weight": real(0.0, hi=1.0),
                   "parameter_update": choice("tangent", "ensemble"),
                   "plume_max_sources": integer(1, 64), "plume_search_every": integer(1),
                   "plume_iterations": integer(1, 100), "plume_add_iterations": integer(1, 100),
                   "plume_discrepancy": real(0.0),
                   "plume_discrepancy_power": real(0.0, strict=True, hi=1.0),
                   "plume_wall_discrepancy": real(0.0)},
    "run": {"steps": integer(1), "seed": integer(0, MAX_SEED), "record_every": integer(1)},
}


def fraction(*, below_one: bool = False) -> tuple[Check, str]:
    """A number in [0, 1] (or [0, 1) with ``below_one``)."""
    def check(v: Any) -> float:
        x = _number(v)
        if x < 0.0 or x > 1.0 or (below_one and x == 1.0):
            raise ValueError
        return x
    return check, f"must be a number in [0, 1{')' if below_one else ']'}"


#: Largest camera patch side in nodes (the patch buffers are preallocated at this size).
MAX_CAMERA_SIDE = 31

# Sensors as they are in the field (issue 14): the camera and the fault models.
_SCHEMA["robots"]["sensing"] = choice("point", "footprint", "camera")
_SCHEMA["robots"].update({
    "camera_half_width": real(0.0), "outlier_rate": fraction(),
    "outlier_scale": real(0.0), "stuck_step": integer(0),
    "burst_dropout": fraction(below_one=True), "burst_length": real(1.0),
})


def _check_sensors(sc: Scenario) -> None:
    """The camera and fault keys that depend on each other or on the grid."""
    r, spacing = sc.robots, sc.grid.spacing
    if r.sensing == "camera":
        side = math.floor(2.0 * r.camera_half_width / spacing + 2e-9) + 1
        if r.camera_half_width < 0.5 * spacing:
            raise ScenarioError(
                f"robots.camera_half_width = {r.camera_half_width:g}: must be at least half "
                f"the grid spacing ({0.5 * spacing:g}) with sensing = 'camera' (else a patch "
                "can hold no node)")
        if side > MAX_CAMERA_SIDE:
            raise ScenarioError(
                f"robots.camera_half_width = {r.camera_half_width:g}: a patch of {side}x{side} "
                f"nodes is above the limit of {MAX_CAMERA_SIDE}x{MAX_CAMERA_SIDE}")
    if r.stuck_step > 0 and r.count <= MIN_ACTIVE_ROBOTS:
        raise ScenarioError(
            f"robots.stuck_step = {r.stuck_step}: needs robots.count > {MIN_ACTIVE_ROBOTS} (the "
            f"stuck robot is excluded only while more than {MIN_ACTIVE_ROBOTS} remain; "
            f"robots.count = {r.count})")
    if r.burst_dropout > 0.0 and r.burst_dropout / (1.0 - r.burst_dropout) > r.burst_length:
        raise ScenarioError(
            f"robots.burst_dropout = {r.burst_dropout:g}: a fraction that high needs "
            f"robots.burst_length >= {r.burst_dropout / (1.0 - r.burst_dropout):g} "
            f"(got {r.burst_length:g})")


_SECTIONS: dict[str, type] = {
    "domain": DomainConfig, "field": FieldConfig, "robots": RobotsConfig,
    "planner": PlannerConfig, "estimation": EstimationConfig, "run": RunConfig,
}


def _check_table(table: Any, where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: must be a table")
    out: dict[str, Any] = {}
    schema = _SCHEMA[where.split("[")[0]]
    for key, value in table.items():
        if where == "field" and key == "sources":
            continue
        if key not in schema:
            known = ", ".join(sorted(schema))
            raise ScenarioError(f"{where}.{key}: unknown key (known: {known})")
        check, description = schema[key]
        try:
            out[key] = check(value)
        except (TypeError, ValueError):
            raise ScenarioError(f"{where}.{key} = {value!r}: {description}") from None
    return out


def _sources(table: dict[str, Any]) -> tuple[SourceConfig, ...]:
    raw = table.get("sources", [])
    if not isinstance(raw, list):
        raise ScenarioError("field.sources: must be an array of tables ([[field.sources]])")
    found = []
    for n, item in enumerate(raw):
        values = _check_table(item, f"field.sources[{n}]")
        if "position" not in values:
            raise ScenarioError(f"field.sources[{n}].position: missing")
        found.append(SourceConfig(**values))
    return tuple(found)


def _check_size(sc: Scenario) -> None:
    nx, ny = sc.domain.size
    if nx * ny > MAX_NODES:
        raise ScenarioError(f"domain.size = [{nx}, {ny}]: {nx * ny:,} nodes, more than the "
                            f"{MAX_NODES:,} allowed")


def _check_footprint(sc: Scenario) -> None:
    extent = max(sc.grid.extent)
    if sc.robots.footprint_half_width > extent:
        raise ScenarioError(f"robots.footprint_half_width = {sc.robots.footprint_half_width:g}: "
                            f"larger than the domain ({extent:g})")


def _check_geometry(sc: Scenario) -> None:
    grid = sc.grid
    lx, ly = grid.extent
    for n, src in enumerate(sc.field.sources):
        if not grid.contains(np.array(src.position)):
            raise ScenarioError(
                f"field.sources[{n}].position = {list(src.position)}: outside the domain "
                f"[0, {lx:g}] x [0, {ly:g}]")
    margin = sc.robots.formation_radius
    if not grid.contains(np.array(sc.robots.start), margin):
        raise ScenarioError(
            f"robots.start = {list(sc.robots.start)}: the formation (radius {margin:g}) must fit "
            f"inside the domain [0, {lx:g}] x [0, {ly:g}]")
    if 2.0 * margin >= min(lx, ly):
        raise ScenarioError(
            f"robots.formation_radius = {margin:g}: the formation does not fit in the domain")
    if sc.robots.dropout >= 1.0:
        raise ScenarioError(f"robots.dropout = {sc.robots.dropout}: must be below 1")
    if sc.robots.failure_step > 0 and sc.robots.count <= MIN_ACTIVE_ROBOTS:
        raise ScenarioError(
            f"robots.failure_step = {sc.robots.failure_step}: needs robots.count > "
            f"{MIN_ACTIVE_ROBOTS} (a robot fails only while more than {MIN_ACTIVE_ROBOTS} are "
            f"active; robots.count = {sc.robots.count})")
    if sc.field.initial == "sources" and not sc.field.sources:
        raise ScenarioError("field.sources: initial = 'sources' needs at least one source")


def _check_planner(sc: Scenario) -> None:
    from fieldseek.planning.registry import build_planner

    try:
        build_planner(sc.planner.strategy, sc.planner.options())
    except ValueError as err:
        key = "planner.strategy" if "strategy" in str(err) else "planner"
        raise ScenarioError(f"{key}: {err}") from None


def _check_mapper(sc: Scenario) -> None:
    from fieldseek.estimation.mapper import build_mapper

    est = sc.estimation
    try:
        build_mapper(est.method, est.options())
    except ValueError as err:
        key = "estimation.method" if "method" in str(err) else "estimation"
        raise ScenarioError(f"{key}: {err}") from None
    if est.identify and est.method == "paper":
        raise ScenarioError(f"estimation.identify = {list(est.identify)}: the paper mapper "
                            "propagates with the scenario's θ and v; learning them needs "
                            "estimation.method = 'plume' or 'enkf'")
    if not est.identify:
        return
    f = sc.field
    theta = est.prior_diffusion if "diffusion" in est.identify else f.diffusion
    wind = est.prior_advection if "advection" in est.identify else f.advection
    try:  # the map starts from the priors: they need a stable step too
        make_stepper(sc.grid, theta, wind, f.dt, sc.domain.boundary, f.scheme)
    except ValueError as err:
        keys = " and ".join(f"estimation.prior_{'diffusion' if p == 'diffusion' else 'advection'}"
                            for p in est.identify)
        raise ScenarioError(f"{keys}: {err}") from None


def scenario_from_dict(tree: Mapping[str, Any], *, base_dir: Path | None = None) -> Scenario:
    """Validate a key tree (as parsed from TOML) into a :class:`Scenario`.

    Parameters
    ----------
    tree : mapping
        Top-level ``name`` and the section tables.
    base_dir : Path, optional
        Folder for relative paths in the tree.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        On the first bad key or value, naming it.
    """
    tree = dict(tree)
    unknown = set(tree) - set(_SECTIONS) - {"name"}
    if unknown:
        key = sorted(unknown)[0]
        known = ", ".join(["name", *_SECTIONS])
        raise ScenarioError(f"{key}: unknown key (known: {known})")
    name = tree.get("name", "unnamed")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name = {name!r}: must be a non-empty string")
    sections: dict[str, Any] = {}
    for section, cls in _SECTIONS.items():
        table = tree.get(section, {})
        values = _check_table(table, section)
        if section == "field":
            values["sources"] = _sources(table)
        if section in ("planner", "estimation"):
            own = (_ESTIMATION_OWN if section == "estimation"
                   else {"strategy", "source_limit", "confidence"})
            values = {**{k: v for k, v in values.items() if k in own},
                      "given": tuple(sorted((k, v) for k, v in values.items() if k not in own))}
        sections[section] = cls(**values)
    sc = Scenario(name=name, raw=copy.deepcopy(dict(tree)), base_dir=base_dir, **sections)
    _check_size(sc)
    _check_footprint(sc)
    _check_geometry(sc)
    _check_sensors(sc)
    sc.truth_stepper()  # raises ScenarioError when no stable step exists
    _check_planner(sc)
    _check_mapper(sc)
    if sc.field.initial != "sources":
        sc.initial_field()  # raises ScenarioError naming field.initial when the array is bad
    return sc


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("fieldseek") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


#: Largest scenario file read, bytes (a scenario is a few kB of TOML).
MAX_FILE_BYTES = 10_000_000


def _read_text(path: Path) -> str:
    """The UTF-8 text of a scenario file; ScenarioError naming it when it cannot be read."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ScenarioError(f"scenario {str(path)!r}: unreadable ({err.strerror or err})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"scenario {str(path)!r}: larger than {MAX_FILE_BYTES:,} bytes; "
                            "not a scenario file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"scenario {str(path)!r}: not a UTF-8 text file (byte "
                            f"{err.start}: {err.reason})") from None


#: Longest chain of ``base`` scenarios a file may build on (a longer one is taken as a cycle).
MAX_BASE_DEPTH = 8


def _merge_trees(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: tables merge key by key, anything else is replaced."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge_trees(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _read_tree(name_or_path: str | Path, depth: int = 0) -> tuple[dict[str, Any], Path | None]:
    """The key tree of a built-in name or a TOML file, with its ``base`` chain merged in."""
    text_name = str(name_or_path)
    if text_name in builtin_scenarios():
        resource = resources.files("fieldseek") / "scenarios" / f"{text_name}.toml"
        source, folder, label = resource.read_text(encoding="utf-8"), None, text_name
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                f"scenario {text_name!r}: no such file, and not a built-in scenario "
                f"(built-in: {', '.join(builtin_scenarios())})")
        source, folder, label = _read_text(path), path.resolve().parent, str(path)
    try:
        tree = tomllib.loads(source)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"scenario {label}: invalid TOML: {err}") from None
    if "base" not in tree:
        return tree, folder
    base = tree.pop("base")
    if not isinstance(base, str) or not base:
        raise ScenarioError(f"base = {base!r} in {label}: must be a built-in scenario name or "
                            "the path of a .toml file")
    if depth >= MAX_BASE_DEPTH:
        raise ScenarioError(f"base = {base!r} in {label}: more than {MAX_BASE_DEPTH} scenarios "
                            "build on each other (a cycle?)")
    ref: str | Path = base
    if base not in builtin_scenarios() and folder is not None and not Path(base).is_absolute():
        ref = folder / base
    parent, parent_folder = _read_tree(ref, depth + 1)
    initial = parent.get("field", {}).get("initial")
    if (isinstance(initial, str) and initial != "sources" and parent_folder is not None
            and not Path(initial).is_absolute()):
        parent["field"]["initial"] = str(parent_folder / initial)  # relative to its own file
    merged = _merge_trees(parent, tree)
    if "name" not in tree and folder is not None:
        merged["name"] = Path(name_or_path).stem  # not the base's name: outputs would clash
    return merged, folder


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path.

    A file may build on another scenario with a top-level ``base = "paper"`` (a built-in name,
    or a path relative to the file): its tables are merged key by key over the base's, any
    other value (a list such as ``[[field.sources]]``) replaces the base's; without a ``name``
    it is named after the file.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name (see :func:`builtin_scenarios`) or a path to a ``.toml`` file.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        When the file is missing or unreadable, or a key or value is invalid.
    """
    tree, folder = _read_tree(name_or_path)
    return scenario_from_dict(tree, base_dir=folder)


def scenario_template(name: str) -> str:
    """The TOML text of a built-in scenario, to start a file from.

    Parameters
    ----------
    name : str
        A built-in name.

    Returns
    -------
    str
        The file, comments included.

    Raises
    ------
    ScenarioError
        For a name that is not built in.
    """
    if name not in builtin_scenarios():
        raise ScenarioError(f"scenario {name!r}: not a built-in scenario (built-in: "
                            f"{', '.join(builtin_scenarios())})")
    resource = resources.files("fieldseek") / "scenarios" / f"{name}.toml"
    return resource.read_text(encoding="utf-8")


def scenario_summary(name: str) -> str:
    """The first comment line of a built-in scenario's file (what it is), or ``""``."""
    for line in scenario_template(name).splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""
