"""The runner's fused step kernels against the readable path of public component functions.

``readable_episode`` below is DESIGN.md §1 spelt out with the components' public API, one
call per box of the diagram. The runner must produce the same episode through its two
compiled calls per step (``fieldseek.experiment.step_kernels``).
"""

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation import kalman
from fieldseek.estimation.paper.fill import ViewScopeFill, overwrite_nodes_kernel
from fieldseek.experiment.metrics import mapping_errors
from fieldseek.experiment.runner import MIN_FILTER_NOISE_STD
from fieldseek.field.grid import polygon_mask, sample_bilinear
from fieldseek.field.pde import make_stepper
from fieldseek.planning.base import Observation, PlanningContext
from fieldseek.planning.visited import VisitedMap
from fieldseek.robots.dynamics import FirstOrderDynamics
from fieldseek.robots.faults import SensorFaults
from fieldseek.robots.formation import FormationController, formation_offsets, reform_offsets
from fieldseek.robots.sensor_health import SensorHealth
from fieldseek.robots.sensors import SensorModel, camera_patch
from fieldseek.truth import initial_field, make_truth_stepper


def _context(sc: fs.Scenario) -> PlanningContext:
    r = sc.robots
    limit = sc.planner.source_limit
    return PlanningContext(grid=sc.grid, speed=r.speed, dt=sc.field.dt,
                           margin=r.formation_radius, start=np.asarray(r.start, float),
                           scope_width=2.0 * r.formation_radius,
                           source_limit=limit if limit > 0 else None,
                           advection=np.asarray(sc.field.advection, float))


def readable_episode(sc: fs.Scenario, strategy: str, seed: int) -> dict[str, np.ndarray]:
    """One episode composed of public functions; returns the recorded arrays."""
    grid, r, f = sc.grid, sc.robots, sc.field
    sensor_seq, planner_seq, _, fault_seq = np.random.SeedSequence(seed).spawn(4)
    sensor_rng, planner_rng = np.random.default_rng(sensor_seq), np.random.default_rng(planner_seq)
    fault_rng = np.random.default_rng(fault_seq)
    truth, estimate = initial_field(sc), np.zeros(grid.shape)
    truth_stepper = make_truth_stepper(sc)
    estimate_stepper = make_stepper(grid, f.diffusion, f.advection, f.dt, sc.domain.boundary,
                                    f.scheme)
    offsets = formation_offsets(r.count, r.formation_radius)
    positions = np.asarray(r.start, float) + offsets
    active = np.ones(r.count, dtype=bool)
    faults = SensorFaults(r.outlier_rate, r.outlier_scale, r.stuck_step, r.burst_dropout,
                          r.burst_length)
    sensor = SensorModel(r.noise_std, r.sensing, r.footprint_half_width, r.dropout,
                         r.camera_half_width, faults)
    camera = r.sensing == "camera"
    kf = kalman.CooperativeKF(measurement_std=max(r.noise_std, MIN_FILTER_NOISE_STD),
                              footprint_variance=sensor.footprint_variance(grid.spacing),
                              model_error=kalman.CAMERA_MODEL_ERROR if camera else 0.0)
    per = sensor.slots_per_robot(grid.spacing)
    fault_state, health = sensor.fault_state(grid.spacing), SensorHealth(r.count, per, r.noise_std)
    fill, visited = ViewScopeFill(sc.estimation.mapper.fill), VisitedMap(grid)
    controller = FormationController(r.formation_gain, r.speed * r.max_speed_ratio)
    dynamics = FirstOrderDynamics(r.speed * r.max_speed_ratio)
    planner = sc.with_overrides({"planner.strategy": strategy}).planner.planner
    ctx = _context(sc)
    state = kalman.init(kf, positions.mean(axis=0))
    plan_state = planner.init(ctx, planner_rng)
    out: dict[str, list] = {"mapping_error": [], "center": [], "robots": [], "mode": [],
                            "value_estimate": [], "gradient_std": [], "value_true": [],
                            "coverage": [], "rejected_readings": []}
    for k in range(r_steps := sc.run.steps + 1):
        if k == r.failure_step and r.failure_step > 0:
            active[-1] = False
            offsets[active] = reform_offsets(positions[active], r.formation_radius)
        readings = sensor.read(truth, grid, positions, sensor_rng, active=active, step=k,
                               fault_rng=fault_rng, state=fault_state)
        sensed_at = sensor.reading_positions(grid, positions)
        alive = positions[active]
        centre = alive.sum(axis=0) / len(alive)
        health.check(readings, positions, active, state.mean, state.centre, k)
        state = kalman.update(state, kf, centre, sensed_at, readings)
        readings[state.rejected_mask] = np.nan  # rejected: missing for the fill too
        health.remember(state.mean, state.centre, positions, readings)
        gamma = polygon_mask(grid, alive)
        visited.mark_mask(*gamma)
        if camera:
            side = int(round(np.sqrt(per)))
            origins = camera_patch(truth, grid, positions, r.camera_half_width)[2]
            for i in range(r.count):
                seen = ~np.isnan(readings[i * per : (i + 1) * per]).reshape(side, side)
                visited.mark_mask(int(origins[i, 0]), int(origins[i, 1]), seen)
            corners = np.full(len(alive), np.nan)
        else:
            corners = readings[active]
        fill.apply(estimate, grid, alive, corners, state.mean, centre, truth, gamma)
        if camera:
            overwrite_nodes_kernel(estimate, sensed_at, readings, grid.spacing)
        out["mapping_error"].append(mapping_errors(truth, estimate)[0])
        out["center"].append(centre)
        out["robots"].append(positions.copy())
        out["value_estimate"].append(state.value)
        out["gradient_std"].append(np.sqrt(np.diag(state.gradient_cov)))
        out["value_true"].append(sample_bilinear(truth, grid, centre[None])[0])
        out["coverage"].append(visited.fraction)
        out["rejected_readings"].append(state.rejected)
        obs = Observation(k, centre.copy(), state.value, state.gradient, state.gradient_cov,
                          visited)
        plan_state, cmd = planner.step(plan_state, obs, ctx, planner_rng)
        out["mode"].append(cmd.mode)
        if k == r_steps - 1 or cmd.done:
            break
        u = controller.control(positions, offsets, cmd.velocity, slots_centre=centre)
        positions = dynamics.step(positions, u, f.dt, grid, active)
        moved = positions[active].sum(axis=0) / active.sum() - centre
        state = kalman.predict(state, kf, moved, f.dt, f.diffusion, np.asarray(f.advection))
        truth_stepper.advance(truth)
        estimate_stepper.advance(estimate)
    out["excluded_robots"] = list(health.excluded_step)
    return {key: np.asarray(v) for key, v in out.items()}


CASES = [
    ("proposed", {}),
    ("lawnmower", {"field.advection": [0.1, 0.05]}),
    ("random", {"robots.dropout": 0.2, "robots.failure_step": 30}),
    ("proposed", {"robots.sensing": "footprint", "robots.footprint_half_width": 2.0}),
    ("proposed", {"estimation.paper.fill": "interpolate", "robots.dropout": 0.3}),
    ("random", {"estimation.paper.fill": "truth", "domain.boundary": "neumann"}),
    ("gradient", {"robots.count": 6, "field.dt": 4.0}),  # 6 robots; dt needs substeps
    ("proposed", {"field.sources": [  # an emitting source: the truth has a source term
        {"position": [15.0, 18.0], "amplitude": 4.0, "width": 5.0, "emission": 0.5},
        {"position": [38.0, 36.0], "amplitude": 8.0, "width": 5.0}]}),
    # spacing != 1 on a non-square grid, footprint sensing and outflow walls in a wind
    ("proposed", {"domain.size": [66, 57], "domain.spacing": 0.8, "robots.sensing": "footprint",
                  "robots.footprint_half_width": 1.5, "domain.boundary": "outflow",
                  "field.advection": [0.1, -0.05]}),
    # Sensors as they are in the field (issue 14).
    ("proposed", {"robots.sensing": "camera", "robots.camera_half_width": 3.0}),
    ("random", {"robots.sensing": "camera", "robots.camera_half_width": 2.0,
                "robots.dropout": 0.2, "estimation.paper.fill": "interpolate",
                "robots.failure_step": 30}),
    ("proposed", {"robots.outlier_rate": 0.1, "robots.dropout": 0.1}),
    ("proposed", {"robots.stuck_step": 20, "robots.burst_dropout": 0.2,
                  "robots.burst_length": 5.0}),
    ("lawnmower", {"robots.sensing": "camera", "robots.camera_half_width": 1.5,
                   "robots.outlier_rate": 0.05, "robots.stuck_step": 10,
                   "robots.burst_dropout": 0.1}),
]


@pytest.mark.parametrize(("strategy", "overrides"), CASES)
def test_fused_episode_equals_readable_path(small_scenario: fs.Scenario, strategy: str,
                                           overrides: dict) -> None:
    sc = small_scenario.with_overrides(overrides) if overrides else small_scenario
    ref = readable_episode(sc, strategy, seed=3)
    res = fs.run_episode(sc, strategy=strategy, seed=3)
    assert res.mode.tolist() == ref["mode"].tolist()
    for key in ("mapping_error", "center", "robots", "value_estimate", "gradient_std",
                "coverage"):
        np.testing.assert_allclose(getattr(res, key), ref[key], rtol=1e-12, atol=1e-12,
                                   err_msg=key)
    # The runner's true value is the bilinear sample at the centre, as here.
    np.testing.assert_allclose(res.value_true, ref["value_true"], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(res.rejected_readings, ref["rejected_readings"])
    np.testing.assert_array_equal(res.excluded_robots, ref["excluded_robots"])
    if "robots.outlier_rate" in overrides:
        assert res.rejected_readings.sum() > 0  # the case exercises the gate
    if "robots.stuck_step" in overrides:
        assert res.excluded_robots[0] > overrides["robots.stuck_step"]  # and the detector


def test_failed_robot_does_not_drag_the_formation() -> None:
    # After a robot stops, the survivors' slots are about their own centre: the centre keeps
    # moving at the commanded speed instead of being pulled back toward the stopped robot.
    sc = fs.load_scenario("paper").with_overrides({"robots.failure_step": 40})
    res = fs.run_episode(sc, strategy="lawnmower", seed=0, steps=120)
    speed = np.linalg.norm(np.diff(res.center, axis=0), axis=1) / sc.field.dt
    assert np.all(speed[45:] > 0.95 * sc.robots.speed)


def test_expected_error_counts_unfound_sources_by_their_expected_mass():
    from dataclasses import dataclass

    from fieldseek.estimation.mapper import expected_error_terms
    from fieldseek.experiment.step_kernels import expected_error

    rng = np.random.default_rng(5)
    mean = rng.uniform(0.0, 2.0, (8, 7))
    model_sd = rng.uniform(0.0, 0.1, (8, 7))
    hidden_sd = rng.uniform(0.0, 0.3, (8, 7))
    hidden_mean = 0.2 * hidden_sd

    @dataclass
    class State:
        mean: np.ndarray
        std: np.ndarray
        unseen_std: np.ndarray
        unseen_expected: np.ndarray

    sd, missing = expected_error_terms(State(mean, np.hypot(model_sd, hidden_sd), hidden_sd,
                                             hidden_mean))
    np.testing.assert_allclose(sd, model_sd, atol=1e-12)
    assert missing == pytest.approx(hidden_mean.sum())
    want = (np.sqrt(2.0 / np.pi) * model_sd.sum() + hidden_mean.sum()) / np.abs(mean).sum()
    assert expected_error(mean, sd, missing) == pytest.approx(want)
    # Without the split it is the Gaussian √(2/π) Σσ / Σ|ẑ| of the whole σ.
    whole = np.hypot(model_sd, hidden_sd)
    assert expected_error(mean, whole) == pytest.approx(
        np.sqrt(2.0 / np.pi) * whole.sum() / np.abs(mean).sum())
    assert np.isnan(expected_error(np.zeros((8, 7)), sd, missing))


def test_each_entry_takes_its_groups_fields_in_the_order_spread_lays_them_out():
    # Python calls the kernels through their entries with ``*spread(groups)``: a field out of
    # place would hand a kernel another buffer of the same type without any error.
    import inspect

    from fieldseek.experiment import step_kernels as sk
    from fieldseek.experiment.session import robots_move_entry
    from fieldseek.planning.visited import VisitedBuffers
    from fieldseek.robots.sensor_health import HealthBuffers

    def after(entry, per_call):
        return list(inspect.signature(entry.py_func).parameters)[per_call:]

    def fields(*groups):
        return [name for group in groups for name in group._fields]

    assert after(sk.observe_entry, 3) == fields(sk.Team, sk.SensorBuffers, sk.FilterBuffers,
                                                HealthBuffers, VisitedBuffers, sk.Record,
                                                sk.KernelSettings)
    move = [*fields(sk.Team, sk.FilterBuffers), "table", *fields(sk.KernelSettings)]
    assert after(sk.move_entry, 2) == move
    assert after(robots_move_entry, 3) == move
