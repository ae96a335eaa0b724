"""The cooperative filter's innovation gate and the camera-fed update."""

from __future__ import annotations

import numpy as np

from fieldseek.estimation import CooperativeKF, init, predict, update
from fieldseek.estimation.kalman import CAMERA_MODEL_ERROR, GATE_SIGMAS
from fieldseek.field.grid import Grid
from fieldseek.robots import formation_offsets
from fieldseek.robots.sensors import SensorModel

NOISE = 0.05
CROSS = formation_offsets(4, 3.0)
COEF = (2.0, 0.1, -0.3, 0.05, 0.02, -0.08)  # z = c + g·p + ½ pᵀHp, H = [[.05,.02],[.02,-.08]]


def quadratic(p: np.ndarray) -> np.ndarray:
    c, gx, gy, hxx, hxy, hyy = COEF
    x, y = p[:, 0], p[:, 1]
    return c + gx * x + gy * y + 0.5 * (hxx * x * x + 2 * hxy * x * y + hyy * y * y)


def truth_at(p: np.ndarray) -> np.ndarray:
    """[z, z_x, z_y, z_xx, z_xy, z_yy] of the quadratic at point p."""
    c, gx, gy, hxx, hxy, hyy = COEF
    h = np.array([[hxx, hxy], [hxy, hyy]])
    return np.array([quadratic(p[None])[0], *(np.array([gx, gy]) + h @ p), hxx, hxy, hyy])


def centre(k: int) -> np.ndarray:
    return np.array([40.0, 40.0]) + 10.0 * np.array([np.cos(0.1 * k), np.sin(0.1 * k)])


def run(params: CooperativeKF, steps: int, rng: np.random.Generator,
        spike: tuple[int, int, float] | None = None) -> tuple[int, int, list]:
    """Clean readings along a circle; returns (rejected, readings, states)."""
    state, rejected, total, states = init(params, centre(0)), 0, 0, []
    for k in range(steps):
        c = centre(k)
        z = quadratic(c + CROSS) + NOISE * rng.standard_normal(4)
        if spike is not None and k == spike[0]:
            z[spike[1]] += spike[2]
        state = update(state, params, c, c + CROSS, z)
        rejected, total = rejected + state.rejected, total + 4
        states.append(state)
        state = predict(state, params, centre(k + 1) - c, 1.0, 0.0, np.zeros(2))
    return rejected, total, states


def test_the_gates_false_rejection_rate_on_clean_data_is_its_nominal_one():
    # A 2σ gate, where false rejections are frequent enough to count: a consistent filter
    # (exact model: a static quadratic, almost no process noise) rejects a Gaussian
    # innovation beyond 2σ with probability 4.55 %, tested against S = hᵀPh + R.
    params = CooperativeKF(NOISE, process_std_value=1e-6, process_std_gradient=1e-6,
                           process_std_hessian=1e-6, gate_sigmas=2.0)
    rejected, total, _ = run(params, 3000, np.random.default_rng(0))
    rate = rejected / total
    assert abs(rate - 0.0455) < 4 * np.sqrt(0.0455 / total), rate
    # and the shipped gate rejects nothing on the same clean data, nor with the default noise
    assert run(CooperativeKF(NOISE, process_std_value=1e-6, process_std_gradient=1e-6,
                             process_std_hessian=1e-6), 3000, np.random.default_rng(0))[0] == 0
    assert run(CooperativeKF(NOISE), 3000, np.random.default_rng(0))[0] == 0
    assert GATE_SIGMAS >= 5.0


def test_a_spike_is_rejected_and_leaves_the_belief_as_if_it_had_not_been_read():
    params = CooperativeKF(NOISE)
    _, _, clean = run(params, 60, np.random.default_rng(1))
    _, _, spiked = run(params, 60, np.random.default_rng(1), spike=(40, 2, 50 * NOISE))
    assert spiked[40].rejected == 1 and spiked[40].rejected_mask.tolist() == [0, 0, 1, 0]
    # the same as an update with the reading missing
    rng = np.random.default_rng(1)
    state = init(params, centre(0))
    for k in range(41):
        c = centre(k)
        z = quadratic(c + CROSS) + NOISE * rng.standard_normal(4)
        if k == 40:
            z[2] = np.nan
        state = update(state, params, c, c + CROSS, z)
        if k < 40:
            state = predict(state, params, centre(k + 1) - c, 1.0, 0.0, np.zeros(2))
    np.testing.assert_allclose(spiked[40].mean, state.mean, rtol=0, atol=1e-14)
    assert not np.allclose(clean[40].mean, spiked[40].mean, atol=0)  # it did read less
    # without a gate the spike drags the value estimate by far more than its noise
    ungated = run(CooperativeKF(NOISE, gate_sigmas=np.inf), 60, np.random.default_rng(1),
                  spike=(40, 2, 50 * NOISE))[2]
    bad = abs(ungated[40].mean[0] - truth_at(centre(40))[0])
    good = abs(spiked[40].mean[0] - truth_at(centre(40))[0])
    assert bad > 2 * NOISE and bad > 10 * good
    assert good < 3 * spiked[40].value_std


def test_a_belief_that_is_off_is_not_locked_out_by_its_own_gate():
    params = CooperativeKF(NOISE, prior_std_value=0.01, prior_std_gradient=1e-3,
                           prior_std_hessian=1e-3)
    c = centre(0)
    state = init(params, c, value=50.0)  # confidently wrong: every reading is 1000σ out
    z = quadratic(c + CROSS)
    after = update(state, params, c, c + CROSS, z)
    assert after.rejected == 0 and after.readings_used == 4
    assert abs(after.mean[0] - 50.0) > 1.0  # it moved toward the readings


def test_one_camera_patch_gives_the_gradient_and_hessian_of_a_quadratic():
    grid = Grid(80, 80, 1.0)
    x, y = grid.coordinates()
    pts = np.stack(np.meshgrid(x, y, indexing="ij"), axis=-1).reshape(-1, 2)
    field = quadratic(pts).reshape(grid.shape)
    robot = np.array([[41.3, 38.6]])
    r_c = np.array([40.0, 40.0])  # the centre the filter expands about, off the robot
    sensor = SensorModel(0.0, "camera", camera_half_width=3.0)
    readings = sensor.read(field, grid, robot, np.random.default_rng(0),
                           state=sensor.fault_state(1.0))
    nodes = sensor.reading_positions(grid, robot)
    params = CooperativeKF(NOISE, min_readings=1, model_error=CAMERA_MODEL_ERROR)
    state = update(init(params, r_c), params, r_c, nodes, readings)  # one robot, one step
    truth = truth_at(r_c)
    np.testing.assert_allclose(state.mean, truth, atol=5e-3)
    assert np.all(np.abs(state.mean - truth) < 4 * np.sqrt(np.diag(state.cov)))
    assert state.rejected == 0 and state.readings_used == np.isfinite(readings).sum() == 36  # 6 x 6
