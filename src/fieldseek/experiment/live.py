"""A live session for hardware in the loop: readings come from outside, commands go out.

:class:`LiveSession` is an :class:`~fieldseek.experiment.session.EpisodeSession` whose robots
and sensors are real: a robot bridge calls :meth:`LiveSession.feed` once per step ``dt``
with where the robots are and what they read, and gets back the next waypoints and velocity
commands of the team from the scenario's planner and formation controller. Between the
calls the map (:attr:`LiveSession.map`, :attr:`LiveSession.map_std`) is there to read.

Each feed at step k does what the runner's observe step does with readings, on the given
ones: the sensor-health test, the cooperative Kalman filter's update and its gate, the
view-scope Γ marked visited, the mapper's ``update``; then the planner's command, the
formation controller's velocities (limited to the robots' speed), and the mapper's forecast
across the step. The filter's prediction across the move is taken at the next feed, from
where the robots then report to be. There is no truth: the mapping error is NaN, and the
result's truth snapshots are NaN. The readings are logged as a run's are
(``result().readings``), so a live session can be reconstructed offline later.

Point and footprint sensing (one reading per robot and step) are supported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fieldseek.estimation.mapper import Mapper, Readings, expected_error_terms
from fieldseek.estimation.paper.fill import NO_FILL
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.assimilate import (
    MIN_FILTER_NOISE_STD,
    TeamFilter,
    reading_status,
    team_centre,
)
from fieldseek.experiment.result import EpisodeResult
from fieldseek.experiment.runner import _EpisodeLoop
from fieldseek.experiment.session import EpisodeSession
from fieldseek.field.grid import FloatArray
from fieldseek.planning.base import Command, Observation, Planner
from fieldseek.robots.formation import control_kernel
from fieldseek.scenario import Scenario

__all__ = ["LiveCommand", "LiveSession"]


@dataclass(frozen=True)
class LiveCommand:
    """What the team is to do after a feed.

    Attributes
    ----------
    step : int
        The step k the readings were taken at.
    waypoints : ndarray, shape (N, 2)
        Where each robot should be at step k+1, domain units (inside Ω).
    velocities : ndarray, shape (N, 2)
        Each robot's velocity to get there in ``dt``, domain units per unit time (a lost
        robot's is zero).
    centre_velocity : ndarray, shape (2,)
        The planner's formation-centre velocity (clamped to ``robots.speed``).
    mode : str
        The planner's mode, e.g. ``"seek"`` or ``"explore"``.
    done : bool
        The planner (or the step budget) ends the mission.
    reason : str
        Why, when ``done``.
    """

    step: int
    waypoints: FloatArray
    velocities: FloatArray
    centre_velocity: FloatArray
    mode: str
    done: bool
    reason: str = ""


class _LiveLoop(_EpisodeLoop):
    """The runner's loop with readings given from outside and no true field."""

    def _build_fields(self) -> None:
        self.truth = np.full(self.sc.grid.shape, np.nan)  # unknown: errors are NaN
        self.spare_truth = self.truth
        self.truth_stepper = None  # type: ignore[assignment]

    def _build_mapper(self) -> None:
        super()._build_mapper()
        self.paper_fast_path = False  # the mapper's own update and forecast
        self.ints[sk.FILL_MODE] = NO_FILL
        self.pending_std = self.sc.robots.noise_std
        # the filter's hyperparameters as the runner's, on the loop's own belief and test
        built = TeamFilter.build(self.sc, self.sc.robots.noise_std, self.kf_centre, 1)
        self.team_filter = replace(built, mean=self.kf_mean, cov=self.kf_cov,
                                   centre=self.kf_centre, scratch_mean=self.belief.scratch_mean,
                                   scratch_cov=self.belief.scratch_cov, health=self.health)

    def _check_finite(self, k: int, row: FloatArray) -> None:
        if not math.isfinite(row[sk.VALUE]):
            raise ValueError(f"the filter's estimate became non-finite at step {k}")

    def _observe(self, k: int) -> Observation:
        """Assimilate the readings put in ``self.readings`` at the current positions."""
        pos, act, values, rec = self.positions, self.active, self.readings, self.rec
        log = rec.log
        log.values[k] = values
        log.at[k] = pos
        std = max(self.pending_std, MIN_FILTER_NOISE_STD)
        cx, cy, rejected = self.team_filter.observe(k, pos, act, pos, values, std)
        log.status[k] = np.where(act, reading_status(log.values[k], values), sk.READING_ABSENT)
        if act.sum() >= 3:
            self.visited.mark_polygon(pos[act])
        row = rec.table[k]
        row[sk.CENTRE_X], row[sk.CENTRE_Y] = cx, cy
        row[sk.VALUE], row[sk.VALUE_STD] = self.kf_mean[0], math.sqrt(self.kf_cov[0, 0])
        row[sk.GRAD_X], row[sk.GRAD_Y] = self.kf_mean[1], self.kf_mean[2]
        row[sk.GRAD_STD_X] = math.sqrt(self.kf_cov[1, 1])
        row[sk.GRAD_STD_Y] = math.sqrt(self.kf_cov[2, 2])
        row[[sk.MAPPING_ERROR, sk.NORMALIZED_ERROR, sk.RMSE, sk.VALUE_TRUE,
             sk.GRAD_TRUE_X, sk.GRAD_TRUE_Y]] = np.nan
        row[sk.COVERAGE] = self.visited.fraction
        row[sk.REJECTED] = rejected
        rec.robots[k] = pos
        readings = Readings(step=k, positions=pos[act], values=values[act], noise_std=std,
                            centre=np.array([cx, cy]), filter_mean=self.kf_mean.copy(),
                            declared=self.declared)
        state = self.map_state = self.mapper.update(self.map_state, readings, self.map_ctx)
        row[sk.DIFFUSION] = state.diffusion
        row[sk.ADVECTION_X], row[sk.ADVECTION_Y] = state.advection
        row[sk.EXPECTED_ERROR] = sk.expected_error(state.mean, *expected_error_terms(state))
        self._check_finite(k, row)
        if k in self.snapshot_set:
            rec.snapshot(self.truth, state.mean, state.std)
        return Observation(step=k, centre=np.array([cx, cy]), value=float(self.kf_mean[0]),
                           gradient=self.kf_mean[1:3].copy(),
                           gradient_cov=self.kf_cov[1:3, 1:3].copy(), visited=self.visited,
                           map=state, value_std=float(row[sk.VALUE_STD]))

    def _advance_truth(self) -> None:
        """No truth to step."""


class LiveSession(EpisodeSession):
    """A mission with real robots: feed readings each step, get the team's next waypoints.

    Parameters
    ----------
    scenario : Scenario
        Domain, field parameters (or ``estimation.identify``), team (``robots.count``,
        ``formation_radius``, ``speed``, ``noise_std``), planner and mapper, ``run.steps``
        (the most steps the session takes), ``run.record_every`` (map snapshots kept).
    steps : int, optional
        Step budget K (default: ``run.steps``).
    method : str, optional
        Reconstruction method (default: ``estimation.method``).
    mapper : Mapper, optional
        A mapper object instead of ``method``.
    planner : Planner, optional
        A planner object instead of the scenario's strategy.

    Examples
    --------
    >>> live = LiveSession(load_scenario("paper"))
    >>> live.reset(seed=0)
    >>> cmd = live.feed(positions, values)           # positions (N, 2), values (N,)
    >>> bridge.send(cmd.waypoints)                   # ... and again next step
    >>> live.map                                     # the map ẑ, (nx, ny), at any time
    """

    def __init__(self, scenario: Scenario, *, steps: int | None = None,
                 method: str | None = None, mapper: Mapper | None = None,
                 planner: Planner | None = None) -> None:
        if scenario.robots.sensing == "camera":
            raise ValueError("a live session takes one reading per robot and step: point or "
                             "footprint sensing (robots.sensing), not camera")
        self.planner = scenario.planner.planner if planner is None else planner
        super().__init__(scenario, steps=steps, method=method, mapper=mapper,
                         name=self.planner.name)
        self._plan_state: object = None
        self._fed = 0

    def reset(self, seed: int = 0) -> None:  # type: ignore[override]
        """Start a mission: a fresh filter, map, planner and reading log.

        Parameters
        ----------
        seed : int, optional
            Seed of the planner's and the mapper's random streams (as a run's).
        """
        self._seed = int(seed)
        loop = _LiveLoop(self.scenario, self.planner, self.mapper, self._seed, self.budget)
        self._loop = loop
        self._plan_state = self.planner.init(loop.ctx, loop.planner_rng)
        self._k, self._fed, self._finished = 0, 0, False

    @property
    def live_loop(self) -> _LiveLoop:
        """The running live loop (read-only for callers)."""
        loop = self.loop
        assert isinstance(loop, _LiveLoop)
        return loop

    @property
    def map(self) -> FloatArray:
        """The map ẑ now, shape (nx, ny), concentration units (a copy)."""
        return np.array(self.loop.map_state.mean)

    @property
    def map_std(self) -> FloatArray:
        """Its per-node σ now, shape (nx, ny) (NaN: the method has none)."""
        return np.array(self.loop.map_state.std)

    def feed(self, positions: FloatArray, values: FloatArray,
             noise_std: float | None = None) -> LiveCommand:
        """Take one step's readings; return the team's next waypoints and velocities.

        Parameters
        ----------
        positions : ndarray, shape (N, 2)
            Where each robot is (and read), domain units.
        values : ndarray, shape (N,)
            Each robot's reading, concentration units; NaN where it has none.
        noise_std : float, optional
            The readings' noise standard deviation (default: ``robots.noise_std``).

        Returns
        -------
        LiveCommand
            Waypoints for the next step (``positions + velocities · dt``, inside Ω).

        Raises
        ------
        ValueError
            Bad shapes, a position outside Ω or not finite, a negative ``noise_std``.
        RuntimeError
            Before :meth:`reset`, after the budget or after ``done``.
        """
        loop = self.live_loop
        if self._finished or self._fed > self.budget:
            raise RuntimeError("the mission is over; call reset()")
        pos, vals = self._checked(positions, values, noise_std)
        k = self._fed
        if k > 0:  # the filter's prediction across the move the robots made
            cx, cy = loop.rec.table[k - 1, sk.CENTRE_X], loop.rec.table[k - 1, sk.CENTRE_Y]
            nx, ny = team_centre(pos, loop.active)
            loop.team_filter.predict(nx - cx, ny - cy)
        loop.positions[:] = pos
        loop.readings[:] = vals
        loop.pending_std = self.scenario.robots.noise_std if noise_std is None else noise_std
        obs = loop._observe(k)
        self._plan_state, cmd = loop._plan(self._plan_state, obs)
        loop.rec.mode[k] = cmd.mode
        self._events(k, cmd)
        self._k, self._fed = k, k + 1
        done = bool(cmd.done) or k >= self.budget
        reason = (cmd.reason or f"planner {self.planner.name!r} said done") if cmd.done else (
            "the step budget is reached" if done else "")
        velocity, velocities = self._velocities(k, cmd)
        if not done:
            loop.map_state = loop.mapper.forecast(loop.map_state, loop.map_ctx)
        else:
            loop.end_reason = f"{reason}, at step {k} of {self.budget}"
        extent = np.asarray(self.scenario.grid.extent)
        waypoints = np.clip(pos + velocities * loop.floats[sk.DT], 0.0, extent)
        return LiveCommand(k, waypoints, velocities, velocity, str(cmd.mode), done, reason)

    def _checked(self, positions: FloatArray, values: FloatArray,
                 noise_std: float | None) -> tuple[FloatArray, FloatArray]:
        n = self.scenario.robots.count
        pos = np.asarray(positions, dtype=np.float64)
        vals = np.asarray(values, dtype=np.float64)
        if pos.shape != (n, 2) or vals.shape != (n,):
            raise ValueError(f"positions of shape {pos.shape} and values of shape {vals.shape}"
                             f": expected ({n}, 2) and ({n},)")
        ext = np.asarray(self.scenario.grid.extent)
        if not np.isfinite(pos).all() or (pos < 0).any() or (pos > ext).any():
            raise ValueError(f"a position is outside the domain [0, {ext[0]:g}] x "
                             f"[0, {ext[1]:g}] or not finite: {pos.tolist()}")
        if np.isinf(vals).any():
            raise ValueError("an infinite reading (give NaN for a missing one)")
        if noise_std is not None and not noise_std >= 0.0:
            raise ValueError(f"noise_std = {noise_std!r}: expected a number >= 0")
        return pos, vals

    def _events(self, k: int, cmd: Command) -> None:
        loop = self.loop
        if cmd.destination is not None or cmd.source is not None:
            loop.events.append((k, cmd))
            if cmd.source is not None:
                loop.declared = np.vstack([loop.declared, cmd.source.position[None]])

    def _velocities(self, k: int, cmd: Command) -> tuple[FloatArray, FloatArray]:
        """The clamped centre velocity and the formation controller's robot velocities."""
        loop = self.loop
        v = np.asarray(cmd.velocity, dtype=np.float64).reshape(2)
        if not np.isfinite(v).all():
            raise ValueError(f"planner {self.planner.name!r} returned a non-finite velocity")
        speed, limit = math.hypot(v[0], v[1]), loop.ctx.speed
        if speed > limit:
            v = v * (limit / speed)
            loop.speed_clamps += 1
        u = np.empty_like(loop.positions)
        centre = loop.rec.table[k, sk.CENTRE_X : sk.CENTRE_Y + 1].copy()
        control_kernel(loop.positions, loop.offsets, v, centre, loop.floats[sk.GAIN],
                       loop.floats[sk.MAX_SPEED], u)
        u[~loop.active] = 0.0
        return v, u

    def result(self, wall_seconds: float = math.nan) -> EpisodeResult:
        """The mission so far as an :class:`EpisodeResult` (truth and errors NaN)."""
        if self._fed == 0:
            raise RuntimeError("feed() at least one step before result()")
        self._k = self._fed - 1
        return super().result(wall_seconds)
