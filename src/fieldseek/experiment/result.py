"""EpisodeResult: every array an episode records, its summary, and netCDF I/O.

The netCDF layout follows CF-1.8 and what xarray expects (:mod:`fieldseek.experiment.netcdf`):
dimensions ``step`` (K+1, coordinate ``step``, with the auxiliary ``step_time`` in s),
``robot`` (N), ``xy`` (2, labelled ``"x"``, ``"y"``: ``ds.center.sel(xy="x")``), ``time``
(the T snapshots: a CF time coordinate in s), ``x`` and ``y`` (the grid's nodes, m),
``destination`` (M), ``source`` (S), ``source_estimate``, ``true_source`` (Q) and ``reading``
(every reading, :mod:`fieldseek.experiment.readings`). Every field is on ``(time, y, x)``, so
``ds.truth_snapshots.sel(time=150.0).plot()`` draws x across; in memory the stacks stay
``[t, i, j]`` = ``(t, x, y)`` (DESIGN.md §3) and are transposed at the file boundary only.
The mode is a byte flag with CF ``flag_values`` and ``flag_meanings``; global attributes name
the scenario, strategy, seed and version, and carry the scenario's key tree as JSON.
:meth:`EpisodeResult.load` refuses, in one line, a file that is not a result of this layout
(an older one, or a ``field.nc`` of ``fieldseek simulate``), naming the file and what it lacks.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fieldseek._version import __version__
from fieldseek.errors import DataFileError
from fieldseek.experiment.metrics import (
    ERROR_TARGETS,
    SourceMatch,
    calibration,
    classify_sources,
    path_length,
    steps_to_error,
)
from fieldseek.experiment.readings import READING_VARIABLES, ReadingLog
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.scenario.config import MAX_SEED

if TYPE_CHECKING:  # xarray (and pandas) load with the first write or read, not the episode
    import xarray as xr

#: Units in files: a domain unit is written as a metre and a time unit as a second (CF needs
#: a unit; fieldseek's own are unnamed); concentration is in the scenario's own units ("1").
_LENGTH, _TIME, _SPEED, _PER_LENGTH, _AREA_RATE = "m", "s", "m s-1", "m-1", "m2 s-1"
#: The dimensions of a snapshot stack in a file (in memory: (time, x, y)).
FIELD_DIMS = ("time", "y", "x")
#: (name, dims in the file, units, long name) of every array variable.
_VARIABLES: tuple[tuple[str, tuple[str, ...], str, str], ...] = (
    ("mapping_error", ("step",), "1", "mapping error e_M of eq. (11)"),
    ("normalized_error", ("step",), "1", "mapping error over sum of |z|"),
    ("rmse", ("step",), "1", "root-mean-square reconstruction error"),
    ("center", ("step", "xy"), _LENGTH, "formation centre r_c"),
    ("robots", ("step", "robot", "xy"), _LENGTH, "robot positions"),
    ("value_estimate", ("step",), "1", "filter estimate of z at r_c"),
    ("value_true", ("step",), "1", "true z at r_c"),
    ("value_std", ("step",), "1", "filter standard deviation of z at r_c"),
    ("gradient_std", ("step", "xy"), _PER_LENGTH, "filter standard deviation of grad z at r_c"),
    ("gradient_estimate", ("step", "xy"), _PER_LENGTH, "filter estimate of grad z at r_c"),
    ("gradient_true", ("step", "xy"), _PER_LENGTH, "true grad z at r_c"),
    ("coverage", ("step",), "1", "visited fraction of the domain"),
    ("destinations", ("destination", "xy"), _LENGTH, "chosen destinations"),
    ("destination_steps", ("destination",), "1", "step each destination was chosen"),
    ("sources_found", ("source", "xy"), _LENGTH, "declared source positions"),
    ("source_steps", ("source",), "1", "step each source was declared"),
    ("source_values", ("source",), "1", "estimated concentration at declaration"),
    ("true_sources", ("true_source", "xy"), _LENGTH, "true plume centres at step 0"),
    ("true_source_velocity", ("true_source", "xy"), _SPEED,
     "velocity of each true plume centre"),
    ("snapshot_steps", ("time",), "1", "step of each snapshot"),
    ("truth_snapshots", FIELD_DIMS, "1", "true field"),
    ("estimate_snapshots", FIELD_DIMS, "1", "reconstructed field"),
    ("std_snapshots", FIELD_DIMS, "1",
     "standard deviation of the reconstruction (absent: the method has none)"),
    ("final_truth", FIELD_DIMS[1:], "1", "true field at the last step (float64)"),
    ("final_estimate", FIELD_DIMS[1:], "1", "reconstructed field at the last step (float64)"),
    ("final_std", FIELD_DIMS[1:], "1",
     "standard deviation of the reconstruction at the last step (float64)"),
    ("diffusion_estimate", ("step",), _AREA_RATE, "diffusion coefficient theta used by the mapper"),
    ("advection_estimate", ("step", "xy"), _SPEED, "wind velocity v used by the mapper"),
    ("source_estimates", ("source_estimate", "xy"), _LENGTH, "the mapper's sources at the end"),
    ("expected_error", ("step",), "1",
     "the mapper's own expected normalised mapping error, sqrt(2/pi) sum(std) / sum(|map|)"),
    ("rejected_readings", ("step",), "1", "readings rejected by the filter's innovation gate"),
    ("excluded_robots", ("robot",), "1",
     "step each robot's sensor was excluded as frozen (-1: never)"),
)
#: Variables a result may go without: a mapper without σ stores no σ stack.
_OPTIONAL = frozenset({"std_snapshots", "final_truth", "final_estimate", "final_std"})
#: Labels of the ``xy`` dimension (``ds.center.sel(xy="x")``).
XY_LABELS = ("x", "y")
_MODES_ATTR = "mode_names"
#: A declaration within this many view-scope widths of a true source found it.
SOURCE_FOUND_SCOPE_WIDTHS = 1.0


@dataclass
class EpisodeResult:
    """Everything one episode recorded (DESIGN.md §4); arrays are indexed by step 0..K.

    Attributes
    ----------
    scenario, strategy : str
        Scenario name and strategy name.
    seed : int
        The seed of the episode's generator.
    dt : float
        Step length, time units.
    grid : Grid
        The node grid.
    mapping_error, normalized_error, rmse : ndarray, shape (K+1,)
        e_M(k) of (11), e_M / Σ|z|, and the RMSE.
    center : ndarray, shape (K+1, 2)
        Formation centre r_c, domain units.
    robots : ndarray, shape (K+1, N, 2)
        Robot positions, domain units.
    mode : ndarray of str, shape (K+1,)
        "seek" | "explore" | the baseline's name, per step.
    value_estimate, value_true : ndarray, shape (K+1,)
        z at r_c: filter estimate and truth.
    gradient_estimate, gradient_true : ndarray, shape (K+1, 2)
        ∇z at r_c: filter estimate and truth.
    value_std : ndarray, shape (K+1,); gradient_std : ndarray, shape (K+1, 2)
        The filter's standard deviations of the value and of each gradient component.
    coverage : ndarray, shape (K+1,)
        Visited fraction of Ω.
    destinations : ndarray, shape (M, 2); destination_steps : ndarray, shape (M,)
        Chosen destinations and when.
    sources_found : ndarray, shape (S, 2); source_steps, source_values : ndarray, shape (S,)
        Declared sources, when, and the estimated concentration there.
    true_sources : ndarray, shape (Q, 2)
        True plume centres at step 0, domain units.
    true_source_velocity : ndarray, shape (Q, 2)
        Their velocities: the wind for an initial plume, zero for an emitting source.
    snapshot_steps : ndarray, shape (T,)
        Steps of the snapshots.
    truth_snapshots, estimate_snapshots : ndarray, shape (T, nx, ny)
        Truth and reconstruction every ``record_every`` steps and at the last step, in the
        floating type of ``run.precision`` (float32 by default).
    wall_seconds : float
        Wall time of the loop, seconds.
    scenario_tree : dict
        The scenario's key tree, for provenance.
    estimation_method : str
        The mapper's name (``estimation.method``).
    std_snapshots : ndarray, shape (T, nx, ny), or None
        The mapper's per-node standard deviation at the snapshots (``run.precision``); None
        for a mapper without σ.
    final_truth, final_estimate, final_std : ndarray, shape (nx, ny), optional
        The fields of the last step in float64 (``final_std`` None without σ); None in a
        result built without them, whose final fields are then its last snapshot's.
    diffusion_estimate : ndarray, shape (K+1,); advection_estimate : ndarray, shape (K+1, 2)
        The θ and v the mapper used at each step (estimated, or the scenario's).
    source_estimates : ndarray, shape (S, 2)
        The mapper's sources at the last step: an emitter where it emits, an initial plume
        where its centre is then.
    speed_clamps : int
        Steps on which the planner asked for more than v_c and was clamped to it.
    end_reason : str
        ``"budget"``, or why the episode ended before its step budget.
    expected_error : ndarray, shape (K+1,)
        The mapper's own estimate of its normalised e_M, √(2/π) Σσ / Σ|ẑ| (NaN without σ).
    confidence_step : int
        Step at which ``planner.confidence`` ended the episode (-1: it did not).
    rejected_readings : ndarray of int64, shape (K+1,)
        Readings the cooperative filter's innovation gate rejected at each step.
    excluded_robots : ndarray of int64, shape (N,)
        Step at which each robot's sensor was found frozen and excluded (-1: never).
    readings : ReadingLog
        Every reading of the run: time, robot, position, value, noise std and whether it
        was used, rejected or missing (:mod:`fieldseek.experiment.readings`).
    """

    scenario: str
    strategy: str
    seed: int
    dt: float
    grid: Grid
    mapping_error: FloatArray
    normalized_error: FloatArray
    rmse: FloatArray
    center: FloatArray
    robots: FloatArray
    mode: np.ndarray
    value_estimate: FloatArray
    value_true: FloatArray
    gradient_estimate: FloatArray
    gradient_true: FloatArray
    coverage: FloatArray
    value_std: FloatArray
    gradient_std: FloatArray
    destinations: FloatArray
    destination_steps: np.ndarray
    sources_found: FloatArray
    source_steps: np.ndarray
    source_values: FloatArray
    true_sources: FloatArray
    true_source_velocity: FloatArray
    snapshot_steps: np.ndarray
    truth_snapshots: FloatArray
    estimate_snapshots: FloatArray
    wall_seconds: float
    scenario_tree: dict[str, Any]
    estimation_method: str = "paper"
    std_snapshots: FloatArray | None = None
    diffusion_estimate: FloatArray = field(default_factory=lambda: np.zeros(0))
    advection_estimate: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    source_estimates: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    speed_clamps: int = 0
    end_reason: str = "budget"
    expected_error: FloatArray = field(default_factory=lambda: np.zeros(0))
    confidence_step: int = -1
    rejected_readings: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    excluded_robots: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    readings: ReadingLog = field(default_factory=ReadingLog.empty)
    final_truth: FloatArray | None = None
    final_estimate: FloatArray | None = None
    final_std: FloatArray | None = None

    @property
    def steps(self) -> int:
        """Number of steps K the episode ran."""
        return len(self.mapping_error) - 1

    @property
    def truth_final(self) -> FloatArray:
        """True field at the last step, shape (nx, ny), float64."""
        return _final(self.final_truth, self.truth_snapshots)

    @property
    def estimate_final(self) -> FloatArray:
        """Reconstruction at the last step, shape (nx, ny), float64."""
        return _final(self.final_estimate, self.estimate_snapshots)

    @property
    def estimate_std_final(self) -> FloatArray:
        """The mapper's per-node σ at the last step, shape (nx, ny), float64; NaN without σ."""
        if self.std_snapshots is None and self.final_std is None:
            return np.full(self.grid.shape, np.nan)
        return _final(self.final_std, self.std_snapshots)

    @property
    def calibration(self) -> FloatArray:
        """Per snapshot, the fraction of signal nodes with |z − ẑ| ≤ 2σ, shape (T,).

        Signal nodes: truth or map above 1% of the truth's peak
        (:func:`~fieldseek.experiment.metrics.calibration`); NaN without σ. A calibrated σ
        puts this near 0.95 (for Gaussian errors).
        """
        if self.std_snapshots is None:
            return np.full(len(self.snapshot_steps), np.nan)
        return calibration(self.truth_snapshots, self.estimate_snapshots, self.std_snapshots)

    @property
    def calibration_all(self) -> FloatArray:
        """Per snapshot, the fraction of all nodes with |z − ẑ| ≤ 2σ, shape (T,)."""
        if self.std_snapshots is None:
            return np.full(len(self.snapshot_steps), np.nan)
        return calibration(self.truth_snapshots, self.estimate_snapshots, self.std_snapshots,
                           signal_only=False)

    def steps_to_error(self, target: float) -> int | None:
        """First step from which the normalised e_M stays at or below ``target`` (None: never).

        Parameters
        ----------
        target : float
            Normalised mapping error, e.g. 0.05.

        Returns
        -------
        int or None
            The step k, or None when the last step is above ``target``.
        """
        return steps_to_error(self.normalized_error, target)

    def true_sources_at(self, step: int | np.ndarray) -> FloatArray:
        """True plume centres at ``step`` (shape (Q, 2)), or at each of several steps."""
        t = np.asarray(step, dtype=np.float64)[..., None, None] * self.dt
        return self.true_sources + self.true_source_velocity * t

    @property
    def source_match(self) -> SourceMatch:
        """Each declared source matched to its nearest true source *when it was declared*.

        A drifting plume is its centre at the declaration step; an emitting source is the
        segment from its position downwind to where the wind has carried its release since
        step 0 (its plume's maximum lies downwind of it). A declaration within
        ``SOURCE_FOUND_SCOPE_WIDTHS`` view-scope widths (2 x formation radius) of its nearest
        true source found it; a later one of the same source is a duplicate.
        """
        from fieldseek.scenario import FieldConfig, RobotsConfig

        tree = self.scenario_tree  # the keys a file gave; the others take their defaults
        wind = _nominal_wind(tree.get("field", {}).get("advection", FieldConfig.advection))
        radius = float(tree.get("robots", {}).get("formation_radius",
                                                  RobotsConfig.formation_radius))
        where = self.true_sources_at(self.source_steps)  # (S, Q, 2)
        t = np.asarray(self.source_steps, dtype=np.float64)[:, None, None] * self.dt
        wake = where + (wind - self.true_source_velocity) * t  # = where, but for emitters
        return classify_sources(self.sources_found, where, wake,
                                SOURCE_FOUND_SCOPE_WIDTHS * 2.0 * radius)

    @property
    def source_errors(self) -> FloatArray:
        """Distance of each declared source to its nearest true source, shape (S,).

        See :attr:`source_match`: nearest, not one-to-one, so a duplicate declaration neither
        vanishes nor pushes another declaration onto a source it is far from.
        """
        return self.source_match.errors

    @property
    def path_length(self) -> float:
        """Length of the centre's path, domain units."""
        return path_length(self.center)

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary (the keys of ``summary.json``, DESIGN.md §4)."""
        wall = float(self.wall_seconds)
        match = self.source_match
        return {
            "scenario": self.scenario,
            "strategy": self.strategy,
            "seed": int(self.seed),
            "steps": self.steps,
            "final_mapping_error": float(self.mapping_error[-1]),
            "final_normalized_error": float(self.normalized_error[-1]),
            "final_rmse": float(self.rmse[-1]),
            "coverage": float(self.coverage[-1]),
            "sources_found": int(len(self.sources_found)),
            "source_positions": self.sources_found.tolist(),
            **self._source_scores(match),
            "path_length": self.path_length,
            "estimation_method": self.estimation_method,
            "diffusion_estimate": float(self.diffusion_estimate[-1]),
            "advection_estimate": [float(a) for a in self.advection_estimate[-1]],
            "source_estimates": self.source_estimates.tolist(),
            "final_std_mean": _finite_or_none(float(np.mean(self.estimate_std_final))),
            "final_calibration": _finite_or_none(float(self.calibration[-1])),
            "final_calibration_all": _finite_or_none(float(self.calibration_all[-1])),
            "speed_clamps": int(self.speed_clamps),
            "end_reason": self.end_reason,
            "confidence_step": None if self.confidence_step < 0 else int(self.confidence_step),
            "steps_to_error": {f"{x:g}": self.steps_to_error(x) for x in ERROR_TARGETS},
            "rejected_readings": int(np.sum(self.rejected_readings)),
            "excluded_robots": [int(k) for k in self.excluded_robots],
            "readings": self.readings.counts(),
            "wall_seconds": wall,
            "steps_per_second": self.steps / wall if wall > 0 else float("inf"),
        }

    @property
    def true_sources_known(self) -> bool:
        """Whether the truth has known sources (not a field replayed from ``field.truth``)."""
        return self.scenario_tree.get("field", {}).get("truth", "none") == "none"

    def _source_scores(self, match: SourceMatch) -> dict[str, Any]:
        """The summary's scores against the true sources; None ("unknown") without them."""
        if not self.true_sources_known:
            return dict.fromkeys(("source_errors", "true_sources_found",
                                  "duplicate_declarations", "false_declarations"))
        return {"source_errors": [float(e) for e in match.errors],
                "true_sources_found": match.true_sources_found,
                "duplicate_declarations": match.duplicate_declarations,
                "false_declarations": match.false_declarations}

    def to_dataset(self) -> xr.Dataset:
        """The result as an xarray dataset (see the module docstring for the layout)."""
        import xarray as xr

        from fieldseek.experiment.netcdf import field_to_file, grid_coords, time_coord

        data: dict[str, Any] = {}
        for name, dims, units, long in _VARIABLES:
            value = getattr(self, name)
            if value is None:  # a mapper without σ: no σ stack
                continue
            value = field_to_file(value) if dims[-2:] == FIELD_DIMS[-2:] else np.asarray(value)
            data[name] = xr.DataArray(value, dims=dims, attrs={"units": units,
                                                               "long_name": long})
        names = sorted(set(self.mode.tolist()))
        codes = np.array([names.index(m) for m in self.mode.tolist()], dtype=np.int8)
        data["mode"] = xr.DataArray(codes, dims="step", attrs={
            "long_name": "planner mode", "flag_values": np.arange(len(names), dtype=np.int8),
            "flag_meanings": " ".join(names)})
        data.update(self.readings.data_vars())
        coords: dict[str, Any] = dict(grid_coords(self.grid))
        steps = np.arange(self.steps + 1)
        coords["step"] = xr.DataArray(steps, dims="step",
                                      attrs={"units": "1", "long_name": "time step k"})
        coords["step_time"] = xr.DataArray(steps * self.dt, dims="step",
                                           attrs={"units": _TIME, "long_name": "time of step k"})
        coords["time"] = time_coord(np.asarray(self.snapshot_steps) * self.dt)
        coords["xy"] = xr.DataArray(list(XY_LABELS), dims="xy",
                                    attrs={"long_name": "vector component"})
        attrs = {"Conventions": "CF-1.8", "title": "fieldseek episode",
                 "scenario": self.scenario, "strategy": self.strategy, "seed": int(self.seed),
                 "estimation_method": self.estimation_method,
                 "speed_clamps": int(self.speed_clamps), "end_reason": self.end_reason,
                 "confidence_step": int(self.confidence_step),
                 "dt": float(self.dt), "spacing": float(self.grid.spacing),
                 "wall_seconds": float(self.wall_seconds), "fieldseek_version": __version__,
                 "scenario_toml_json": json.dumps(self.scenario_tree), _MODES_ATTR: names}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def save(self, path: str | Path) -> Path:
        """Write the result to netCDF atomically; return the path."""
        from fieldseek.experiment.netcdf import save_dataset

        return save_dataset(self.to_dataset(), path)

    @classmethod
    def load(cls, path: str | Path) -> EpisodeResult:
        """Read a result written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
            A ``result.nc``.

        Returns
        -------
        EpisodeResult
            Equal to the saved one (:meth:`equals`); the snapshot stacks keep their dtype.

        Raises
        ------
        DataFileError
            In one line naming the file: not a readable netCDF file, or not a result of this
            layout (the first missing variable named; a ``field.nc`` is recognised as one).
        """
        from fieldseek.experiment.netcdf import file_to_field, open_checked

        required = ["mode", *(n for n, *_ in _VARIABLES if n not in _OPTIONAL),
                    *(n for _, n, *_ in READING_VARIABLES)]
        ds = open_checked(path, required, what="an episode result",
                          dims={"truth_snapshots": FIELD_DIMS})
        _check_result_values(path, ds)
        meanings = str(ds["mode"].attrs["flag_meanings"]).split(" ")
        mode = np.array([meanings[int(c)] for c in ds["mode"].values])
        x = ds["x"].values
        grid = Grid(int(ds.sizes["x"]), int(ds.sizes["y"]), float(ds.attrs["spacing"]))
        if len(x) > 1 and not np.isclose(x[1] - x[0], grid.spacing):
            raise DataFileError(f"{path}: x coordinates do not match the stored spacing")
        arrays: dict[str, Any] = {}
        for name, dims, *_ in _VARIABLES:
            if name in ds:
                values = ds[name].values
                arrays[name] = file_to_field(values) if dims[-2:] == FIELD_DIMS[-2:] else values
        arrays.setdefault("std_snapshots", None)
        return cls(scenario=str(ds.attrs["scenario"]), strategy=str(ds.attrs["strategy"]),
                   seed=int(ds.attrs["seed"]), dt=float(ds.attrs["dt"]), grid=grid,
                   mode=mode, wall_seconds=float(ds.attrs["wall_seconds"]),
                   estimation_method=str(ds.attrs["estimation_method"]),
                   speed_clamps=int(ds.attrs["speed_clamps"]),
                   end_reason=str(ds.attrs["end_reason"]),
                   confidence_step=int(ds.attrs["confidence_step"]),
                   scenario_tree=json.loads(str(ds.attrs["scenario_toml_json"])),
                   readings=ReadingLog.from_dataset(ds), **arrays)

    def equals(self, other: EpisodeResult, *, ignore_wall_time: bool = True) -> bool:
        """True when every recorded array and attribute is identical, bit for bit."""
        for f in fields(self):
            if ignore_wall_time and f.name == "wall_seconds":
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, ReadingLog):
                if not (isinstance(b, ReadingLog) and a.equals(b)):
                    return False
            elif a is None or b is None:
                if a is not b:
                    return False
            elif isinstance(a, np.ndarray):
                nan_ok = a.dtype.kind == "f"  # NaN marks "no σ": equal to itself here
                if a.shape != b.shape or not np.array_equal(a, b, equal_nan=nan_ok):
                    return False
            elif a != b:
                return False
        return True


def _final(exact: FloatArray | None, stack: FloatArray | None) -> FloatArray:
    """A final field: the float64 one when recorded, else the stack's last, as float64."""
    if exact is not None:
        return exact
    assert stack is not None  # the callers check the σ stack; the others always exist
    return np.asarray(stack[-1], dtype=np.float64)


def _nominal_wind(value: Any) -> FloatArray:
    """The wind the source metrics take from a key tree's ``field.advection``.

    A pair as it is, a table v(t) its value at t = 0; a file of v(x, y) (not read here)
    counts as still air.
    """
    if isinstance(value, str):
        return np.zeros(2)
    a = np.asarray(value, dtype=np.float64)
    return a[0, 1:3].copy() if a.ndim == 2 else a.reshape(2)


def _check_result_values(path: str | Path, ds: Any) -> None:
    """Refuse a result whose seed or mapping errors no run could have written."""
    seed = ds.attrs["seed"]
    if (isinstance(seed, bool | np.bool_) or not isinstance(seed, int | np.integer)
            or not 0 <= int(seed) <= MAX_SEED):
        shown = seed.item() if isinstance(seed, np.generic) else seed
        raise DataFileError(f"{path}: seed = {shown!r}: not an integer in [0, 2**63 - 1]")
    errors = np.asarray(ds["mapping_error"].values, dtype=np.float64)
    if not (np.isfinite(errors).all() and (errors >= 0.0).all()):
        raise DataFileError(f"{path}: mapping_error holds NaN, infinite or negative values")


def _finite_or_none(x: float) -> float | None:
    """``x``, or None where it is NaN or infinite (JSON has no NaN)."""
    return x if np.isfinite(x) else None
