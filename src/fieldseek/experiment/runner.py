"""The episode runner: owns the loop of DESIGN.md §1 and nothing else.

One step k, in order: the robots sense the truth z_k; the cooperative Kalman filter absorbs the
readings; the view-scope Γ(k) is marked visited and filled into the reconstruction ẑ_k; the
metrics of step k are recorded; the planner turns the observation into a centre velocity; the
formation controller and the dynamics move the robots; the filter predicts across the move; the
truth and the reconstruction each take one PDE step. Data flows forward only; the recorder
observes and never writes back.

Randomness: the episode's seed builds a :class:`numpy.random.SeedSequence` that is split into
independent streams for the sensors and the planner, so that changing the sensor noise does not
change the planner's draws (and the other way round).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from fieldseek.estimation.kalman import CooperativeKF, KFState
from fieldseek.estimation.kalman import init as kf_init
from fieldseek.estimation.kalman import predict as kf_predict
from fieldseek.estimation.kalman import update as kf_update
from fieldseek.estimation.reconstruction import ViewScopeFill
from fieldseek.experiment.metrics import mapping_errors
from fieldseek.experiment.result import EpisodeResult
from fieldseek.field.grid import FloatArray, bilinear_kernel, polygon_mask
from fieldseek.field.pde import make_stepper
from fieldseek.field.simulation import initial_field, make_truth_stepper, snapshot_steps
from fieldseek.planning.base import Command, Observation, Planner, PlanningContext
from fieldseek.planning.registry import build_planner
from fieldseek.planning.visited import VisitedMap
from fieldseek.robots.dynamics import FirstOrderDynamics
from fieldseek.robots.formation import FormationController, formation_offsets, reform_offsets
from fieldseek.robots.sensors import SensingMode, SensorModel
from fieldseek.scenario import Scenario

#: Smallest measurement standard deviation given to the filter (a noiseless scenario would
#: otherwise make its innovation covariance singular), concentration units.
MIN_FILTER_NOISE_STD = 1e-4

#: ``progress(done_steps, total_steps)`` is called after every step when given.
ProgressCallback = Callable[[int, int], None]


@dataclass
class _Recorder:
    """Preallocated per-step arrays; observes the loop, never feeds anything back."""

    mapping_error: FloatArray
    normalized_error: FloatArray
    rmse: FloatArray
    center: FloatArray
    robots: FloatArray
    mode: np.ndarray  # dtype object: a planner's mode names are free strings
    value_estimate: FloatArray
    value_true: FloatArray
    gradient_estimate: FloatArray
    gradient_true: FloatArray
    coverage: FloatArray
    value_std: FloatArray
    gradient_std: FloatArray
    snapshot_marks: list[int]
    truth_snapshots: FloatArray
    estimate_snapshots: FloatArray
    snapshots_taken: int = 0

    @classmethod
    def allocate(cls, steps: int, robots: int, shape: tuple[int, int],
                 record_every: int) -> _Recorder:
        n = steps + 1
        marks = snapshot_steps(steps, record_every)
        return cls(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 2)),
                   np.zeros((n, robots, 2)), np.empty(n, dtype=object), np.zeros(n),
                   np.zeros(n), np.zeros((n, 2)),
                   np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.zeros((n, 2)), marks,
                   np.zeros((len(marks) + 1, *shape)), np.zeros((len(marks) + 1, *shape)))

    def snapshot(self, truth: FloatArray, estimate: FloatArray) -> None:
        self.truth_snapshots[self.snapshots_taken] = truth
        self.estimate_snapshots[self.snapshots_taken] = estimate
        self.snapshots_taken += 1


@numba.njit(cache=True)
def _value_and_gradient_kernel(truth: FloatArray, spacing: float, cx: float,
                               cy: float) -> tuple[float, float, float]:
    pts = np.empty((5, 2))
    offsets = ((0.0, 0.0), (spacing, 0.0), (-spacing, 0.0), (0.0, spacing), (0.0, -spacing))
    for n in range(5):
        pts[n, 0] = cx + offsets[n][0]
        pts[n, 1] = cy + offsets[n][1]
    v = np.empty(5)
    bilinear_kernel(truth, pts, spacing, v)
    return v[0], (v[1] - v[2]) / (2.0 * spacing), (v[3] - v[4]) / (2.0 * spacing)


def _true_value_and_gradient(truth: FloatArray, scenario: Scenario,
                             centre: FloatArray) -> tuple[float, FloatArray]:
    """True value and gradient at ``centre`` (central differences of width 2Δ, bilinear)."""
    value, gx, gy = _value_and_gradient_kernel(truth, float(scenario.grid.spacing),
                                               float(centre[0]), float(centre[1]))
    return value, np.array([gx, gy])


def _true_source_motion(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
    """True plume centres at step 0 and their velocities.

    An initial plume (no emission) drifts with the wind; an emitting source stays put.
    """
    pos = scenario.source_positions().copy()
    velocity = np.zeros_like(pos)
    for n, src in enumerate(scenario.field.sources):
        if src.emission == 0.0:
            velocity[n] = scenario.field.advection
    return pos, velocity


def run_episode(scenario: Scenario, *, strategy: str | None = None, seed: int | None = None,
                steps: int | None = None, planner: Planner | None = None,
                progress: ProgressCallback | None = None) -> EpisodeResult:
    """Run one closed-loop episode: seek, explore, reconstruct.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategy : str, optional
        A registered strategy name (default: ``planner.strategy`` of the scenario).
    seed : int, optional
        Seed of the episode's randomness (default: ``run.seed``).
    steps : int, optional
        Step budget K (default: ``run.steps``).
    planner : Planner, optional
        A planner object to use instead of building ``strategy`` from the registry (its
        ``name`` is recorded as the strategy).
    progress : callable, optional
        ``progress(done, total)`` after every step.

    Returns
    -------
    EpisodeResult
        Every recorded array; the episode ends at the step budget or when the planner says
        it is done (Ω visited, or ``planner.source_limit`` sources declared).
    """
    strategy = scenario.planner.strategy if strategy is None else strategy
    seed = scenario.run.seed if seed is None else int(seed)
    budget = scenario.run.steps if steps is None else int(steps)
    if planner is None:
        planner = build_planner(strategy, scenario.planner.options())
    else:
        strategy = planner.name
    loop = _EpisodeLoop(scenario, planner, seed, budget)
    start = time.perf_counter()
    last = loop.run(progress)
    wall = time.perf_counter() - start
    return loop.result(strategy, seed, last, wall)


class _EpisodeLoop:
    """The state of one episode while it runs (owned by :func:`run_episode` only)."""

    def __init__(self, sc: Scenario, planner: Planner, seed: int, budget: int) -> None:
        self.sc, self.planner, self.budget = sc, planner, budget
        sensor_seq, planner_seq = np.random.SeedSequence(seed).spawn(2)
        self.sensor_rng = np.random.default_rng(sensor_seq)
        self.planner_rng = np.random.default_rng(planner_seq)
        self._build_fields()
        self._build_team()
        self.fill = ViewScopeFill(sc.estimation.fill)
        self.visited = VisitedMap(sc.grid)
        self.ctx = self._planning_context()
        self.rec = _Recorder.allocate(budget, sc.robots.count, sc.grid.shape,
                                      sc.run.record_every)
        self.snapshot_set = frozenset(self.rec.snapshot_marks)
        self.events: list[tuple[int, Command]] = []

    def _build_fields(self) -> None:
        """Truth, reconstruction and their steppers (one PDE; the estimate has no sources)."""
        sc = self.sc
        self.truth = initial_field(sc)
        self.estimate = np.zeros(sc.grid.shape)
        self.truth_stepper = make_truth_stepper(sc)
        self.estimate_stepper = self.truth_stepper
        if self.truth_stepper.source_per_substep is not None:
            f = sc.field
            self.estimate_stepper = make_stepper(sc.grid, f.diffusion, f.advection, f.dt,
                                                 sc.domain.boundary, f.scheme)

    def _build_team(self) -> None:
        """Robots in formation at the start, their sensors, filter, controller and dynamics."""
        grid, robots = self.sc.grid, self.sc.robots
        self.offsets = formation_offsets(robots.count, robots.formation_radius)
        self.positions = np.asarray(robots.start) + self.offsets
        self.active = np.ones(robots.count, dtype=bool)
        sensing: SensingMode = "footprint" if robots.sensing == "footprint" else "point"
        self.sensor = SensorModel(robots.noise_std, sensing, robots.footprint_half_width,
                                  robots.dropout)
        self.kf = CooperativeKF(measurement_std=max(robots.noise_std, MIN_FILTER_NOISE_STD),
                                footprint_variance=self.sensor.footprint_variance(grid.spacing))
        max_speed = robots.speed * robots.max_speed_ratio
        self.controller = FormationController(robots.formation_gain, max_speed)
        self.dynamics = FirstOrderDynamics(max_speed)

    def _planning_context(self) -> PlanningContext:
        sc, robots = self.sc, self.sc.robots
        limit = sc.planner.source_limit
        return PlanningContext(grid=sc.grid, speed=robots.speed, dt=sc.field.dt,
                               margin=robots.formation_radius,
                               start=np.asarray(robots.start, dtype=np.float64),
                               scope_width=2.0 * robots.formation_radius,
                               source_limit=limit if limit > 0 else None,
                               advection=np.asarray(sc.field.advection, dtype=np.float64))

    def _sense_and_record(self, k: int, state: KFState) -> KFState:
        """Sense, update the filter, mark and fill Γ, record step k; return the new belief."""
        sc, rec = self.sc, self.rec
        readings = self.sensor.read(self.truth, sc.grid, self.positions, self.sensor_rng,
                                    active=self.active)
        alive = self.positions[self.active]
        centre = alive.sum(axis=0) / len(alive)
        state = kf_update(state, self.kf, centre, self.positions, readings)
        gamma = polygon_mask(sc.grid, alive)
        self.visited.mark_mask(*gamma)
        self.fill.apply(self.estimate, sc.grid, alive, readings[self.active], state.mean,
                        centre, self.truth, gamma)
        rec.mapping_error[k], rec.normalized_error[k], rec.rmse[k] = mapping_errors(
            self.truth, self.estimate)
        rec.center[k] = centre
        rec.robots[k] = self.positions
        rec.value_estimate[k] = state.value
        rec.value_std[k] = state.value_std
        rec.gradient_std[k] = np.sqrt(np.diag(state.gradient_cov))
        rec.gradient_estimate[k] = state.gradient
        rec.value_true[k], rec.gradient_true[k] = _true_value_and_gradient(
            self.truth, sc, centre)
        rec.coverage[k] = self.visited.fraction
        if k in self.snapshot_set:
            rec.snapshot(self.truth, self.estimate)
        return state

    def _fail_robot_if_due(self, k: int) -> None:
        step = self.sc.robots.failure_step
        if step > 0 and k == step and self.active.sum() > 3:
            self.active[-1] = False
            alive = self.positions[self.active]
            self.offsets[self.active] = reform_offsets(alive, self.sc.robots.formation_radius)

    def run(self, progress: ProgressCallback | None) -> int:
        """Run the loop; return the last step index K reached."""
        sc = self.sc
        f = sc.field
        advection = np.asarray(f.advection, dtype=np.float64)
        centre = self.positions.mean(axis=0)
        state = kf_init(self.kf, centre)
        plan_state = self.planner.init(self.ctx, self.planner_rng)
        for k in range(self.budget + 1):
            self._fail_robot_if_due(k)
            state = self._sense_and_record(k, state)
            centre = self.rec.center[k].copy()  # the recorder's arrays are never handed out
            obs = Observation(step=k, centre=centre, value=state.value,
                              gradient=state.gradient, gradient_cov=state.gradient_cov,
                              visited=self.visited)
            plan_state, cmd = self.planner.step(plan_state, obs, self.ctx, self.planner_rng)
            self.rec.mode[k] = cmd.mode
            if cmd.destination is not None or cmd.source is not None:
                self.events.append((k, cmd))
            if k == self.budget or cmd.done:
                return k
            u = self.controller.control(self.positions, self.offsets, cmd.velocity)
            self.positions = self.dynamics.step(self.positions, u, f.dt, sc.grid, self.active)
            moved = self.positions[self.active].sum(axis=0) / self.active.sum() - centre
            state = kf_predict(state, self.kf, moved, f.dt, f.diffusion, advection)
            self.truth_stepper.advance(self.truth)
            self.estimate_stepper.advance(self.estimate)
            if progress is not None:
                progress(k + 1, self.budget)
        return self.budget

    def result(self, strategy: str, seed: int, last: int, wall: float) -> EpisodeResult:
        """Package the recorded arrays, truncated to steps 0..last."""
        rec, sc = self.rec, self.sc
        n = last + 1
        if rec.snapshot_marks[rec.snapshots_taken - 1] != last:
            rec.snapshot(self.truth, self.estimate)
            marks = [*rec.snapshot_marks[: rec.snapshots_taken - 1], last]
        else:
            marks = rec.snapshot_marks[: rec.snapshots_taken]
        t = rec.snapshots_taken
        true_pos, true_vel = _true_source_motion(sc)
        dests = [(k, c.destination) for k, c in self.events if c.destination is not None]
        found = [c.source for _, c in self.events if c.source is not None]
        return EpisodeResult(
            scenario=sc.name, strategy=strategy, seed=seed, dt=sc.field.dt, grid=sc.grid,
            mapping_error=rec.mapping_error[:n], normalized_error=rec.normalized_error[:n],
            rmse=rec.rmse[:n], center=rec.center[:n], robots=rec.robots[:n],
            mode=rec.mode[:n].astype(str), value_estimate=rec.value_estimate[:n],
            value_true=rec.value_true[:n], gradient_estimate=rec.gradient_estimate[:n],
            gradient_true=rec.gradient_true[:n], coverage=rec.coverage[:n],
            value_std=rec.value_std[:n], gradient_std=rec.gradient_std[:n],
            destinations=np.array([d for _, d in dests], dtype=np.float64).reshape(-1, 2),
            destination_steps=np.array([k for k, _ in dests], dtype=np.int64),
            sources_found=np.array([s.position for s in found], dtype=np.float64).reshape(-1, 2),
            source_steps=np.array([s.step for s in found], dtype=np.int64),
            source_values=np.array([s.value for s in found], dtype=np.float64),
            true_sources=true_pos, true_source_velocity=true_vel,
            snapshot_steps=np.array(marks, dtype=np.int64),
            truth_snapshots=rec.truth_snapshots[:t].copy(),
            estimate_snapshots=rec.estimate_snapshots[:t].copy(),
            wall_seconds=wall, scenario_tree=sc.raw)
