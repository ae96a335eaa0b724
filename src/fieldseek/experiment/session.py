"""One episode stepped from outside: the runner's loop with the caller in the planner's seat.

:class:`EpisodeSession` is the public stepping API behind :mod:`fieldseek.envs`. It drives the
runner's own loop (``_EpisodeLoop``: the same compiled observe and move calls and the same PDE
steps as :func:`~fieldseek.experiment.runner.run_episode`), so a session fed the velocities a
planner would have commanded records the same episode, bit for bit (tested).

Step ``k`` of a session is step ``k`` of the runner: :meth:`EpisodeSession.reset` senses at
step 0; :meth:`EpisodeSession.step` moves the team by the given centre velocity, steps the
truth and the map, takes the robot loss of ``robots.failure_step`` when due and senses at
``k + 1``. :meth:`EpisodeSession.step_robots` does the same with one velocity per robot (no
formation controller unless asked), for multi-agent control.

A reset builds a fresh loop (its randomness from the seed, as the runner's). The true field
depends on the scenario alone, so a session computes each of its steps once
(:class:`TruthTrajectory`) and every later episode reads it instead of stepping it again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from fieldseek.estimation.kalman import predict_in_place
from fieldseek.estimation.mapper import Mapper
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.result import EpisodeResult
from fieldseek.experiment.runner import _EpisodeLoop, load_step_kernels
from fieldseek.field.grid import BoolArray, FloatArray
from fieldseek.planning.base import Command, Observation, PlanningContext
from fieldseek.robots.dynamics import euler_kernel
from fieldseek.robots.formation import control_kernel
from fieldseek.scenario import Scenario
from fieldseek.scenario.schema import checked_run_value
from fieldseek.truth import initial_field, make_truth_stepper

__all__ = ["TRUTH_CACHE_BYTES", "EpisodeSession", "TruthTrajectory", "robots_move_entry",
           "robots_move_kernel"]


@dataclass(frozen=True)
class _Seat:
    """The planner's seat, taken by the caller: the loop only reads its ``name``."""

    name: str

    def init(self, ctx: PlanningContext, rng: np.random.Generator) -> None:
        """No state."""
        return None

    def step(self, state: Any, obs: Observation, ctx: PlanningContext,
             rng: np.random.Generator) -> tuple[Any, Command]:
        """Not used: the session's caller commands the velocity."""
        raise RuntimeError("an EpisodeSession is stepped by its caller")


#: Keep the true field of every step for reuse when it takes at most this many bytes.
TRUTH_CACHE_BYTES = 1 << 30


class TruthTrajectory:
    """The true field at every step, computed once and shared by every episode.

    The truth depends on the scenario alone (not on the seed or on the robots), so each step
    of it is computed the first time an episode reaches that step, by the scenario's stepper
    from the previous one, and kept: later episodes (and the other episodes of a batch) read
    it. When the whole trajectory would take more than :data:`TRUTH_CACHE_BYTES`, nothing is
    kept (:attr:`cacheable` is False) and each episode steps its own truth, as the runner does.
    The arrays must not be written to.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int
        Largest step index that will be asked for.
    """

    def __init__(self, scenario: Scenario, steps: int) -> None:
        initial = initial_field(scenario)
        self.stepper = make_truth_stepper(scenario)
        self.steps = int(steps)
        self.cacheable = (self.steps + 1) * initial.nbytes <= TRUTH_CACHE_BYTES
        if self.cacheable:
            self.stack = np.empty((self.steps + 1, *initial.shape))
            self.stack[0] = initial
            self.initial = self.stack[0]
        else:
            self.stack = np.empty((0, *initial.shape))
            self.initial = initial
        self.computed = 1
        """Steps ``0..computed-1`` of :attr:`stack` hold the field."""

    def at(self, k: int) -> FloatArray:
        """The true field at step ``k`` (shape (nx, ny); read-only by contract).

        Parameters
        ----------
        k : int
            Step index, ``0 <= k <= steps``.

        Returns
        -------
        ndarray, shape (nx, ny)
            A view of :attr:`stack`, stepped from step 0 exactly as the runner steps it.
        """
        stack = self.stack
        while self.computed <= k:
            z = stack[self.computed]
            np.copyto(z, stack[self.computed - 1])
            self.stepper.advance(z, 1)
            self.computed += 1
        return stack[k]


class _SessionLoop(_EpisodeLoop):
    """The runner's loop, with the episode-independent truth taken from a trajectory."""

    def __init__(self, sc: Scenario, planner: _Seat, mapper: Mapper, seed: int, budget: int,
                 truth: TruthTrajectory) -> None:
        self._trajectory = truth
        self._truth_step = 0
        self._cached = truth.cacheable
        super().__init__(sc, planner, mapper, seed, budget)

    def _build_fields(self) -> None:
        t = self._trajectory
        self.truth = t.initial if self._cached else t.initial.copy()
        self.spare_truth = np.empty_like(t.initial)  # not used when the truth is cached
        # Stepped here only when not cached: a fresh stepper, as a scheduled or replayed
        # truth's stepper keeps its own clock from time 0.
        self.truth_stepper = t.stepper if self._cached else make_truth_stepper(self.sc)

    def _advance_truth(self) -> None:
        self._truth_step += 1
        if self._cached:
            self.truth = self._trajectory.at(self._truth_step)
        else:
            super()._advance_truth()


@numba.njit(cache=True, inline="always")
def robots_move_kernel(team: sk.Team, velocities: FloatArray, formation: bool,
                       belief: sk.FilterBuffers, table: FloatArray, k: int,
                       settings: sk.KernelSettings) -> None:
    """Move each robot by its own velocity, then the filter's prediction across the move.

    The counterpart of :func:`fieldseek.experiment.step_kernels.move_kernel` for one command
    per robot: with ``formation`` the formation controller's slot correction
    ``K (r_c + q_i − r_i)`` is added to each robot's own velocity; then the same speed-limited,
    clipped Euler step and the same prediction.

    Parameters
    ----------
    team : Team
        The robots; their positions are moved in place (inactive robots stay put), their
        formation slots are used with ``formation``.
    velocities : ndarray, shape (N, 2)
        Each robot's commanded velocity, domain units per time.
    formation : bool
        Add the formation controller's correction.
    belief : FilterBuffers
        The filter's belief, predicted in place.
    table : ndarray, shape (K+1, len(COLUMNS))
        The runner's per-step table (the centre of row ``k`` is where the move starts).
    k : int
        Step index.
    settings : KernelSettings
        The episode's settings (:func:`fieldseek.experiment.step_kernels.settings`).
    """
    floats, positions, active = settings.floats, team.positions, team.active
    cx, cy = table[k, sk.CENTRE_X], table[k, sk.CENTRE_Y]
    u = np.empty_like(positions)
    if formation:
        correction = np.empty_like(positions)
        control_kernel(positions, team.offsets, np.zeros(2), np.array([cx, cy]),
                       floats[sk.GAIN], np.inf, correction)
        for i in range(positions.shape[0]):
            u[i, 0] = velocities[i, 0] + correction[i, 0]
            u[i, 1] = velocities[i, 1] + correction[i, 1]
    else:
        for i in range(positions.shape[0]):
            u[i, 0], u[i, 1] = velocities[i, 0], velocities[i, 1]
    moved = np.empty_like(positions)
    dt = floats[sk.DT]
    euler_kernel(positions, u, dt, floats[sk.MAX_SPEED], active, floats[sk.EXTENT_X],
                 floats[sk.EXTENT_Y], moved)
    sx, sy, n = 0.0, 0.0, 0
    for i in range(positions.shape[0]):
        positions[i, 0], positions[i, 1] = moved[i, 0], moved[i, 1]
        if active[i]:
            sx += moved[i, 0]
            sy += moved[i, 1]
            n += 1
    mx, my = sx / n - cx, sy / n - cy
    predict_in_place(belief.mean, belief.cov, belief.centre, mx, my,
                     mx - floats[sk.WIND_X] * dt, my - floats[sk.WIND_Y] * dt,
                     floats[sk.THETA_DT], floats[sk.PROCESS_NOISE:sk.PROCESS_NOISE + 6],
                     belief.scratch_mean, belief.scratch_cov)


@numba.njit(cache=True)
def robots_move_entry(velocities: FloatArray, formation: bool, k: int, positions: FloatArray,
                      offsets: FloatArray, active: BoolArray, mean: FloatArray,
                      cov: FloatArray, centre: FloatArray, scratch_mean: FloatArray,
                      scratch_cov: FloatArray, table: FloatArray, floats: FloatArray,
                      ints: np.ndarray) -> None:
    """:func:`robots_move_kernel` called from Python: its groups come as their fields.

    ``robots_move_entry(velocities, formation, k, *fields)`` with the loop's
    ``move_fields`` (see :mod:`fieldseek.experiment.step_kernels` for why).

    Parameters
    ----------
    velocities : ndarray, shape (N, 2)
        Each robot's commanded velocity, domain units per time.
    formation : bool
        Add the formation controller's correction.
    k : int
        Step index.
    positions, offsets, active : ndarray
        The fields of ``Team``.
    mean, cov, centre, scratch_mean, scratch_cov : ndarray
        The fields of ``FilterBuffers``.
    table : ndarray, shape (K+1, len(COLUMNS))
        ``Record.table``.
    floats, ints : ndarray
        The fields of ``KernelSettings``.
    """
    robots_move_kernel(sk.Team(positions, offsets, active), velocities, formation,
                       sk.FilterBuffers(mean, cov, centre, scratch_mean, scratch_cov), table, k,
                       sk.KernelSettings(floats, ints))


class EpisodeSession:
    """One episode of a scenario, stepped by the caller.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int, optional
        Step budget K (default: ``run.steps``).
    method : str, optional
        A registered reconstruction method (default: ``estimation.method``).
    mapper : Mapper, optional
        A mapper object instead of ``method``.
    name : str, optional
        The strategy name recorded in :meth:`result` and as every step's mode.
    truth : TruthTrajectory, optional
        A trajectory of this scenario to share with other sessions (default: a new one).

    Examples
    --------
    >>> s = EpisodeSession(load_scenario("paper"))
    >>> obs = s.reset(seed=0)
    >>> while not s.at_budget:
    ...     obs = s.step(np.array([0.5, 0.5]))
    >>> s.result().mapping_error.shape
    (301,)
    """

    def __init__(self, scenario: Scenario, *, steps: int | None = None,
                 method: str | None = None, mapper: Mapper | None = None,
                 name: str = "agent", truth: TruthTrajectory | None = None) -> None:
        if mapper is None and method is not None and method != scenario.estimation.method:
            scenario = scenario.with_overrides({"estimation.method": method})
        self.scenario = scenario
        self.budget = scenario.run.steps if steps is None else checked_run_value("steps", steps)
        self.mapper = scenario.estimation.mapper if mapper is None else mapper
        self.name = name
        self._seat = _Seat(name)
        if truth is None or truth.steps < self.budget:
            truth = TruthTrajectory(scenario, self.budget)
        self.truth = truth
        load_step_kernels()
        load_step_kernels(self.mapper)
        self._loop: _EpisodeLoop | None = None
        self._finished = False
        self._k = 0
        self._seed = 0
        self._zero_velocities = np.zeros((scenario.robots.count, 2))

    @property
    def loop(self) -> _EpisodeLoop:
        """The running loop (its buffers are read by :mod:`fieldseek.envs`; do not write)."""
        if self._loop is None:
            raise RuntimeError("call reset() before using the session")
        return self._loop

    @property
    def k(self) -> int:
        """The current step index (the step last sensed)."""
        return self._k

    @property
    def seed(self) -> int:
        """The seed of the current episode."""
        return self._seed

    @property
    def at_budget(self) -> bool:
        """True once step K has been sensed."""
        return self._k >= self.budget

    @property
    def initial_field(self) -> FloatArray:
        """The true field at step 0, shape (nx, ny) (the same for every episode; do not write)."""
        return self.truth.initial

    @property
    def row(self) -> FloatArray:
        """The runner's table row of the current step (``step_kernels.COLUMNS``), a view."""
        return self.loop.rec.table[self._k]

    @property
    def context(self) -> PlanningContext:
        """The planning context of the episode."""
        return self.loop.ctx

    def reset(self, seed: int) -> Observation:
        """Start a new episode and sense at step 0.

        Parameters
        ----------
        seed : int
            Seed of the episode's randomness (as ``run_episode(..., seed=seed)``).

        Returns
        -------
        Observation
            What a planner would see at step 0.

        Raises
        ------
        ScenarioError
            For a seed that is not an integer in [0, 2**63 - 1] (naming ``run.seed``).
        """
        self._seed = checked_run_value("seed", seed)  # an integer 0 <= seed <= 2**63 - 1
        self._loop = _SessionLoop(self.scenario, self._seat, self.mapper, self._seed,
                                  self.budget, self.truth)
        self._k = 0
        self._finished = False
        return self._sense()

    def _sense(self) -> Observation:
        loop = self.loop
        loop._fail_robot_if_due(self._k)
        obs = loop._observe(self._k)
        loop.rec.mode[self._k] = self.name
        return obs

    def _check_running(self) -> None:
        if self._loop is None:
            raise RuntimeError("call reset() before step()")
        if self._finished:
            raise RuntimeError("result() closed the episode; call reset()")
        if self._k >= self.budget:
            raise RuntimeError(f"the episode reached its budget of {self.budget} steps; "
                               "call reset()")

    def step(self, velocity: FloatArray) -> Observation:
        """Move the team by a centre velocity and sense at the next step.

        Parameters
        ----------
        velocity : ndarray, shape (2,)
            The centre velocity v_c, domain units per unit time (a speed above v_c is
            clamped to it and counted, as for a planner).

        Returns
        -------
        Observation
            What a planner would see at the next step.

        Raises
        ------
        RuntimeError
            Before :meth:`reset` or after the budget.
        """
        self._check_running()
        self.loop._move(self._k, velocity)
        self._k += 1
        return self._sense()

    def step_robots(self, velocities: FloatArray, formation: bool = False) -> Observation:
        """Move each robot by its own velocity and sense at the next step.

        Parameters
        ----------
        velocities : ndarray, shape (N, 2)
            One velocity per robot, domain units per unit time (limited to the robot speed
            limit ``robots.max_speed_ratio × robots.speed``; a lost robot's is ignored).
        formation : bool, optional
            Add the formation controller's slot correction to each (default False).

        Returns
        -------
        Observation
            What a planner would see at the next step.
        """
        self._check_running()
        loop = self.loop
        u = np.asarray(velocities, dtype=np.float64)
        if u.shape != self._zero_velocities.shape:
            raise ValueError(f"velocities of shape {u.shape}: expected "
                             f"{self._zero_velocities.shape}")
        if not np.isfinite(u).all():
            raise ValueError("non-finite robot velocity")
        robots_move_entry(u, formation, self._k, *loop.move_fields)
        loop._advance_fields()
        self._k += 1
        return self._sense()

    def result(self, wall_seconds: float = math.nan) -> EpisodeResult:
        """The episode so far as an :class:`EpisodeResult` (steps 0..k); it ends the episode.

        Parameters
        ----------
        wall_seconds : float, optional
            Recorded as the result's wall time (default NaN: a session is not timed).

        Returns
        -------
        EpisodeResult
            As :func:`~fieldseek.experiment.runner.run_episode` records it.
        """
        loop = self.loop
        if self._finished:
            raise RuntimeError("result() was already taken for this episode; call reset()")
        self._finished = True
        if self._k < self.budget:
            loop.end_reason = f"stopped by the caller, at step {self._k} of {self.budget}"
        return loop.result(self.name, self._seed, self._k, wall_seconds)
