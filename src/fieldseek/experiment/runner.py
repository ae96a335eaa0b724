"""The episode runner: owns the loop of DESIGN.md §1 and nothing else.

One step k, in order: the robots sense the truth z_k; the cooperative Kalman filter absorbs the
readings; the view-scope Γ(k) is marked visited and filled into the reconstruction ẑ_k; the
metrics of step k are recorded; the planner turns the observation into a centre velocity; the
formation controller and the dynamics move the robots; the filter predicts across the move; the
truth and the reconstruction each take one PDE step. Data flows forward only; the recorder
observes and never writes back.

Everything before the planner is one compiled call and everything after it but the PDE steps
another (:mod:`fieldseek.experiment.step_kernels`, which explains why and how they stay equal
to the components' public functions).

Randomness: the episode's seed builds a :class:`numpy.random.SeedSequence` that is split into
independent streams for the sensors, the planner, the mapper and the sensor faults (outliers and
bursts), so that changing the sensor noise does not change the planner's draws (and the other
way round), and switching a fault on leaves the noise and dropouts of a seed as they were.
"""

from __future__ import annotations

import copy
import functools
import math
import time
from collections.abc import Callable

import numpy as np

from fieldseek.errors import EpisodeError
from fieldseek.estimation.kalman import CAMERA_MODEL_ERROR, CooperativeKF
from fieldseek.estimation.kalman import init as kf_init
from fieldseek.estimation.mapper import (
    Mapper,
    MappingContext,
    Readings,
    check_map_outputs,
    compiled,
    expected_error_terms,
    fused_fill,
    has_std,
    needs_truth,
)
from fieldseek.estimation.paper.fill import NO_FILL
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.limits import check_episode
from fieldseek.experiment.recorder import Recorder
from fieldseek.experiment.result import EpisodeResult
from fieldseek.experiment.threads import single_threaded_blas
from fieldseek.field.grid import FloatArray
from fieldseek.planning.base import Command, Observation, Planner, PlanningContext
from fieldseek.planning.visited import VisitedMap
from fieldseek.registry import check_method
from fieldseek.robots.faults import SensorFaults
from fieldseek.robots.formation import formation_offsets, reform_offsets
from fieldseek.robots.sensor_health import FROZEN_RATIO, MIN_TRUSTED, SensorHealth
from fieldseek.robots.sensors import SensingMode, SensorModel, camera_patch_side
from fieldseek.scenario import Scenario, load_scenario
from fieldseek.scenario.schema import check_confidence, checked_run_value
from fieldseek.truth import initial_field, make_truth_stepper

#: Smallest measurement standard deviation given to the filter (a noiseless scenario would
#: otherwise make its innovation covariance singular), concentration units.
MIN_FILTER_NOISE_STD = 1e-4

#: ``progress(done_steps, total_steps)`` is called after every step when given.
ProgressCallback = Callable[[int, int], None]

#: A commanded speed above ``(1 + SPEED_TOLERANCE) v_c`` is clamped to v_c and counted.
SPEED_TOLERANCE = 1e-9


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


#: A tiny episode that touches every step kernel: on a 16² grid with one plume, 32 steps of
#: ``proposed`` include full seek windows and destination selections (tested).
_WARM_UP_OVERRIDES = {
    "domain.size": [16, 16],
    "field.sources": [{"position": [8.0, 8.0], "amplitude": 1.0, "width": 2.0}],
    "robots.start": [8.0, 8.0],
    "robots.formation_radius": 2.0,
    "planner.destination_distance": 5.0,
    "estimation.method": "paper",
    "run.steps": 32,
}


@functools.cache
def _warm_up_scenario() -> Scenario:
    """The tiny scenario of :func:`load_step_kernels` (parsed once per process)."""
    return load_scenario("paper", _WARM_UP_OVERRIDES)


#: The mapper classes whose kernels this process has loaded (as ``functools.cache`` keeps).
_warmed_up: set[type] = set()


def load_step_kernels(mapper: Mapper | None = None) -> float:
    """Load the compiled step kernels (and a mapper's) now, outside any episode clock.

    numba loads a kernel from its on-disk cache (or compiles it, the first time after an
    install) at its first call in a process: ~0.4 s for the step kernels, ~17 s to compile
    them. :func:`run_episode` calls this first, so that ``wall_seconds`` and
    ``steps_per_second`` measure the episode and not the loading. It runs a 32-step
    ``proposed`` episode on a 16² copy of the ``paper`` scenario (a few ms once loaded) with
    a copy of the caller's mapper when that mapper says its steps are compiled
    (:func:`~fieldseek.estimation.mapper.compiled`), once per process and mapper class.

    Parameters
    ----------
    mapper : Mapper, optional
        The mapper to warm up (default: the paper's, whose fill and step the runner fuses).

    Returns
    -------
    float
        Seconds it took (0 when nothing was left to load).
    """
    tiny = _warm_up_scenario()
    if mapper is None:
        mapper = tiny.estimation.mapper
    if type(mapper) in _warmed_up or not compiled(mapper):
        return 0.0
    start = time.perf_counter()
    # a copy: the caller's class and options, without touching the caller's object
    _EpisodeLoop(tiny, tiny.planner.planner, copy.deepcopy(mapper), 0, tiny.run.steps).run(None)
    _warmed_up.add(type(mapper))
    return time.perf_counter() - start


def _overridden(scenario: Scenario, strategy: str | None, method: str | None) -> Scenario:
    """The scenario with ``planner.strategy`` / ``estimation.method`` replaced, re-validated."""
    overrides = {}
    if strategy is not None and strategy != scenario.planner.strategy:
        overrides["planner.strategy"] = strategy
    if method is not None and method != scenario.estimation.method:
        overrides["estimation.method"] = method
    return scenario.with_overrides(overrides) if overrides else scenario


def run_episode(scenario: Scenario, *, strategy: str | None = None, seed: int | None = None,
                steps: int | None = None, planner: Planner | None = None,
                method: str | None = None, mapper: Mapper | None = None,
                progress: ProgressCallback | None = None) -> EpisodeResult:
    """Run one closed-loop episode: seek, explore, reconstruct.

    ``strategy``, ``method``, ``seed`` and ``steps`` are overrides of the scenario's keys
    (``planner.strategy``, ``estimation.method``, ``run.seed``, ``run.steps``), checked as a
    file's or ``--set``'s are: ``method="paper"`` with ``estimation.identify`` is refused as
    ``--set estimation.method=paper`` is.

    Parameters
    ----------
    scenario : Scenario
        The scenario; its planner and mapper were built when it was read.
    strategy : str, optional
        A registered strategy name (default: ``planner.strategy`` of the scenario).
    seed : int, optional
        Seed of the episode's randomness (default: ``run.seed``).
    steps : int, optional
        Step budget K (default: ``run.steps``).
    planner : Planner, optional
        A planner object to use instead of the scenario's (its ``name`` is recorded as the
        strategy).
    method : str, optional
        A registered reconstruction method (default: ``estimation.method``).
    mapper : Mapper, optional
        A mapper object to use instead of the scenario's (its ``name`` is recorded as the
        method).
    progress : callable, optional
        ``progress(done, total)`` after every step.

    Returns
    -------
    EpisodeResult
        Every recorded array; the episode ends at the step budget or when the planner says
        it is done (Ω visited, or ``planner.source_limit`` sources declared).

    Raises
    ------
    ScenarioError
        For an override the scenario refuses (naming the key).
    EpisodeError
        When the true field or the map becomes non-finite, or the planner breaks its
        protocol; the message names the cause and the step.
    ResourceLimitError
        When the episode's preallocated arrays would not fit in memory (before any run).
    TypeError
        When ``planner`` or ``mapper`` lacks a method of its protocol (naming it).
    """
    scenario = _overridden(scenario, None if planner is not None else strategy,
                           None if mapper is not None else method)
    seed = scenario.run.seed if seed is None else checked_run_value("seed", seed)
    budget = scenario.run.steps if steps is None else checked_run_value("steps", steps)
    planner = scenario.planner.planner if planner is None else check_method(
        planner, "planner", "fieldseek.planning.base.Planner", ("name", "init", "step"))
    mapper = scenario.estimation.mapper if mapper is None else check_method(
        mapper, "mapper", "fieldseek.estimation.mapper.Mapper",
        ("name", "init", "update", "forecast"))
    check_confidence(scenario.planner.confidence, mapper, mapper.name, scenario.domain.boundary)
    check_episode(scenario, budget)  # refuses, in one line, what would not fit in memory
    load_step_kernels()
    load_step_kernels(mapper)
    loop = _EpisodeLoop(scenario, planner, mapper, seed, budget)
    with single_threaded_blas():  # small fits: BLAS threads only oversubscribe (threads.py)
        start = time.perf_counter()
        last = loop.run(progress)
        wall = time.perf_counter() - start
    return loop.result(planner.name, seed, last, wall)


class _EpisodeLoop:
    """The state of one episode while it runs (owned by :func:`run_episode` only).

    All array state lives in buffers allocated here; each step is two compiled calls
    (:mod:`fieldseek.experiment.step_kernels`) around the Python planner, plus the two PDE
    steps. The ``paper`` mapper's fill runs inside the first call and its propagation is a
    plain ping-pong of its buffers (its readable path is :class:`PaperMapper`'s
    ``update``/``forecast``, which a test checks against this one); any other mapper is
    driven through its ``update`` and ``forecast``.
    """

    def __init__(self, sc: Scenario, planner: Planner, mapper: Mapper, seed: int,
                 budget: int) -> None:
        self.sc, self.planner, self.mapper, self.budget = sc, planner, mapper, budget
        sensor_seq, planner_seq, mapper_seq, fault_seq = np.random.SeedSequence(seed).spawn(4)
        self.sensor_rng = np.random.default_rng(sensor_seq)
        self.planner_rng = np.random.default_rng(planner_seq)
        self.mapper_rng = np.random.default_rng(mapper_seq)
        self.fault_rng = np.random.default_rng(fault_seq)
        self._build_fields()
        self._build_team()
        self._build_mapper()
        self.visited = VisitedMap(sc.grid)
        self.visited_buffers = self.visited.kernel_buffers()  # marked by observe_kernel
        self.ctx = self._planning_context()
        self.with_std = not self.paper_fast_path and has_std(mapper)
        self.rec = Recorder.allocate(budget, sc.robots.count, sc.grid.shape,
                                      sc.run.record_every, sc.run.precision, self.with_std,
                                      reading_slots=self.readings.size)
        # The expected error is NaN except where it is computed (see _expected_at).
        self.rec.table[:, sk.EXPECTED_ERROR] = np.nan
        self.bind_kernel_groups()
        self.snapshot_set = frozenset(self.rec.snapshot_marks)
        self.expected_every = self._expected_interval()
        self.events: list[tuple[int, Command]] = []
        self.declared = np.zeros((0, 2))
        self.speed_clamps = 0
        self.end_reason = "budget"
        self.confidence_step = -1

    def _build_fields(self) -> None:
        """The true field, its spare buffer and its stepper."""
        sc = self.sc
        self.truth = initial_field(sc)
        self.spare_truth = np.empty(sc.grid.shape)
        self.truth_stepper = make_truth_stepper(sc)

    def _build_mapper(self) -> None:
        """The mapper's context and initial state; the ``paper`` fast path when it applies."""
        sc = self.sc
        f, est = sc.field, sc.estimation
        self.map_ctx = MappingContext(
            grid=sc.grid, boundary=sc.domain.boundary, scheme=f.scheme, dt=f.dt,
            diffusion=f.diffusion, advection=np.asarray(f.advection, dtype=np.float64),
            noise_std=max(sc.robots.noise_std, MIN_FILTER_NOISE_STD), steps=self.budget,
            identify=est.identify, prior_diffusion=est.prior_diffusion,
            prior_advection=np.asarray(est.prior_advection, dtype=np.float64))
        self.map_state = self.mapper.init(self.map_ctx, self.mapper_rng)
        # The mapper says whether the compiled step may run its fill in its place.
        fill = fused_fill(self.mapper)
        self.paper_fast_path = fill is not None
        self.ints[sk.FILL_MODE] = NO_FILL if fill is None else fill
        # Only an oracle (the paper's "truth" fill, for studies) is handed the true field.
        self.wants_oracle = needs_truth(self.mapper)

    def _build_team(self) -> None:
        """Robots in formation, their sensors, filter and the kernels' settings and buffers."""
        sc = self.sc
        grid, robots, f = sc.grid, sc.robots, sc.field
        n = robots.count
        self.offsets = formation_offsets(n, robots.formation_radius)
        self.positions = np.asarray(robots.start, dtype=np.float64) + self.offsets
        self.active = np.ones(n, dtype=bool)
        sensing: SensingMode = ("footprint" if robots.sensing == "footprint" else
                                "camera" if robots.sensing == "camera" else "point")
        faults = SensorFaults(robots.outlier_rate, robots.outlier_scale, robots.stuck_step,
                              robots.burst_dropout, robots.burst_length)
        self.sensor = sensor = SensorModel(robots.noise_std, sensing, robots.footprint_half_width,
                                           robots.dropout, robots.camera_half_width, faults)
        camera = sensing == "camera"
        kf = CooperativeKF(measurement_std=max(robots.noise_std, MIN_FILTER_NOISE_STD),
                           footprint_variance=sensor.footprint_variance(grid.spacing),
                           model_error=CAMERA_MODEL_ERROR if camera else 0.0)
        belief = kf_init(kf, self.positions.mean(axis=0))
        self.kf_mean, self.kf_cov, self.kf_centre = belief.mean, belief.cov, belief.centre
        self.belief = sk.FilterBuffers(belief.mean, belief.cov, belief.centre,
                                       np.empty_like(belief.mean), np.empty_like(belief.cov))
        self.per_robot = per = sensor.slots_per_robot(grid.spacing)
        side = camera_patch_side(robots.camera_half_width, grid.spacing) if camera else 0
        m = n * per
        self.readings = np.empty(m)
        self.normals = np.empty(m)
        self.uniforms = np.empty(m if robots.dropout > 0.0 else 0)
        self.sensed_at = np.empty((m, 2))
        self.fault_draws = np.empty(int(faults.burst_dropout > 0.0)
                                    + (m if faults.outlier_rate > 0.0 else 0))
        self.frozen = np.full(per, np.nan)
        self.health = SensorHealth(n, per, robots.noise_std)
        self.origins = np.zeros((n, 2), dtype=np.int64)
        self.seen = np.zeros((max(side, 1), max(side, 1)), dtype=np.bool_)
        self.sensors = sk.SensorBuffers(self.normals, self.uniforms, self.fault_draws,
                                        self.readings, self.sensed_at, self.frozen,
                                        self.origins, self.seen)
        self.settings = sk.settings(
            spacing=grid.spacing,
            half_width=robots.camera_half_width if camera else robots.footprint_half_width,
            noise_std=robots.noise_std, dropout=robots.dropout,
            measurement_var=kf.measurement_std**2, footprint_var=kf.footprint_variance,
            gain=robots.formation_gain, max_speed=robots.speed * robots.max_speed_ratio,
            dt=f.dt, extent=grid.extent, theta_dt=f.diffusion * f.dt,
            wind=(float(f.advection[0]), float(f.advection[1])),
            footprint=sensing == "footprint", min_readings=kf.min_readings,
            fill_mode=NO_FILL,  # set by _build_mapper
            process_noise=kf.intensity * f.dt, gate2=kf.gate2, model_var=kf.model_var,
            camera_side=side,
            outlier_rate=faults.outlier_rate,
            outlier_amplitude=faults.outlier_scale * robots.noise_std,
            burst=(faults.burst_dropout, faults.burst_enter, faults.burst_leave),
            stuck_step=faults.stuck_step, frozen_ratio=FROZEN_RATIO, min_trusted=MIN_TRUSTED)
        self.floats, self.ints = self.settings

    def bind_kernel_groups(self) -> None:
        """Group the buffers for the compiled calls (again whenever one is re-pointed).

        The groups are :mod:`~fieldseek.experiment.step_kernels`' named tuples;
        ``observe_fields`` and ``move_fields`` are their fields in the order of
        ``observe_entry`` and ``move_entry``.
        """
        self.team = sk.Team(self.positions, self.offsets, self.active)
        self.health_buffers = self.health.kernel_buffers()
        self.record = sk.Record(self.rec.table, self.rec.robots, *self.rec.log)
        self.observe_fields = sk.spread(self.team, self.sensors, self.belief,
                                        self.health_buffers, self.visited_buffers, self.record,
                                        self.settings)
        self.move_fields = sk.spread(self.team, self.belief, (self.rec.table,), self.settings)

    def _planning_context(self) -> PlanningContext:
        sc, robots = self.sc, self.sc.robots
        limit = sc.planner.source_limit
        return PlanningContext(grid=sc.grid, speed=robots.speed, dt=sc.field.dt,
                               margin=robots.formation_radius,
                               start=np.asarray(robots.start, dtype=np.float64),
                               scope_width=2.0 * robots.formation_radius,
                               source_limit=limit if limit > 0 else None,
                               advection=np.asarray(sc.field.advection, dtype=np.float64))

    def _observe(self, k: int) -> Observation:
        """Sense, update the filter and the map, mark Γ, record step k; return the observation."""
        self.sensor_rng.standard_normal(out=self.normals)
        if self.uniforms.size:
            self.sensor_rng.random(out=self.uniforms)
        if self.fault_draws.size:
            self.fault_rng.random(out=self.fault_draws)
        rec, state = self.rec, self.map_state
        sk.observe_entry(self.truth, state.mean, k, *self.observe_fields)
        row = rec.table[k]
        if not self.paper_fast_path:
            state = self.map_state = self.mapper.update(state, self._readings(k), self.map_ctx)
            sk.error_row_kernel(self.truth, state.mean, row)
            row[sk.DIFFUSION] = state.diffusion
            row[sk.ADVECTION_X], row[sk.ADVECTION_Y] = state.advection
            if self._expected_at(k):
                self._record_expected(k)
            check_map_outputs(self.mapper, k, row[sk.DIFFUSION],
                              row[sk.ADVECTION_X : sk.ADVECTION_Y + 1],
                              state.std if k in self.snapshot_set else None)
        self._check_finite(k, row)
        if k in self.snapshot_set:
            rec.snapshot(self.truth, state.mean, state.std if self.with_std else None)
        return Observation(step=k, centre=row[sk.CENTRE_X : sk.CENTRE_Y + 1].copy(),
                           value=float(self.kf_mean[0]), gradient=self.kf_mean[1:3].copy(),
                           gradient_cov=self.kf_cov[1:3, 1:3].copy(), visited=self.visited,
                           map=state, value_std=float(row[sk.VALUE_STD]))

    def _expected_interval(self) -> int:
        """Every how many steps the expected error is computed (0: at snapshots only).

        ``planner.confidence`` reads it every step; otherwise ``run.expected_error_every``
        (default 0). A mapper without σ never computes it (its column stays NaN).
        """
        if not self.with_std:
            return -1
        if self.sc.planner.confidence > 0.0:
            return 1
        return self.sc.run.expected_error_every

    def _expected_at(self, k: int) -> bool:
        """Whether step ``k`` computes the σ-based expected error.

        At every snapshot, every ``expected_every`` steps when that is positive, and at the
        last step (:meth:`result`); computing it reads the mapper's σ, which a mapper may
        compute only when asked (``plume``: ~30% of its step at 100², half at 400²).
        """
        every = self.expected_every
        if every < 0:
            return False
        return k in self.snapshot_set or (every > 0 and k % every == 0)

    def _record_expected(self, k: int) -> None:
        """Write the map's expected normalised e_M of step ``k`` into its row."""
        state = self.map_state
        self.rec.table[k, sk.EXPECTED_ERROR] = sk.expected_error(
            state.mean, *expected_error_terms(state))

    def _readings(self, k: int) -> Readings:
        """The readings of step ``k`` by the reporting robots, as a mapper takes them."""
        act = self.active
        row = self.rec.table[k]
        sensors = None
        if self.per_robot == 1:
            where, values = self.positions[act], self.readings[act]
        else:  # a camera: every node a reporting robot's patch holds
            slots = np.repeat(act, self.per_robot) & ~np.isnan(self.sensed_at[:, 0])
            where, values = self.sensed_at[slots], self.readings[slots]
            sensors = self.positions[act]
        return Readings(step=k, positions=where, values=values,
                        noise_std=self.map_ctx.noise_std,
                        centre=row[sk.CENTRE_X : sk.CENTRE_Y + 1].copy(),
                        filter_mean=self.kf_mean.copy(), declared=self.declared,
                        oracle=self.truth if self.wants_oracle else None, sensors=sensors)

    def _check_finite(self, k: int, row: FloatArray) -> None:
        """Stop with one line when the truth or the map is no longer finite.

        The row's sums run over every node, so a NaN or inf anywhere shows in them: no extra
        pass over the grid.
        """
        if math.isfinite(row[sk.VALUE_TRUE]) and math.isfinite(row[sk.MAPPING_ERROR]):
            return
        f = self.sc.field
        with np.errstate(over="ignore", invalid="ignore"):
            mass = float(np.abs(self.truth).sum())
        if not math.isfinite(mass):
            raise EpisodeError(
                f"the true field became non-finite at step {k} (field.diffusion = "
                f"{f.diffusion:g}, field.advection = {list(f.advection)}, field.dt = "
                f"{f.dt:g}): its values overflowed")
        raise EpisodeError(f"mapper {self.mapper.name!r} produced a non-finite map at step {k}")

    def _move(self, k: int, velocity: FloatArray) -> None:
        """Move the team by the planner's command, predict the filter, step both fields."""
        v = velocity
        if not (isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == (2,)):
            v = np.asarray(v, dtype=np.float64)
            if v.shape != (2,):
                raise ValueError(f"planner {self.planner.name!r} returned a velocity of shape "
                                 f"{v.shape} at step {k}; expected shape (2,)")
        if not (math.isfinite(v[0]) and math.isfinite(v[1])):
            raise ValueError(f"planner {self.planner.name!r} returned a non-finite velocity "
                             f"{v.tolist()} at step {k}")
        speed, limit = math.hypot(v[0], v[1]), self.ctx.speed
        if speed > limit * (1.0 + SPEED_TOLERANCE):
            v = v * (limit / speed)  # a new array: the planner's is not modified
            self.speed_clamps += 1
        sk.move_entry(v, k, *self.move_fields)
        self._advance_fields()

    def _advance_fields(self) -> None:
        """One PDE step of the truth, and the mapper's forecast across the step."""
        self._advance_truth()
        if self.paper_fast_path:
            st = self.map_state
            st.mean, st.spare = st.stepper.advance_into(st.mean, st.spare)
        else:
            self.map_state = self.mapper.forecast(self.map_state, self.map_ctx)

    def _advance_truth(self) -> None:
        """One PDE step of the true field (ping-pong between its two buffers)."""
        self.truth, self.spare_truth = self.truth_stepper.advance_into(self.truth,
                                                                       self.spare_truth)

    def _fail_robot_if_due(self, k: int) -> None:
        step = self.sc.robots.failure_step
        if step > 0 and k == step and self.active.sum() > 3:
            self.active[-1] = False
            alive = self.positions[self.active]
            self.offsets[self.active] = reform_offsets(alive, self.sc.robots.formation_radius)

    def run(self, progress: ProgressCallback | None) -> int:
        """Run the loop; return the last step index K reached."""
        plan_state = self.planner.init(self.ctx, self.planner_rng)
        for k in range(self.budget + 1):
            self._fail_robot_if_due(k)
            obs = self._observe(k)
            plan_state, cmd = self._plan(plan_state, obs)
            self.rec.mode[k] = cmd.mode
            if cmd.destination is not None or cmd.source is not None:
                self.events.append((k, cmd))
                if cmd.source is not None:
                    self.declared = np.vstack([self.declared, cmd.source.position[None]])
            if k == self.budget:
                return k
            if self._confident(k):
                return k
            if cmd.done:
                why = cmd.reason or f"planner {self.planner.name!r} said done ({cmd.mode})"
                self.end_reason = f"{why}, at step {k} of {self.budget}"
                return k
            self._move(k, cmd.velocity)
            if progress is not None:
                progress(k + 1, self.budget)
        return self.budget

    def _confident(self, k: int) -> bool:
        """``planner.confidence`` reached: the map's expected normalised e_M is below it."""
        threshold = self.sc.planner.confidence
        expected = self.rec.table[k, sk.EXPECTED_ERROR]
        if threshold <= 0.0 or not expected <= threshold:  # NaN (no σ) never ends a run
            return False
        self.confidence_step = k
        self.end_reason = (f"the map is confident: expected normalised e_M {expected:.3g} <= "
                           f"planner.confidence = {threshold:g}, at step {k} of {self.budget}")
        return True

    def _plan(self, plan_state: object, obs: Observation) -> tuple[object, Command]:
        """One planner step, with its protocol checked (a pair ``(state, Command)``)."""
        out = self.planner.step(plan_state, obs, self.ctx, self.planner_rng)
        if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[1], Command)):
            raise EpisodeError(
                f"planner {self.planner.name!r} returned {type(out).__name__} at step "
                f"{obs.step}; Planner.step must return a pair (state, Command) "
                "(see fieldseek.planning.base.Planner)")
        return out

    def result(self, strategy: str, seed: int, last: int, wall: float) -> EpisodeResult:
        """Package the recorded arrays, truncated to steps 0..last."""
        rec, sc, state = self.rec, self.sc, self.map_state
        n = last + 1
        if self.paper_fast_path:  # constant parameters: written once, not every step
            rec.table[:n, sk.DIFFUSION] = state.diffusion
            rec.table[:n, sk.ADVECTION_X : sk.ADVECTION_Y + 1] = state.advection
        if self.expected_every >= 0 and math.isnan(rec.table[last, sk.EXPECTED_ERROR]):
            self._record_expected(last)  # the state is still the one observed at ``last``
        std = state.std if self.with_std else None
        if not self.paper_fast_path:
            check_map_outputs(self.mapper, last, state.diffusion, state.advection, std)
        if rec.snapshot_marks[rec.snapshots_taken - 1] != last:
            rec.snapshot(self.truth, state.mean, std)
            marks = [*rec.snapshot_marks[: rec.snapshots_taken - 1], last]
        else:
            marks = rec.snapshot_marks[: rec.snapshots_taken]
        t = rec.snapshots_taken
        true_pos, true_vel = _true_source_motion(sc)
        dests = [(k, c.destination) for k, c in self.events if c.destination is not None]
        found = [c.source for _, c in self.events if c.source is not None]
        col, pair = rec.column, rec.pair
        return EpisodeResult(
            scenario=sc.name, strategy=strategy, seed=seed, dt=sc.field.dt, grid=sc.grid,
            mapping_error=col(sk.MAPPING_ERROR, n), normalized_error=col(sk.NORMALIZED_ERROR, n),
            rmse=col(sk.RMSE, n), center=pair(sk.CENTRE_X, n), robots=rec.robots[:n],
            mode=rec.mode[:n].astype(str), value_estimate=col(sk.VALUE, n),
            value_true=col(sk.VALUE_TRUE, n), gradient_estimate=pair(sk.GRAD_X, n),
            gradient_true=pair(sk.GRAD_TRUE_X, n), coverage=col(sk.COVERAGE, n),
            value_std=col(sk.VALUE_STD, n), gradient_std=pair(sk.GRAD_STD_X, n),
            destinations=np.array([d for _, d in dests], dtype=np.float64).reshape(-1, 2),
            destination_steps=np.array([k for k, _ in dests], dtype=np.int64),
            sources_found=np.array([s.position for s in found], dtype=np.float64).reshape(-1, 2),
            source_steps=np.array([s.step for s in found], dtype=np.int64),
            source_values=np.array([s.value for s in found], dtype=np.float64),
            true_sources=true_pos, true_source_velocity=true_vel,
            snapshot_steps=np.array(marks, dtype=np.int64),
            truth_snapshots=rec.truth_snapshots.first(t),  # views: the recorder is dropped
            estimate_snapshots=rec.estimate_snapshots.first(t),
            wall_seconds=wall, scenario_tree=sc.raw,
            estimation_method=self.mapper.name,
            std_snapshots=None if rec.std_snapshots is None else rec.std_snapshots.first(t),
            diffusion_estimate=col(sk.DIFFUSION, n),
            advection_estimate=pair(sk.ADVECTION_X, n),
            source_estimates=np.asarray(state.sources, dtype=np.float64).reshape(-1, 2),
            speed_clamps=self.speed_clamps, end_reason=self.end_reason,
            expected_error=col(sk.EXPECTED_ERROR, n), confidence_step=self.confidence_step,
            rejected_readings=rec.table[:n, sk.REJECTED].astype(np.int64),
            readings=rec.log.logged(n, self.per_robot, sc.field.dt, sc.robots.noise_std),
            excluded_robots=self.health.excluded_step.copy(),
            final_truth=self.truth.copy(), final_estimate=np.array(state.mean, np.float64),
            final_std=None if std is None else np.array(std, np.float64))
