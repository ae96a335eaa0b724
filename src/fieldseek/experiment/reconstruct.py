"""Offline reconstruction: a mapper run on logged readings, without robots or a planner.

:func:`reconstruct` replays the readings of a log step by step through what the runner does
with them (DESIGN.md §1) on the scenario's domain: the sensor-health test, the cooperative
Kalman filter (update, its innovation gate, and its prediction across the team's move) and
the mapper's ``update`` and ``forecast``, with the scenario's θ and v, or learning them where
``estimation.identify`` asks. It keeps a frame of the map (and its σ) every
``run.record_every`` steps and at the last, and scores them where the input holds the truth.

Steps. A reading at time t belongs to step ``k = round(t / dt)``; the last step is the last
reading's. A robot's position at step k is, when the input is a ``result.nc``, the recorded
one; in a table it is the mean of the robot's reading positions at that step (exact for point
and footprint sensing), and a robot with no reading at a step is taken to have reported
nothing then (it is not part of the team's centre). Fed a run's own readings with the run's
mapper, the replay reproduces the run's map (to 1e-9, tested for ``paper`` and ``plume``):
the mapper receives exactly the per-step readings the run gave it, rejected and missing ones
as NaN. A camera's readings are laid out in their logged order within each robot's slots, so
the per-slot frozen-sensor test of a camera replay is an approximation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from fieldseek._version import __version__
from fieldseek.errors import DataFileError
from fieldseek.estimation.mapper import Mapper, MappingContext, Readings, has_std, needs_truth
from fieldseek.experiment.assimilate import (
    MIN_FILTER_NOISE_STD,
    TeamFilter,
    reading_status,
    team_centre,
)
from fieldseek.experiment.limits import reading_slots
from fieldseek.experiment.metrics import error_sums_kernel
from fieldseek.experiment.netcdf import field_to_file, grid_coords, save_dataset, time_coord
from fieldseek.experiment.reading_files import LoggedReadings, read_readings
from fieldseek.experiment.readings import READING_MISSING, ReadingLog
from fieldseek.experiment.result import EpisodeResult
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.scenario import Scenario, load_scenario
from fieldseek.scenario.schema import scenario_from_dict
from fieldseek.truth import snapshot_steps

__all__ = ["Reconstruction", "logged_readings", "reconstruct",
           "reconstruct_logged", "reconstruction_scenario", "replay"]


@dataclass(frozen=True)
class Reconstruction:
    """A map made offline from logged readings, frame by frame.

    Attributes
    ----------
    scenario, method : str
        The scenario's name and the mapper's.
    grid : Grid
        The domain's nodes.
    dt : float
        Step length, time units.
    steps : ndarray of int64, shape (T,)
        Step of each frame.
    estimate : ndarray, shape (T, nx, ny)
        The map at each frame, concentration units.
    std : ndarray, shape (T, nx, ny), or None
        Its σ (None: the method has none).
    truth : ndarray, shape (T, nx, ny), or None
        The true field at the frames, where the input held it (a ``result.nc``).
    diffusion_estimate : ndarray, shape (K+1,); advection_estimate : ndarray, shape (K+1, 2)
        The θ and v the mapper used at each step.
    source_estimates : ndarray, shape (S, 2)
        The mapper's sources at the last step, domain units.
    readings : ReadingLog
        The readings as replayed, with the status the replay gave them.
    source : str
        Where the readings came from.
    """

    scenario: str
    method: str
    grid: Grid
    dt: float
    steps: np.ndarray
    estimate: FloatArray
    std: FloatArray | None
    truth: FloatArray | None
    diffusion_estimate: FloatArray
    advection_estimate: FloatArray
    source_estimates: FloatArray
    readings: ReadingLog
    source: str = ""

    @property
    def times(self) -> FloatArray:
        """Time of each frame, shape (T,), time units."""
        return self.steps.astype(np.float64) * self.dt

    @property
    def estimate_final(self) -> FloatArray:
        """The map at the last step, shape (nx, ny)."""
        return self.estimate[-1]

    @property
    def mapping_error(self) -> FloatArray | None:
        """e_M = Σ|z − ẑ| at each frame, shape (T,) (None without a truth)."""
        if self.truth is None:
            return None
        return np.array([error_sums_kernel(np.asarray(z, np.float64), e)[0]
                         for z, e in zip(self.truth, self.estimate, strict=True)])

    @property
    def normalized_error(self) -> FloatArray | None:
        """e_M / Σ|z| at each frame, shape (T,) (None without a truth)."""
        e = self.mapping_error
        if e is None or self.truth is None:
            return None
        mass = np.abs(self.truth).sum(axis=(1, 2))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(mass > 0, e / mass, np.nan)

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary (``summary.json`` of ``fieldseek reconstruct``)."""
        e, ne = self.mapping_error, self.normalized_error
        return {
            "source": self.source, "scenario": self.scenario, "estimation_method": self.method,
            "steps": int(self.steps[-1]), "frames": int(len(self.steps)),
            "readings": self.readings.counts(),
            "final_mapping_error": None if e is None else float(e[-1]),
            "final_normalized_error": None if ne is None else float(ne[-1]),
            "mapping_error": None if e is None else e.tolist(),
            "normalized_error": None if ne is None else ne.tolist(),
            "diffusion_estimate": float(self.diffusion_estimate[-1]),
            "advection_estimate": [float(a) for a in self.advection_estimate[-1]],
            "source_estimates": self.source_estimates.tolist(),
            "final_std_mean": None if self.std is None else float(np.mean(self.std[-1])),
        }

    def to_dataset(self) -> xr.Dataset:
        """``estimate`` and ``std`` on ``(time, y, x)`` (CF; ``truth`` too where known)."""
        coords: dict[str, Any] = dict(grid_coords(self.grid))
        coords["time"] = time_coord(self.times)
        stacks = {"estimate": (self.estimate, "reconstructed field"),
                  "std": (self.std, "standard deviation of the reconstruction"),
                  "truth": (self.truth, "true field")}
        data = {name: xr.DataArray(field_to_file(v), dims=("time", "y", "x"),
                                   attrs={"units": "1", "long_name": long})
                for name, (v, long) in stacks.items() if v is not None}
        data["step"] = xr.DataArray(self.steps, dims="time",
                                    attrs={"units": "1", "long_name": "step of the frame"})
        return xr.Dataset(data, coords=coords, attrs={
            "Conventions": "CF-1.8", "title": "fieldseek offline reconstruction",
            "scenario": self.scenario, "estimation_method": self.method,
            "source": self.source, "dt": float(self.dt), "fieldseek_version": __version__})

    def save(self, path: str | Path) -> Path:
        """Write ``reconstruction.nc`` atomically; return the path."""
        return save_dataset(self.to_dataset(), path)


def _steps_of(log: ReadingLog, dt: float) -> np.ndarray:
    """Step index of each reading: ``round(t / dt)``."""
    return np.rint(log.time / dt).astype(np.int64)


def _check_inside(logged: LoggedReadings, sc: Scenario) -> None:
    """Refuse a reading outside Ω, naming its row."""
    log, (ex, ey) = logged.log, sc.grid.extent
    out = (log.x < 0) | (log.x > ex) | (log.y < 0) | (log.y > ey)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise DataFileError(f"{logged.source}: {logged.where(i)}: position ({log.x[i]:g}, "
                            f"{log.y[i]:g}) is outside the domain [0, {ex:g}] x [0, {ey:g}] "
                            f"of scenario {sc.name!r}")
    n = sc.robots.count
    if int(log.robot.max()) >= n:
        i = int(np.argmax(log.robot >= n))
        raise DataFileError(f"{logged.source}: {logged.where(i)}: robot {log.robot[i]} but "
                            f"the scenario's team has robots.count = {n} (0..{n - 1})")


@dataclass
class _Team:
    """Per-step inputs of the replay: where the robots were, who reported, the slots."""

    positions: FloatArray  # (K+1, N, 2)
    active: np.ndarray  # (K+1, N) bool: the robot reported at the step
    bounds: np.ndarray  # (K+2,) the log rows of step k are bounds[k]:bounds[k+1]
    slot: np.ndarray  # (R,) each reading's slot within its robot


def _team(log: ReadingLog, steps: np.ndarray, last: int, n: int,
          recorded: FloatArray | None) -> _Team:
    """Robot positions and reporting robots of every step (vectorised over the log)."""
    rows = last + 1
    counts = np.zeros((rows, n), dtype=np.int64)
    np.add.at(counts, (steps, log.robot), 1)
    active = counts > 0
    if recorded is not None:
        positions = np.asarray(recorded[:rows], dtype=np.float64).copy()
    else:
        sums = np.zeros((rows, n, 2))
        np.add.at(sums, (steps, log.robot), log.positions)
        with np.errstate(invalid="ignore", divide="ignore"):
            positions = sums / counts[..., None]
        # a robot that did not report keeps its last position (or its first, before that)
        for k in range(1, rows):
            gone = ~active[k]
            positions[k, gone] = positions[k - 1, gone]
        for k in range(rows - 2, -1, -1):
            unknown = np.isnan(positions[k, :, 0])
            positions[k, unknown] = positions[k + 1, unknown]
    order = np.lexsort((np.arange(len(log)), log.robot, steps))
    slot = np.empty(len(log), dtype=np.int64)
    key = steps[order] * n + log.robot[order]
    first = np.r_[0, np.flatnonzero(np.diff(key)) + 1]
    run = np.repeat(first, np.diff(np.r_[first, len(key)]))
    slot[order] = np.arange(len(key)) - run
    bounds = np.searchsorted(steps, np.arange(rows + 1))
    return _Team(positions, active, bounds, slot)


@dataclass
class _Frames:
    """The frames a replay keeps, filled as it reaches their steps."""

    marks: list[int]
    estimate: FloatArray  # (T, nx, ny)
    std: FloatArray | None
    taken: int = 0

    def offer(self, k: int, state: Any) -> None:
        """Keep the map (and σ) of step ``k`` when it is the next frame's."""
        if self.taken < len(self.marks) and k == self.marks[self.taken]:
            self.estimate[self.taken] = state.mean
            if self.std is not None:
                self.std[self.taken] = state.std
            self.taken += 1


def _frame_steps(sc: Scenario, last: int, frames: np.ndarray | None) -> list[int]:
    """The frame steps: given ones within 0..last, or every ``run.record_every``; and last."""
    wanted = snapshot_steps(last, sc.run.record_every) if frames is None else frames
    return sorted({int(k) for k in wanted if 0 <= k <= last} | {last})


def _mapping_context(sc: Scenario, noise: float, last: int) -> MappingContext:
    """The mapper's context as the runner builds it (the readings' noise, the budget)."""
    f, est = sc.field, sc.estimation
    return MappingContext(
        grid=sc.grid, boundary=sc.domain.boundary, scheme=f.scheme, dt=f.dt,
        diffusion=f.diffusion, advection=np.asarray(f.advection, dtype=np.float64),
        noise_std=max(noise, MIN_FILTER_NOISE_STD), steps=max(last, sc.run.steps),
        identify=est.identify, prior_diffusion=est.prior_diffusion,
        prior_advection=np.asarray(est.prior_advection, dtype=np.float64))


def _noise(sc: Scenario, log: ReadingLog) -> tuple[FloatArray, float]:
    """Each reading's noise std (the scenario's where none is given) and one for the team."""
    std = np.where(np.isnan(log.std), sc.robots.noise_std, log.std)
    same = bool((std == std[0]).all())
    return std, float(std[0]) if same else float(np.sqrt(np.mean(std ** 2)))


def _mapper_readings(k: int, team: _Team, values: FloatArray, sensed: FloatArray, per: int,
                     noise: float, centre: tuple[float, float], flt: TeamFilter,
                     declared: tuple[np.ndarray, FloatArray]) -> Readings:
    """Step ``k``'s readings as the runner hands them to a mapper (``_EpisodeLoop._readings``)."""
    active, positions = team.active[k], team.positions[k]
    if per == 1:
        where, vals, sensors = positions[active], values[active], None
    else:
        take = np.repeat(active, per) & ~np.isnan(sensed[:, 0])
        where, vals, sensors = sensed[take], values[take], positions[active]
    steps, places = declared
    return Readings(step=k, positions=where, values=vals, noise_std=noise,
                    centre=np.array(centre), filter_mean=flt.mean.copy(),
                    declared=places[steps < k], sensors=sensors)


def replay(sc: Scenario, logged: LoggedReadings, mapper: Mapper, *, seed: int,
           frames: np.ndarray | None = None) -> tuple[Reconstruction, list[int]]:
    """Run ``mapper`` over the logged readings on ``sc``'s domain (see the module doc).

    Parameters
    ----------
    sc : Scenario
        Domain, field parameters, team size, sensing and noise, ``run.record_every``.
    logged : LoggedReadings
        The readings (checked inside Ω and for robot indices here).
    mapper : Mapper
        The mapper (fresh: its state is built here).
    seed : int
        Seed of the episode whose mapper stream the mapper draws from (as the runner's).
    frames : ndarray of int, optional
        Steps to keep a frame at (default: every ``run.record_every`` and the last).

    Returns
    -------
    Reconstruction
        Its ``truth`` is None (:func:`reconstruct_logged` adds it).
    list of int
        The frame steps.
    """
    if needs_truth(mapper):
        raise DataFileError(f"mapper {mapper.name!r} reads the true field (an oracle): it "
                            "cannot reconstruct from readings")
    _check_inside(logged, sc)
    log, n, res = logged.log, sc.robots.count, logged.result
    steps = _steps_of(log, sc.field.dt)
    last = int(steps[-1])
    marks = _frame_steps(sc, last, frames)
    team = _team(log, steps, last, n, None if res is None else res.robots)
    per = reading_slots(sc) // n
    std, noise = _noise(sc, log)
    ctx = _mapping_context(sc, noise, last)
    mapper_seq = np.random.SeedSequence(seed).spawn(4)[2]  # the runner's mapper stream
    state = mapper.init(ctx, np.random.default_rng(mapper_seq))
    first = team.positions[0][team.active[0]] if team.active[0].any() else team.positions[0]
    flt = TeamFilter.build(sc, noise, first.mean(axis=0), per)
    declared = ((res.source_steps, res.sources_found) if res is not None
                else (np.zeros(0, np.int64), np.zeros((0, 2))))
    shape = (len(marks), *sc.grid.shape)
    kept = _Frames(marks, np.zeros(shape), np.zeros(shape) if has_std(mapper) else None)
    theta, wind = np.zeros(last + 1), np.zeros((last + 1, 2))
    status = log.status.copy()
    values, sensed = np.full(n * per, np.nan), np.full((n * per, 2), np.nan)
    for k in range(last + 1):
        lo, hi = team.bounds[k], team.bounds[k + 1]
        active, positions = team.active[k], team.positions[k]
        values[:], sensed[:] = np.nan, np.nan
        slots = log.robot[lo:hi] * per + np.minimum(team.slot[lo:hi], per - 1)
        raw = np.where(log.status[lo:hi] == READING_MISSING, np.nan, log.value[lo:hi])
        values[slots], sensed[slots, 0], sensed[slots, 1] = raw, log.x[lo:hi], log.y[lo:hi]
        if active.any():
            cx, cy, _ = flt.observe(k, positions, active, sensed, values)
        else:
            cx, cy = float(flt.centre[0]), float(flt.centre[1])
        status[lo:hi] = reading_status(raw, values[slots])
        state = mapper.update(state, _mapper_readings(k, team, values, sensed, per,
                                                      ctx.noise_std, (cx, cy), flt,
                                                      declared), ctx)
        theta[k], wind[k] = state.diffusion, state.advection
        kept.offer(k, state)
        if k == last:
            break
        state = mapper.forecast(state, ctx)
        nx, ny = team_centre(team.positions[k + 1], active) if active.any() else (cx, cy)
        flt.predict(nx - cx, ny - cy)
    out = Reconstruction(
        scenario=sc.name, method=mapper.name, grid=sc.grid, dt=sc.field.dt,
        steps=np.asarray(marks, dtype=np.int64), estimate=kept.estimate, std=kept.std,
        truth=None, diffusion_estimate=theta, advection_estimate=wind,
        source_estimates=np.asarray(state.sources, dtype=np.float64).reshape(-1, 2),
        readings=ReadingLog(log.time, log.robot, log.x, log.y, log.value, std, status),
        source=logged.source)
    return out, marks


def reconstruct_logged(logged: LoggedReadings, scenario: Scenario, *,
                       mapper: Mapper | None = None, seed: int | None = None) -> Reconstruction:
    """Reconstruct the field from logged readings on a scenario (see :func:`reconstruct`).

    Parameters
    ----------
    logged : LoggedReadings
        From :func:`~fieldseek.experiment.reading_files.read_readings`.
    scenario : Scenario
        Domain, θ/v or ``estimation.identify``, the team and its sensors; its mapper
        (``estimation.method``) unless ``mapper`` is given.
    mapper : Mapper, optional
        A mapper object to use instead.
    seed : int, optional
        Seed of the mapper's random stream (default: the result's seed, else ``run.seed``).

    Returns
    -------
    Reconstruction
        The frames; from a ``result.nc`` at the run's snapshot steps, scored against its
        truth (:attr:`Reconstruction.mapping_error`).
    """
    res = logged.result
    mapper = scenario.estimation.mapper if mapper is None else mapper
    if seed is None:
        seed = scenario.run.seed if res is None else int(res.seed)
    frames = None if res is None else np.asarray(res.snapshot_steps)
    out, marks = replay(scenario, logged, mapper, seed=seed, frames=frames)
    if res is None:
        return out
    where = {int(k): t for t, k in enumerate(res.snapshot_steps)}
    if not all(k in where for k in marks) or res.grid.shape != scenario.grid.shape:
        return out
    truth = np.asarray(res.truth_snapshots, dtype=np.float64)[[where[k] for k in marks]]
    if int(marks[-1]) == int(res.snapshot_steps[-1]):
        truth[-1] = res.truth_final  # float64 where the snapshots are of run.precision
    return Reconstruction(**{**out.__dict__, "truth": truth})


def logged_readings(readings: str | Path | LoggedReadings | EpisodeResult) -> LoggedReadings:
    """Readings to reconstruct from: a file, a run in memory, or readings already read.

    Parameters
    ----------
    readings : str, Path, LoggedReadings or EpisodeResult
        A ``result.nc`` / ``.csv`` / ``.parquet`` file, or a run's result.

    Returns
    -------
    LoggedReadings
        The readings and, for a run, the run.
    """
    if isinstance(readings, LoggedReadings):
        return readings
    if isinstance(readings, EpisodeResult):
        if len(readings.readings) == 0:
            raise DataFileError("the result holds no readings")
        return LoggedReadings(f"result of {readings.scenario}", readings.readings, 0, readings)
    return read_readings(readings)


def reconstruction_scenario(logged: LoggedReadings, scenario: Scenario | str | Path | None,
                            overrides: Mapping[str, Any] | None = None) -> Scenario:
    """The scenario to reconstruct on, with the overrides applied (checked once).

    Parameters
    ----------
    logged : LoggedReadings
        The readings (a run's scenario is its default).
    scenario : Scenario, str, Path or None
        A scenario, a built-in name or a file; None: the run's own scenario for a
        ``result.nc``, else ``"paper"``.
    overrides : mapping, optional
        Dotted keys to values, as ``--set`` (``estimation.method`` for ``--method``).

    Returns
    -------
    Scenario
        The validated scenario.
    """
    pairs = dict(overrides or {})
    if isinstance(scenario, Scenario):
        return scenario.with_overrides(pairs) if pairs else scenario
    if scenario is None and logged.result is not None:
        base = scenario_from_dict(logged.result.scenario_tree)
        return base.with_overrides(pairs) if pairs else base
    return load_scenario("paper" if scenario is None else scenario, pairs)


def reconstruct(readings: str | Path | LoggedReadings | EpisodeResult,
                scenario: Scenario | str | Path | None = None, *, method: str | None = None,
                overrides: Mapping[str, Any] | None = None, mapper: Mapper | None = None,
                seed: int | None = None) -> Reconstruction:
    """Map logged readings offline: ``fieldseek reconstruct`` from Python.

    Parameters
    ----------
    readings : str, Path, LoggedReadings or EpisodeResult
        A run's ``result.nc`` (or its result), or a CSV / Parquet table with the columns
        ``time,robot,x,y,value[,noise_std]`` (:mod:`fieldseek.experiment.reading_files`).
    scenario : Scenario, str, Path, optional
        Domain, θ/v or identification, team and sensors (default: the run's own for a
        result, else ``"paper"``).
    method : str, optional
        The mapper (``estimation.method``; default: the scenario's).
    overrides : mapping, optional
        Scenario keys to replace, as ``--set``.
    mapper : Mapper, optional
        A mapper object instead of ``method``.
    seed : int, optional
        Seed of the mapper's random stream (default: the run's, else ``run.seed``).

    Returns
    -------
    Reconstruction
        The map's frames (every ``run.record_every`` steps and the last; a run's snapshot
        steps), its σ, and for a run the truth and e_M per frame.

    Raises
    ------
    DataFileError
        A file that cannot be used (one line naming the column, row or value).
    ScenarioError
        A bad scenario key or value.

    Examples
    --------
    >>> res = fs.run_episode(fs.load_scenario("paper"), steps=50)
    >>> rec = fs.reconstruct(res)
    >>> bool(np.allclose(rec.estimate_final, res.estimate_final, atol=1e-9))
    True
    """
    logged = logged_readings(readings)
    pairs = dict(overrides or {})
    if method is not None:
        pairs["estimation.method"] = method
    sc = reconstruction_scenario(logged, scenario, pairs)
    return reconstruct_logged(logged, sc, mapper=mapper, seed=seed)
