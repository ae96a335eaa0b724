"""A whole scenario, and reading a key tree into one, checked once.

Each section is built from its dataclass (:mod:`fieldseek.scenario.config`) by
:func:`fieldseek.options.build_options`, so the check and the message of every key come from
the field that declares it. ``[planner]`` and ``[estimation]`` hold the keys their methods
share; each subtable is one method's options (``[planner.informative]``,
``[estimation.plume]``), checked against that method's class in its registry, and the chosen
method is built here, once. A key that moved to its method's table is refused naming its new
place (:data:`MOVED`). Last come the checks that span sections (the formation inside Ω, a
stable step, the camera patch, …).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fieldseek.errors import ScenarioError
from fieldseek.field.files import FieldFileError, read_frame, read_trajectory, read_vector_frame
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import make_stepper
from fieldseek.field.replay import ReplayStepper, make_replay
from fieldseek.field.schedule import SourceSchedule, stop_times
from fieldseek.field.simulation import TruthStepper, initial_field_from, truth_stepper_from
from fieldseek.field.variable import WindTable
from fieldseek.options import build_options, checked, options_of, shared_fields
from fieldseek.registry import Registry
from fieldseek.scenario.config import (
    MAX_DIFFUSION,
    MAX_NODES,
    MIN_ACTIVE_ROBOTS,
    DomainConfig,
    EstimationConfig,
    FieldConfig,
    PlannerConfig,
    RobotsConfig,
    RunConfig,
    SourceConfig,
)

__all__ = ["MAX_CAMERA_SIDE", "MOVED", "SECTIONS", "Scenario", "apply_overrides",
           "check_confidence", "checked_run_value", "scenario_from_dict"]


@dataclasses.dataclass(frozen=True)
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
    raw: dict[str, Any] = dataclasses.field(repr=False, compare=False, default_factory=dict)
    base_dir: Path | None = dataclasses.field(repr=False, compare=False, default=None)

    @property
    def grid(self) -> Grid:
        """The node grid of the domain."""
        return self.domain.grid

    def source_positions(self) -> FloatArray:
        """Source centres, shape (S, 2), domain units."""
        return np.array([s.position for s in self.field.sources], dtype=np.float64).reshape(-1, 2)

    def path(self, spec: str) -> Path:
        """A file named by a key, relative to the scenario file's folder."""
        path = Path(spec)
        return path if path.is_absolute() or self.base_dir is None else self.base_dir / path

    @property
    def replays_truth(self) -> bool:
        """Whether the truth is a file (``field.truth``), not simulated."""
        return self.field.truth != "none"

    def diffusion_field(self) -> float | FloatArray:
        """θ: ``field.diffusion``, or the array of its file.

        Returns
        -------
        float or ndarray, shape (nx, ny)
            θ, length² per unit time.

        Raises
        ------
        ScenarioError
            Naming ``field.diffusion`` and its file when the file cannot be used.
        """
        spec = self.field.diffusion_file
        if not spec:
            return self.field.diffusion
        try:
            theta = read_frame(self.path(spec), self.grid.shape)
            if theta.min() < 0.0 or theta.max() > MAX_DIFFUSION:
                raise FieldFileError(f"θ must be in [0, {MAX_DIFFUSION:g}] (it spans "
                                     f"[{theta.min():g}, {theta.max():g}])")
        except FieldFileError as err:
            raise ScenarioError(f"field.diffusion = {spec!r}: {err}") from None
        return theta

    def wind(self) -> tuple[float, float] | FloatArray | WindTable:
        """v: ``field.advection``'s pair, its file's array, or its v(t) table.

        Returns
        -------
        tuple of float, ndarray of shape (2, nx, ny), or WindTable
            The wind, length per unit time.

        Raises
        ------
        ScenarioError
            Naming ``field.advection`` and its file when the file cannot be used.
        """
        f = self.field
        if f.advection_table:
            rows = np.array(f.advection_table, dtype=np.float64)
            return WindTable(rows[:, 0].copy(), rows[:, 1:].copy())
        if not f.advection_file:
            return f.advection
        try:
            return read_vector_frame(self.path(f.advection_file), self.grid.shape)
        except FieldFileError as err:
            raise ScenarioError(f"field.advection = {f.advection_file!r}: {err}") from None

    def source_schedule(self) -> SourceSchedule:
        """The sources' puffs, releases and their start and stop times."""
        srcs = self.field.sources
        return SourceSchedule(self.source_positions(),
                              np.array([s.amplitude for s in srcs], dtype=np.float64),
                              np.array([s.emission for s in srcs], dtype=np.float64),
                              np.array([s.width for s in srcs], dtype=np.float64),
                              np.array([s.start for s in srcs], dtype=np.float64),
                              stop_times(np.array([s.stop for s in srcs], dtype=np.float64)))

    def initial_field(self) -> FloatArray:
        """The true field at step 0.

        The plumes present then, ``field.initial``'s array, or the truth file's field at 0.

        Returns
        -------
        ndarray, shape (nx, ny)
            The field, zero on Dirichlet walls (unless replayed from a file).

        Raises
        ------
        ScenarioError
            Naming ``field.initial`` (or ``field.truth``) when its file cannot be used.
        """
        if self.replays_truth:
            return self._replay().initial()
        srcs, spec = self.field.sources, self.field.initial
        array = None
        if spec != "sources":
            try:
                array = read_frame(self.path(spec), self.grid.shape)
            except FieldFileError as err:
                raise ScenarioError(f"field.initial = {spec!r}: {err}") from None
        present = np.array([s.start == 0.0 for s in srcs], dtype=bool)
        return initial_field_from(self.grid, self.domain.boundary, self.source_positions(),
                                  np.array([s.amplitude for s in srcs]) * present,
                                  np.array([s.width for s in srcs]), array)

    def _replay(self) -> ReplayStepper:
        spec = self.field.truth
        try:
            return make_replay(read_trajectory(self.path(spec)), self.grid, self.field.dt,
                               self.run.steps * self.field.dt)
        except (FieldFileError, ValueError) as err:
            raise ScenarioError(f"field.truth = {spec!r}: {err}") from None

    def truth_stepper(self) -> TruthStepper | ReplayStepper:
        """The stepper of the true field, a new one (at time 0) per call.

        It steps diffusion, wind, walls and the sources' release, or replays ``field.truth``.

        Returns
        -------
        FieldStepper, VariableStepper, ScheduledStepper or ReplayStepper
            Substepping where ``field.dt`` exceeds the stability limit.

        Raises
        ------
        ScenarioError
            Naming ``field.scheme`` and ``field.dt`` when no stable step exists, or the key
            of a file that cannot be used.
        """
        if self.replays_truth:
            return self._replay()
        f, srcs = self.field, self.field.sources
        theta, wind = self.diffusion_field(), self.wind()
        try:
            return truth_stepper_from(self.grid, theta, wind, f.dt,
                                      self.domain.boundary, f.scheme, self.source_positions(),
                                      np.array([s.emission for s in srcs]),
                                      np.array([s.width for s in srcs]),
                                      self.source_schedule())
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
        return scenario_from_dict(apply_overrides(self.raw, overrides), base_dir=self.base_dir)


SECTIONS: dict[str, type] = {
    "domain": DomainConfig, "field": FieldConfig, "robots": RobotsConfig,
    "planner": PlannerConfig, "estimation": EstimationConfig, "run": RunConfig,
}

_INFORMATIVE_MOVED = ("radii", "candidates", "temperature", "unseen", "detection", "prior",
                      "wall", "lookahead", "adopt", "interrupt", "settle", "patience")
_ENKF_MOVED = ("ensemble", "localization", "prior_length", "prior_amplitude",
               "diffusion_spread", "advection_spread", "parameter_weight", "parameter_update")
_PLUME_MOVED = ("max_sources", "search_every", "iterations", "add_iterations", "discrepancy",
                "discrepancy_power", "wall_discrepancy")
#: Flat keys of earlier versions → the table and key they moved to.
MOVED: dict[str, dict[str, tuple[str, str]]] = {
    "planner": {
        "lawnmower_direction": ("planner.lawnmower", "direction"),
        "lawnmower_repeat": ("planner.lawnmower", "repeat"),
        **{f"informative_{k}": ("planner.informative", k) for k in _INFORMATIVE_MOVED},
    },
    "estimation": {
        "fill": ("estimation.paper", "fill"),
        **{k: ("estimation.enkf", k) for k in _ENKF_MOVED},
        **{f"plume_{k}": ("estimation.plume", k) for k in _PLUME_MOVED},
    },
}

#: Largest camera patch side in nodes (the patch buffers are preallocated at this size).
MAX_CAMERA_SIDE = 31


def _registry(section: str) -> Registry:
    # imported on use: the registries import the methods, which may read scenario constants
    if section == "planner":
        from fieldseek.planning.registry import STRATEGIES
        return STRATEGIES
    from fieldseek.estimation.registry import MAPPERS
    return MAPPERS


def _table(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: must be a table")
    return dict(value)


def _refuse_moved(section: str, key: str) -> None:
    if key in MOVED.get(section, {}):
        table, new = MOVED[section][key]
        also = (" (and [estimation.plume] fill for the plume mapper's inner map)"
                if key == "fill" else "")
        raise ScenarioError(f"{section}.{key}: moved to [{table}] {new}{also}; on the command "
                            f"line --set {table}.{new}=...")


def _sources(raw: Any) -> tuple[SourceConfig, ...]:
    if not isinstance(raw, list):
        raise ScenarioError("field.sources: must be an array of tables ([[field.sources]])")
    found = []
    for n, item in enumerate(raw):
        where = f"field.sources[{n}]"
        item = _table(item, where)
        if "position" not in item:
            raise ScenarioError(f"{where}.position: missing")
        found.append(build_options(SourceConfig, item, where))
    return tuple(found)


#: Per method section: the key naming its method and the field that keeps the built object.
_METHOD_FIELDS = {"planner": ("strategy", "planner"), "estimation": ("method", "mapper")}


def _method_section(section: str, table: dict[str, Any]) -> Any:
    """``[planner]`` or ``[estimation]``: shared keys, then each method's own table."""
    cls = SECTIONS[section]
    name_key, object_field = _METHOD_FIELDS[section]
    subtables = {k: v for k, v in table.items() if isinstance(v, dict)}
    flat = {k: v for k, v in table.items() if k not in subtables}
    groups = {kind: options_of(kind) for kind in shared_fields(cls).values()}
    own = options_of(cls)
    registry = _registry(section)
    for key in flat:
        _refuse_moved(section, key)
        if key in own or any(key in g for g in groups.values()):
            continue
        if key in registry.names():  # read only for a key no class knows (a scan of plugins)
            raise ScenarioError(f"{section}.{key} = {flat[key]!r}: must be a table (the options "
                                f"of the {registry.kind} {key!r})")
        known = ", ".join([*own, *(k for g in groups.values() for k in g)])
        raise ScenarioError(f"{section}.{key}: unknown key (known: {known}; a method's own "
                            f"options go in its table, [{section}.<name>])")
    shared_values = {kind: build_options(kind, {k: v for k, v in flat.items() if k in keys},
                                         section)
                     for kind, keys in groups.items()}
    config = build_options(cls, {k: v for k, v in flat.items() if k in own}, section,
                           shared_values)
    chosen = getattr(config, name_key)
    try:
        registry.get(chosen)
    except ValueError as err:
        raise ScenarioError(f"{section}.{name_key} = {chosen!r}: {err}") from None
    # every table given is checked, chosen or not; each method is built once
    built = {name: registry.build(name, subtables[name], shared_values)
             for name in sorted(subtables)}
    method = built[chosen] if chosen in built else registry.build(chosen, {}, shared_values)
    return dataclasses.replace(config, **{object_field: method},
                               tables=tuple(sorted(subtables.items())))


def _section(section: str, value: Any) -> Any:
    table = _table(value, section)
    if section in ("planner", "estimation"):
        return _method_section(section, table)
    sources = table.pop("sources", []) if section == "field" else None
    config = build_options(SECTIONS[section], table, section)
    if sources is not None:
        config = dataclasses.replace(config, sources=_sources(sources))
    return config


#: Narrowest source, × domain.spacing: a Gaussian of sd half a spacing still puts 60% of its
#: peak on the nearest node, a narrower one may leave every node near 0.
MIN_SOURCE_WIDTH = 0.5
#: Relative tolerance of a bound computed from another key (9.000000000000002 is 9).
_ROUNDING = 1e-9


def _check_size(sc: Scenario) -> None:
    nx, ny = sc.domain.size
    if nx * ny > MAX_NODES:
        raise ScenarioError(f"domain.size = [{nx}, {ny}]: {nx * ny:,} nodes, more than the "
                            f"{MAX_NODES:,} allowed")
    extent = max(sc.grid.extent)
    if sc.robots.footprint_half_width > extent:
        raise ScenarioError(f"robots.footprint_half_width = {sc.robots.footprint_half_width:g}: "
                            f"larger than the domain ({extent:g})")


def _check_geometry(sc: Scenario) -> None:
    grid = sc.grid
    lx, ly = grid.extent
    for n, src in enumerate(sc.field.sources):
        if src.width < MIN_SOURCE_WIDTH * grid.spacing:
            raise ScenarioError(
                f"field.sources[{n}].width = {src.width:g}: must be at least "
                f"{MIN_SOURCE_WIDTH:g} x domain.spacing ({MIN_SOURCE_WIDTH * grid.spacing:g}); a "
                "narrower plume falls between the nodes")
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
    if sc.robots.failure_step > 0 and sc.robots.count <= MIN_ACTIVE_ROBOTS:
        raise ScenarioError(
            f"robots.failure_step = {sc.robots.failure_step}: needs robots.count > "
            f"{MIN_ACTIVE_ROBOTS} (a robot fails only while more than {MIN_ACTIVE_ROBOTS} are "
            f"active; robots.count = {sc.robots.count})")
    if sc.field.initial == "sources" and not sc.field.sources and not sc.replays_truth:
        raise ScenarioError("field.sources: initial = 'sources' needs at least one source")


def _check_sources_and_truth(sc: Scenario) -> None:
    """Start before stop; a replayed truth has no sources or initial field of its own."""
    for n, src in enumerate(sc.field.sources):
        if 0.0 < src.stop <= src.start:
            raise ScenarioError(f"field.sources[{n}].stop = {src.stop:g}: must be after its "
                                f"start ({src.start:g}), or 0 for never")
    if not sc.replays_truth:
        return
    if sc.field.sources:
        raise ScenarioError(f"field.sources: the truth is replayed from field.truth = "
                            f"{sc.field.truth!r}; a replayed truth has no [[field.sources]]")
    if sc.field.initial != "sources":
        raise ScenarioError(f"field.initial = {sc.field.initial!r}: the truth is replayed from "
                            f"field.truth = {sc.field.truth!r}, which has its own initial field")


def _resolve_field_files(sc: Scenario) -> Scenario:
    """θ and v given as files or a table: kept aside, their nominal values for the mappers.

    The nominal θ of a θ(x, y) file is its mean; the nominal wind of a v(x, y) file its mean,
    of a table v(t) its value at t = 0. The mappers take these (unless they identify θ / v).
    """
    f = sc.field
    changes: dict[str, Any] = {}
    if isinstance(f.diffusion, str):
        changes.update(diffusion_file=f.diffusion, diffusion=0.0)
    if isinstance(f.advection, str):
        changes.update(advection_file=f.advection, advection=(0.0, 0.0))
    elif f.advection and isinstance(f.advection[0], tuple):
        changes.update(advection_table=f.advection, advection=(0.0, 0.0))
    if not changes:
        return sc
    sc = dataclasses.replace(sc, field=dataclasses.replace(f, **changes))
    nominal: dict[str, Any] = {}
    if sc.field.diffusion_file:
        nominal["diffusion"] = float(np.mean(sc.diffusion_field()))
    wind = sc.wind()
    if isinstance(wind, WindTable):
        nominal["advection"] = wind.at(0.0)
    elif sc.field.advection_file:
        w = np.asarray(wind)
        nominal["advection"] = (float(w[0].mean()), float(w[1].mean()))
    return dataclasses.replace(sc, field=dataclasses.replace(sc.field, **nominal))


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
    needed = r.burst_dropout / (1.0 - r.burst_dropout)
    if r.burst_dropout > 0.0 and needed > r.burst_length * (1.0 + _ROUNDING):
        raise ScenarioError(
            f"robots.burst_dropout = {r.burst_dropout:g}: a fraction that high needs "
            f"robots.burst_length >= {needed:.6g} (got {r.burst_length:.6g})")


def _check_scales(sc: Scenario) -> None:
    """Method lengths that set the size of a working grid or kernel, against the domain's."""
    from fieldseek.planning.search_cover import CELLS_PER_RADIUS, cover_shape

    nx, ny = sc.domain.size
    info = getattr(sc.planner.planner, "informative", None)
    detection = getattr(info, "detection", None)
    if isinstance(detection, float):
        (mx, my), _ = cover_shape(sc.grid.extent, detection)
        if mx * my > nx * ny:
            raise ScenarioError(
                f"planner.{sc.planner.strategy}.detection = {detection:g}: its detection cover "
                f"({mx} x {my} cells of R / {CELLS_PER_RADIUS:g}) would be finer than the "
                f"domain's grid; give at least {CELLS_PER_RADIUS * sc.grid.spacing:g}")
    length = getattr(sc.estimation.mapper, "prior_length", None)
    extent = max(sc.grid.extent)
    if isinstance(length, float) and length > extent:
        raise ScenarioError(
            f"estimation.{sc.estimation.method}.prior_length = {length:g}: longer than the "
            f"domain ({extent:g}); a prior correlated over more than Ω is constant over it")


#: Built-in mappers that carry θ as log θ (their model and priors), so need θ > 0.
LOG_DIFFUSION_MAPPERS = frozenset({"plume", "enkf"})


def _check_identification(sc: Scenario) -> None:
    """What the mapper is asked to learn it can learn, and its priors have a stable step."""
    est = sc.estimation
    if sc.field.diffusion == 0.0 and est.method in LOG_DIFFUSION_MAPPERS:
        raise ScenarioError(f"field.diffusion = 0: the {est.method!r} mapper models θ through "
                            "log θ and needs field.diffusion > 0 (e.g. 1e-6 for a plume that "
                            "barely spreads), or estimation.method = 'paper'")
    if not est.identify:
        return
    learns = getattr(est.mapper, "identifies", tuple(est.identify))
    missing = [p for p in est.identify if p not in learns]
    if missing:
        raise ScenarioError(f"estimation.identify = {list(est.identify)}: the {est.method!r} "
                            f"mapper cannot learn {', '.join(missing)} (it propagates with the "
                            "scenario's θ and v); choose estimation.method = 'plume' or 'enkf'")
    f = sc.field
    theta = est.prior_diffusion if "diffusion" in est.identify else f.diffusion
    wind = est.prior_advection if "advection" in est.identify else f.advection
    try:  # the map starts from the priors: they need a stable step too
        make_stepper(sc.grid, theta, wind, f.dt, sc.domain.boundary, f.scheme)
    except ValueError as err:
        keys = " and ".join(f"estimation.prior_{p}" for p in est.identify)
        raise ScenarioError(f"{keys}: {err}") from None


def apply_overrides(tree: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a key tree with dotted keys replaced (``{"robots.count": 6}``).

    Parameters
    ----------
    tree : mapping
        A scenario's key tree.
    overrides : mapping
        Dotted key → value, applied in order; ``planner.informative.detection`` reaches into
        the method's table. A table given for a table is merged into it (``robots =
        {count = 5}`` keeps the rest of ``[robots]``).

    Returns
    -------
    dict
        The new tree (``tree`` is not modified).

    Raises
    ------
    ScenarioError
        When a dotted key runs through a value that is not a table.
    """
    out = copy.deepcopy(dict(tree))
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = out
        for n, part in enumerate(parts[:-1]):
            if not isinstance(node.get(part, {}), dict):
                where = ".".join(parts[:n + 1])
                raise ScenarioError(f"{dotted}: {where} is not a table")
            node = node.setdefault(part, {})
        _merge(node, parts[-1], value)
    return out


def _merge(node: dict[str, Any], key: str, value: Any) -> None:
    """Set ``node[key]``; a table given for a table is merged into it key by key.

    ``robots = {count = 5}`` changes ``robots.count`` and keeps the other keys of
    ``[robots]``, as a base chain merges tables.
    """
    old = node.get(key)
    if isinstance(value, Mapping) and isinstance(old, dict):
        for sub, item in value.items():
            _merge(old, sub, item)
    else:
        node[key] = copy.deepcopy(value)


def checked_run_value(key: str, value: Any) -> Any:
    """A ``[run]`` value given outside the file (``--seed``, ``run_episode(seed=...)``), checked.

    Parameters
    ----------
    key : str
        ``"seed"``, ``"steps"`` or ``"record_every"``.
    value : object
        The value given.

    Returns
    -------
    object
        The value as ``run.<key>`` would hold it.

    Raises
    ------
    ScenarioError
        Naming ``run.<key>`` when its check refuses the value.
    """
    return checked(RunConfig, key, value, "run")


#: (mapper, walls) whose σ is known not to be calibrated, so that an expected error read from
#: it is not one to stop on: ``plume`` on zero-flux and open walls expects 0.2 where the
#: actual normalised error is 0.82 (2σ coverage 4.5 %; issue 25). Remove a pair once its σ is
#: calibrated there.
UNCALIBRATED_SIGMA = frozenset({("plume", "neumann"), ("plume", "outflow")})


def check_confidence(confidence: float, mapper: object, method: str,
                     boundary: str = "dirichlet") -> None:
    """``planner.confidence`` needs a mapper whose map carries a calibrated σ.

    Parameters
    ----------
    confidence : float
        ``planner.confidence`` (0: off).
    mapper : Mapper
        The episode's mapper.
    method : str
        Its name, for the message.
    boundary : str, optional
        ``domain.boundary``.

    Raises
    ------
    ScenarioError
        Naming ``planner.confidence`` when the mapper has no σ, or its σ is known to be
        uncalibrated on these walls (:data:`UNCALIBRATED_SIGMA`).
    """
    from fieldseek.estimation.mapper import has_std

    if confidence > 0.0 and not has_std(mapper):
        raise ScenarioError(f"planner.confidence = {confidence:g}: needs a mapper with a σ to "
                            f"expect its error; the {method!r} mapper has none (choose "
                            "estimation.method = 'plume' or 'enkf', or planner.confidence = 0)")
    if confidence > 0.0 and (method, boundary) in UNCALIBRATED_SIGMA:
        raise ScenarioError(f"planner.confidence = {confidence:g}: the {method!r} mapper's σ is "
                            f"not calibrated with domain.boundary = {boundary!r} (its expected "
                            "error is far below the actual one); use 'dirichlet' walls or "
                            "planner.confidence = 0")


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
        The validated scenario, its planner and mapper built.

    Raises
    ------
    ScenarioError
        On the first bad key or value, naming it.
    """
    tree = dict(tree)
    unknown = set(tree) - set(SECTIONS) - {"name"}
    if unknown:
        key = sorted(unknown)[0]
        raise ScenarioError(f"{key}: unknown key (known: {', '.join(['name', *SECTIONS])})")
    name = tree.get("name", "unnamed")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name = {name!r}: must be a non-empty string")
    sections = {section: _section(section, tree.get(section, {})) for section in SECTIONS}
    sc = Scenario(name=name, raw=copy.deepcopy(tree), base_dir=base_dir, **sections)
    _check_size(sc)
    _check_sources_and_truth(sc)
    sc = _resolve_field_files(sc)
    _check_geometry(sc)
    _check_sensors(sc)
    _check_scales(sc)
    sc.truth_stepper()  # raises ScenarioError when no stable step exists
    _check_identification(sc)
    check_confidence(sc.planner.confidence, sc.estimation.mapper, sc.estimation.method,
                     sc.domain.boundary)
    if sc.field.initial != "sources":
        sc.initial_field()  # raises ScenarioError naming field.initial when the array is bad
    return sc
