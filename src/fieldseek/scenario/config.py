"""The typed configuration: one frozen dataclass per section, each field an option.

Every key of ``[domain]``, ``[field]``, ``[[field.sources]]``, ``[robots]`` and ``[run]``, and
the keys ``[planner]`` and ``[estimation]`` share across methods, is a field here with its
default, its check and a one-line doc (:func:`fieldseek.options.option`); the options of one
method are the fields of that method's class (``[planner.informative]``,
``[estimation.plume]``, …, see :mod:`fieldseek.options`). Nothing else declares a key.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

from fieldseek.checks import Check, choice, fraction, integer, pair, real, subset, text
from fieldseek.field.grid import Grid
from fieldseek.options import internal, option, shared
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.seeking import SeekParams

__all__ = ["MAX_AXIS_NODES", "MAX_MAGNITUDE", "MAX_NODES", "MAX_NOISE_STD", "MAX_ROBOTS",
           "MAX_SEED", "MAX_SPACING", "MAX_TIME", "MAX_WIND_ROWS", "MIN_ACTIVE_ROBOTS",
           "DomainConfig", "EstimationConfig",
           "FieldConfig", "PlannerConfig", "RobotsConfig", "RunConfig", "SourceConfig"]

#: The filter needs this many robots reporting: ``robots.failure_step`` stops one robot only
#: while more than this many are active, so it needs ``robots.count`` above it.
MIN_ACTIVE_ROBOTS = 3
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
#: Largest spike of a faulty reading, × noise_std (a million noise σ is far beyond any
#: sensor's fault and keeps the spikes within the magnitudes of the field).
MAX_OUTLIER_SCALE = 1e6
#: Largest node spacing (its square and the grid's extent must stay finite).
MAX_SPACING = 1e6
#: Largest team (its cost per step is in Python).
MAX_ROBOTS = 10_000
#: Largest time a key may name (a source's start and stop, a wind table's rows).
MAX_TIME = 1e12
#: Most rows of a wind table ``field.advection = [[t, vx, vy], ...]``.
MAX_WIND_ROWS = 10_000
#: Largest θ (a larger one needs more substeps than the stepper allows on any grid of use).
MAX_DIFFUSION = 1e12
#: Largest wind component, length per unit time.
MAX_WIND = 1e12
#: Suffixes of the files a field key may name.
FIELD_FILE_SUFFIXES = (".npy", ".nc")


def _file_name(v: object, suffixes: tuple[str, ...]) -> str | None:
    """``v`` when it is a file name with one of ``suffixes``, else None."""
    if isinstance(v, str) and v.lower().endswith(suffixes) and len(v) > max(map(len, suffixes)):
        return v
    return None


def number_or_file(lo: float, hi: float) -> Check:
    """A number in [lo, hi], or the name of a .npy / .nc file of a field of such numbers."""
    number, _ = real(lo, hi=hi)

    def check(v: object) -> float | str:
        name = _file_name(v, FIELD_FILE_SUFFIXES)
        return name if name is not None else number(v)
    return check, f"must be a number >= {lo:g} and <= {hi:g}, or a .npy / .nc file name"


def wind_value(hi: float) -> Check:
    """A pair [vx, vy], a .npy / .nc file of v(x, y), or rows [[t, vx, vy], ...] of v(t)."""
    component, _ = real(-hi, hi=hi)
    time, _ = real(0.0, hi=MAX_TIME)

    def check(v: object) -> tuple[float, float] | tuple[tuple[float, ...], ...] | str:
        name = _file_name(v, FIELD_FILE_SUFFIXES)
        if name is not None:
            return name
        if hasattr(v, "tolist"):
            v = v.tolist()
        if not isinstance(v, list | tuple):
            raise ValueError
        if len(v) == 2 and not any(isinstance(x, list | tuple) for x in v):
            return (component(v[0]), component(v[1]))
        if not 1 <= len(v) <= MAX_WIND_ROWS or any(
                not isinstance(r, list | tuple) or len(r) != 3 for r in v):
            raise ValueError
        rows = tuple((time(r[0]), component(r[1]), component(r[2])) for r in v)
        if any(b[0] <= a[0] for a, b in zip(rows, rows[1:], strict=False)):
            raise ValueError
        return rows
    return check, (f"must be a pair [vx, vy] (each in [-{hi:g}, {hi:g}]), a .npy / .nc file "
                   f"of v(x, y), or up to {MAX_WIND_ROWS} rows [t, vx, vy] with t rising "
                   f"in [0, {MAX_TIME:g}]")


def truth_file() -> Check:
    """'none', or the name of a netCDF file of concentration(time, y, x)."""
    def check(v: object) -> str:
        if v == "none":
            return "none"
        name = _file_name(v, (".nc",))
        if name is None:
            raise ValueError
        return name
    return check, "must be 'none' or a .nc file name"


@dataclasses.dataclass(frozen=True)
class SourceConfig:
    """One source (``[[field.sources]]``): an initial Gaussian plume and an optional release."""

    position: tuple[float, float] = option((0.0, 0.0), pair(real()), "centre [x, y], length")
    amplitude: float = option(10.0, real(0.0, hi=MAX_MAGNITUDE),
                              "peak of the initial Gaussian, concentration")
    width: float = option(8.0, real(0.0, strict=True), "its standard deviation, length")
    emission: float = option(0.0, real(0.0, hi=MAX_MAGNITUDE),
                             "continuous release, mass per unit time (0: the plume only)")
    start: float = option(0.0, real(0.0, hi=MAX_TIME),
                          "time it appears: its plume is added then and its release starts")
    stop: float = option(0.0, real(0.0, hi=MAX_TIME),
                         "time its release stops (0: never), after start")


@dataclasses.dataclass(frozen=True)
class DomainConfig:
    """The node grid and its boundary condition (``[domain]``)."""

    size: tuple[int, int] = option((100, 100), pair(integer(3, MAX_AXIS_NODES)),
                                   "nodes [nx, ny]")
    spacing: float = option(1.0, real(0.0, strict=True, hi=MAX_SPACING),
                            "node spacing Δr, length")
    boundary: str = option("dirichlet", choice("dirichlet", "neumann", "outflow"),
                           "walls: z = 0 (the paper's (3)), zero flux, or open downwind")

    @functools.cached_property
    def grid(self) -> Grid:
        """The :class:`~fieldseek.field.grid.Grid` of this domain (built once)."""
        return Grid(self.size[0], self.size[1], self.spacing)


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """The PDE's coefficients, its time step, the initial field and the sources (``[field]``)."""

    diffusion: float = option(0.1, number_or_file(0.0, MAX_DIFFUSION),
                              "θ, length² per unit time; or a file of θ(x, y) (the mappers "
                              "take its mean)")
    advection: tuple[float, float] = option((0.0, 0.0), wind_value(MAX_WIND),
                                            "wind v [vx, vy], length per unit time; a file of "
                                            "v(x, y) (mappers: its mean); or rows [t, vx, vy] "
                                            "of v(t), linear between (mappers: v(0))")
    dt: float = option(1.0, real(0.0, strict=True), "sampling interval t_s of (10), time")
    scheme: str = option("auto", choice("auto", "upwind", "central", "lax-wendroff"),
                         "advection scheme of the stepper")
    initial: str = option("sources", text(),
                          "'sources', or a .npy / .nc file of shape (nx, ny)")
    truth: str = option("none", truth_file(),
                        "'none', or a CF netCDF concentration(time, y, x) replayed as the "
                        "truth")
    sources: tuple[SourceConfig, ...] = internal(())
    diffusion_file: str = internal("")
    advection_file: str = internal("")
    advection_table: tuple[tuple[float, float, float], ...] = internal(())


@dataclasses.dataclass(frozen=True)
class RobotsConfig:
    """The team: count, start, formation, speed, sensing and faults (``[robots]``).

    ``speed`` is the formation centre's v_c; each robot may go ``max_speed_ratio`` times
    faster, so that the shape can be corrected while the centre moves. Sensors as they are in
    the field (:mod:`fieldseek.robots.sensors`): a camera reads every node within
    ``camera_half_width`` of a robot; outliers, a stuck sensor and bursts of missing
    readings are the fault models.
    """

    count: int = option(4, integer(3, MAX_ROBOTS), "robots N")
    start: tuple[float, float] = option((10.0, 10.0), pair(real()),
                                        "initial formation centre [x, y], length")
    formation_radius: float = option(3.0, real(0.0, strict=True),
                                     "robots' distance from the centre, length")
    speed: float = option(1.0, real(0.0, strict=True), "v_c of (5), length per unit time")
    noise_std: float = option(0.05, real(0.0, hi=MAX_NOISE_STD),
                              "std of the readings' noise n_i of (4), concentration")
    sensing: str = option("point", choice("point", "footprint", "camera"),
                          "a point, a square footprint's mean, or a camera patch")
    footprint_half_width: float = option(0.0, real(0.0), "half side of a footprint, length")
    formation_gain: float = option(0.5, real(0.0, strict=True),
                                   "formation controller's gain, per unit time")
    max_speed_ratio: float = option(2.0, real(1.0, strict=True),
                                    "a robot's top speed over v_c")
    dropout: float = option(0.0, fraction(below_one=True),
                            "probability that a reading is missing")
    failure_step: int = option(0, integer(0), "step at which the last robot fails (0: never)")
    camera_half_width: float = option(0.0, real(0.0),
                                      "a camera reads the nodes within this, length")
    outlier_rate: float = option(0.0, fraction(), "probability of a spike per reading")
    outlier_scale: float = option(50.0, real(0.0, hi=MAX_OUTLIER_SCALE),
                                  "spike size, × noise_std")
    stuck_step: int = option(0, integer(0),
                             "step from which the first robot's reading freezes (0: never)")
    burst_dropout: float = option(0.0, fraction(below_one=True),
                                  "fraction of steps with every reading missing")
    burst_length: float = option(10.0, real(1.0), "mean length of those bursts, steps")


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """The strategy and the options every seeking strategy shares (``[planner]``).

    A strategy's own options are the fields of its class, read from ``[planner.<strategy>]``;
    ``planner`` is that object, built once when the scenario is read.
    """

    strategy: str = option("proposed", text(), "the strategy, a registered name")
    source_limit: int = option(0, integer(0), "end the episode after this many sources "
                                              "are declared (0: never)")
    confidence: float = option(0.0, real(0.0), "end the episode once the map's expected "
                                               "normalised e_M is below this (0: never)")
    seek: SeekParams = shared(SeekParams)
    destination: DestinationParams = shared(DestinationParams)
    planner: Any = internal()
    tables: tuple[tuple[str, Any], ...] = internal(())


#: What the mapper may learn from the readings.
IDENTIFIABLE = ("diffusion", "advection")


@dataclasses.dataclass(frozen=True)
class EstimationConfig:
    """The mapper and what it learns (``[estimation]``).

    ``identify`` lists the field parameters learned from the readings, starting from the
    priors; the others are taken from ``[field]``, as the paper does. A method's own options
    are the fields of its class, read from ``[estimation.<method>]``; ``mapper`` is that
    object, built once when the scenario is read.
    """

    method: str = option("plume", text(), "the reconstruction method, a registered name")
    identify: tuple[str, ...] = option((), subset(*IDENTIFIABLE),
                                       "parameters learned from the readings")
    prior_diffusion: float = option(0.05, real(0.0, strict=True),
                                    "θ a learning mapper starts from, length² per unit time")
    prior_advection: tuple[float, float] = option((0.0, 0.0), pair(real()),
                                                  "v it starts from, length per unit time")
    mapper: Any = internal()
    tables: tuple[tuple[str, Any], ...] = internal(())


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Step budget, seed and recording interval (``[run]``)."""

    steps: int = option(300, integer(1), "step budget K")
    seed: int = option(0, integer(0, MAX_SEED), "seed of the episode's randomness")
    record_every: int = option(10, integer(1), "snapshot interval, steps")
    precision: str = option("float32", choice("float32", "float64"),
                            "floating type of the snapshot stacks (the final fields and "
                            "the per-step columns are float64)")
    expected_error_every: int = option(
        0, integer(0), "also record the mapper's expected error every this many steps "
        "(0: at snapshots and the last step only; planner.confidence: every step)")
