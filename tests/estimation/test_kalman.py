"""Tests of the cooperative Kalman filter against analytic truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from fieldseek.estimation import STATE_DIM, CooperativeKF, init, predict, recentre, update
from fieldseek.field.grid import Grid, sample_bilinear
from fieldseek.robots import (
    FirstOrderDynamics,
    FormationController,
    formation_offsets,
    measure,
    reform_offsets,
)

NOISE = 0.05
RADIUS = 3.0
SPEED = 1.0
DT = 1.0
THETA = 0.1
SOURCES = np.array([[20.0, 30.0], [80.0, 70.0]])
AMPLITUDE = 10.0
WIDTH = 8.0
GRID = Grid(100, 100, 1.0)
MIN_GRADIENT = 0.05  # |∇z| below this counts as "tiny" for the angle statistic
CROSS = formation_offsets(4, RADIUS)
SNAPSHOT_GRADIENT_STD = NOISE / (RADIUS * np.sqrt(2.0))  # one step's difference quotient
# a static field needs little process noise: the filter may then average many steps
STATIC_KF = CooperativeKF(NOISE, process_std_value=1e-4, process_std_gradient=1e-4,
                          process_std_hessian=1e-4)


# ---------------------------------------------------------------- analytic paper truth
def plume_field(t: float) -> np.ndarray:
    """Two diffusing Gaussians (free-space solution of z_t = θ∇²z), on GRID."""
    x, y = GRID.coordinates()
    s2 = WIDTH**2 + 2.0 * THETA * t
    z = np.zeros(GRID.shape)
    for sx, sy in SOURCES:
        r2 = (x[:, None] - sx) ** 2 + (y[None, :] - sy) ** 2
        z += AMPLITUDE * WIDTH**2 / s2 * np.exp(-r2 / (2.0 * s2))
    return z


def plume_gradient(p: np.ndarray, t: float) -> np.ndarray:
    s2 = WIDTH**2 + 2.0 * THETA * t
    g = np.zeros(2)
    for s in SOURCES:
        d = p - s
        g -= d / s2 * AMPLITUDE * WIDTH**2 / s2 * np.exp(-(d @ d) / (2.0 * s2))
    return g


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def run_paper_path(waypoints, seed=0, dropout=0.0, lose_robot_at=None, max_steps=400):
    """Drive the cross along waypoints through the plumes; record estimate vs truth."""
    rng = np.random.default_rng(seed)
    params = CooperativeKF(NOISE)
    ctl, dyn = FormationController(0.5, 2.0 * SPEED), FirstOrderDynamics(2.0 * SPEED)
    offsets = CROSS.copy()
    pos = np.asarray(waypoints[0], float) + offsets
    active = np.ones(len(pos), bool)
    state = init(params, pos.mean(axis=0))
    rec, target = [], 1
    for k in range(max_steps):
        if k == lose_robot_at:
            active[1] = False
            offsets = np.zeros_like(offsets)
            offsets[active] = reform_offsets(pos[active], RADIUS)
        z = plume_field(k * DT)
        readings = measure(z, GRID, pos, NOISE, rng, active=active, dropout=dropout)
        centre = pos[active].mean(axis=0)
        state = update(state, params, centre, pos, readings)
        truth = sample_bilinear(z, GRID, centre[None])[0]
        rec.append((state.value - truth, plume_gradient(centre, k * DT), state.gradient))
        if target >= len(waypoints):
            break
        to = np.asarray(waypoints[target], float) - centre
        dist = np.linalg.norm(to)
        if dist < SPEED * DT:
            target += 1
        vel = to / max(dist, SPEED * DT) * SPEED
        new = pos.copy()
        new[active] = dyn.step(pos[active], ctl.control(pos[active], offsets[active], vel),
                               DT, GRID)
        state = predict(state, params, new[active].mean(axis=0) - centre, DT, THETA, np.zeros(2))
        pos = new
    return rec


def summarise(rec, warmup=10, label=""):
    """(median gradient angle error °, median |value error|, RMS value error); printed."""
    value_err = np.array([r[0] for r in rec[warmup:]])
    angles = [angle_deg(g, e) for _, g, e in rec[warmup:] if np.linalg.norm(g) > MIN_GRADIENT]
    out = (float(np.median(angles)), float(np.median(np.abs(value_err))),
           float(np.sqrt(np.mean(value_err**2))))
    print(f"\n{label}: median angle {out[0]:.2f} deg over {len(angles)} steps, median |value "
          f"error| {out[1]:.4f}, RMS {out[2]:.4f} (noise_std {NOISE})")
    return out


AXIS_PATH = [(5.0, 30.0), (80.0, 30.0), (80.0, 95.0)]  # through both source centres
SLANTED_PATH = [(10.0, 10.0), (20.0, 30.0), (80.0, 70.0), (90.0, 90.0)]


def test_paper_scenario_axis_path_accuracy():
    median_angle, median_abs, rms = summarise(run_paper_path(AXIS_PATH), label="axis path")
    assert median_angle < 10.0
    assert median_abs < NOISE
    assert rms < NOISE


def test_paper_scenario_slanted_path_accuracy():
    # Slanted legs leave cross-track curvature poorly observed (see the kalman module
    # docstring): over seeds 0-9 the median |value error| is 0.030-0.047, the RMS 0.055-0.066.
    median_angle, median_abs, rms = summarise(run_paper_path(SLANTED_PATH), label="slanted path")
    assert median_angle < 10.0
    assert median_abs < 1.25 * NOISE
    assert rms < 2.0 * NOISE


def test_dropout_keeps_errors_bounded():
    median_angle, median_abs, rms = summarise(run_paper_path(AXIS_PATH, seed=3, dropout=0.3),
                                              label="dropout 0.3")
    assert median_angle < 10.0
    assert median_abs < NOISE
    assert rms < 2.0 * NOISE


def test_robot_loss_reforms_and_keeps_errors_bounded():
    rec = run_paper_path(AXIS_PATH, seed=3, dropout=0.1, lose_robot_at=40)
    median_angle, median_abs, rms = summarise(rec, label="robot loss at 40 + dropout 0.1")
    assert median_angle < 10.0
    assert median_abs < NOISE
    assert rms < 2.0 * NOISE


def test_robot_loss_with_heavy_dropout_does_not_raise():
    # three robots, 30 % dropout: two steps in three are predict-only
    median_angle, _, rms = summarise(run_paper_path(AXIS_PATH, seed=3, dropout=0.3,
                                                    lose_robot_at=40),
                                     label="robot loss + dropout 0.3")
    assert median_angle < 10.0
    assert rms < 10.0 * NOISE


# ---------------------------------------------------------------- exact-model cases
def test_static_linear_field_gradient_converges():
    gx, gy, c0 = 0.3, -0.2, 1.5
    x, y = GRID.coordinates()
    truth = c0 + gx * x[:, None] + gy * y[None, :]
    params = STATIC_KF
    rng = np.random.default_rng(1)
    centre = np.array([50.0, 50.0])
    state = init(params, centre)
    pos = centre + CROSS
    for _ in range(200):
        state = update(state, params, centre, pos, measure(truth, GRID, pos, NOISE, rng))
        state = predict(state, params, np.zeros(2), DT, 0.0, np.zeros(2))
    err = state.gradient - [gx, gy]
    assert np.all(np.abs(err) < 4.0 * np.sqrt(np.diag(state.gradient_cov)))
    assert np.linalg.norm(err) < SNAPSHOT_GRADIENT_STD / 3.0


def quadratic(points, coef, t=0.0, theta=0.0, wind=(0.0, 0.0)):
    """z = c + gᵀr + ½rᵀHr advected by wind and diffused: an exact PDE solution."""
    c, gx, gy, hxx, hxy, hyy = coef
    r = np.atleast_2d(points) - np.asarray(wind) * t
    x, y = r[:, 0], r[:, 1]
    return c + gx * x + gy * y + 0.5 * (hxx * x * x + 2 * hxy * x * y + hyy * y * y) + theta * (
        hxx + hyy) * t


def expansion(coef, p, t, theta, wind):
    """True state [z, ∇z, H] at point p, time t."""
    c, gx, gy, hxx, hxy, hyy = coef
    r = p - np.asarray(wind) * t
    h = np.array([[hxx, hxy], [hxy, hyy]])
    g = np.array([gx, gy]) + h @ r
    return np.array([quadratic(p, coef, t, theta, wind)[0], g[0], g[1], hxx, hxy, hyy])


def circle_centre(k):
    return np.array([40.0, 40.0]) + 10.0 * np.array([np.cos(0.1 * k), np.sin(0.1 * k)])


def test_static_quadratic_field_converges():
    coef = (2.0, 0.1, -0.3, 0.05, 0.02, -0.08)
    params = STATIC_KF
    rng = np.random.default_rng(2)
    state = init(params, circle_centre(0))
    for k in range(150):
        c = circle_centre(k)
        pos = c + CROSS
        z = quadratic(pos, coef) + NOISE * rng.standard_normal(4)
        state = update(state, params, c, pos, z)
        state = predict(state, params, circle_centre(k + 1) - c, DT, 0.0, np.zeros(2))
    truth = expansion(coef, state.centre, 0.0, 0.0, (0.0, 0.0))
    err = state.mean - truth
    assert np.all(np.abs(err) < 4.0 * np.sqrt(np.diag(state.cov)))
    assert abs(err[0]) < NOISE / 2.0
    assert np.linalg.norm(err[1:3]) < SNAPSHOT_GRADIENT_STD / 3.0


def test_nees_consistent_when_model_exact():
    """Truth drawn from the prior, quadratic, advected and diffused: NEES ~ χ²(6)."""
    runs, steps = 100, 40
    theta, wind = 0.1, np.array([0.3, -0.2])
    params = CooperativeKF(NOISE, process_std_value=0.0, process_std_gradient=0.0,
                           process_std_hessian=0.0)
    prior = init(params, circle_centre(0))
    rng = np.random.default_rng(4)
    nees = np.zeros((runs, steps))
    for m in range(runs):
        coef_at_start = rng.normal(prior.mean, np.sqrt(np.diag(prior.cov)))
        # express the sampled expansion at circle_centre(0) as global coefficients
        c0 = circle_centre(0)
        h = np.array([[coef_at_start[3], coef_at_start[4]], [coef_at_start[4], coef_at_start[5]]])
        g = coef_at_start[1:3] - h @ c0
        c = coef_at_start[0] - coef_at_start[1:3] @ c0 + 0.5 * c0 @ h @ c0
        coef = (c, g[0], g[1], *coef_at_start[3:])
        state = prior
        for k in range(steps):
            centre = circle_centre(k)
            pos = centre + CROSS
            z = quadratic(pos, coef, k * DT, theta, wind) + NOISE * rng.standard_normal(4)
            state = update(state, params, centre, pos, z)
            err = state.mean - expansion(coef, centre, k * DT, theta, wind)
            nees[m, k] = err @ np.linalg.solve(state.cov, err)
            state = predict(state, params, circle_centre(k + 1) - centre, DT, theta, wind)
    mean_nees = nees.mean(axis=0)
    lo, hi = chi2.ppf([0.005, 0.995], STATE_DIM * runs) / runs
    inside = np.mean((mean_nees > lo) & (mean_nees < hi))
    print(f"\nNEES: mean {nees.mean():.3f} (dof {STATE_DIM}); per-step run-average in "
          f"[{mean_nees.min():.2f}, {mean_nees.max():.2f}], 99% bounds [{lo:.2f}, {hi:.2f}], "
          f"{inside:.0%} of steps inside")
    assert inside >= 0.95, (mean_nees.min(), mean_nees.max(), lo, hi)
    assert abs(nees.mean() - STATE_DIM) < 0.3


def test_value_bias_of_ignoring_hessian_is_removed():
    """Cross readings of a pure bowl: mean reading is z + R²/4 ∇²z; the filter must not be."""
    coef = (1.0, 0.0, 0.0, -0.15, 0.0, -0.15)
    params = CooperativeKF(NOISE)
    rng = np.random.default_rng(5)
    state = init(params, circle_centre(0))
    for k in range(100):
        c = circle_centre(k)
        pos = c + CROSS
        state = update(state, params, c, pos,
                       quadratic(pos, coef) + NOISE * rng.standard_normal(4))
        state = predict(state, params, circle_centre(k + 1) - c, DT, 0.0, np.zeros(2))
    c = state.centre
    bias_if_ignored = RADIUS**2 / 4 * 0.3
    assert bias_if_ignored > 10 * NOISE
    assert abs(state.value - quadratic(c, coef)[0]) < NOISE


# ---------------------------------------------------------------- faults and invariants
def test_too_few_readings_is_predict_only():
    params = CooperativeKF(NOISE)
    state = init(params, np.zeros(2))
    readings = np.array([1.0, np.nan, np.nan, 2.0])
    after = update(state, params, np.zeros(2), CROSS, readings)
    assert after.readings_used == 0
    np.testing.assert_array_equal(after.mean, state.mean)
    np.testing.assert_array_equal(after.cov, state.cov)
    none = update(state, params, np.zeros(2), CROSS, np.full(4, np.nan))
    assert none.readings_used == 0


def test_recentre_is_exact_for_quadratic():
    coef = (2.0, 0.1, -0.3, 0.05, 0.02, -0.08)
    params = CooperativeKF(NOISE)
    a = np.array([10.0, 20.0])
    state = init(params, a)
    state = type(state)(expansion(coef, a, 0, 0, (0, 0)), state.cov, state.centre)
    b = np.array([13.0, 18.5])
    moved = recentre(state, b)
    np.testing.assert_allclose(moved.mean, expansion(coef, b, 0, 0, (0, 0)), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    mask=st.lists(st.booleans(), min_size=3, max_size=6),
    values=st.lists(st.floats(-50, 50), min_size=6, max_size=6),
    shift=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
)
def test_update_never_raises_and_cov_stays_psd(mask, values, shift):
    n = len(mask)
    params = CooperativeKF(NOISE)
    pos = formation_offsets(n, RADIUS) + 50.0
    readings = np.where(mask, values[:n], np.nan)
    state = init(params, pos.mean(axis=0))
    for _ in range(3):
        state = update(state, params, pos.mean(axis=0), pos, readings)
        state = predict(state, params, np.array(shift), DT, THETA, np.array([0.2, 0.0]))
        pos = pos + shift
    assert np.all(np.isfinite(state.mean))
    np.testing.assert_allclose(state.cov, state.cov.T, atol=1e-12)
    assert np.linalg.eigvalsh(state.cov).min() > -1e-10
    expected_used = sum(mask) if sum(mask) >= params.min_readings else 0
    last = update(state, params, pos.mean(axis=0), pos, readings)
    assert last.readings_used + last.rejected == expected_used  # the gate may turn some away


def test_invalid_hyperparameters_rejected():
    with pytest.raises(ValueError, match="measurement_std"):
        CooperativeKF(0.0)


# ------------------------------------------- the compiled cores against a textbook KF
def _random_belief(rng):
    a = rng.normal(size=(STATE_DIM, STATE_DIM))
    return rng.normal(size=STATE_DIM), a @ a.T / STATE_DIM + 0.1 * np.eye(STATE_DIM)


def _transition_matrix(dx, dy, theta_dt):
    # z(r + Δ') = z + ∇z·Δ' + ½ Δ'ᵀHΔ' (+ θ dt ∇²z), ∇z(r + Δ') = ∇z + HΔ', H unchanged.
    return np.array([
        [1, dx, dy, 0.5 * dx * dx + theta_dt, dx * dy, 0.5 * dy * dy + theta_dt],
        [0, 1, 0, dx, dy, 0],
        [0, 0, 1, 0, dx, dy],
        [0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
    ], dtype=float)


def test_predict_in_place_is_the_textbook_prediction():
    from fieldseek.estimation.kalman import predict_in_place

    rng = np.random.default_rng(31)
    m, p = _random_belief(rng)
    q = rng.uniform(0.01, 0.1, STATE_DIM)
    centre = np.array([3.0, -2.0])
    mean, cov = m.copy(), p.copy()
    predict_in_place(mean, cov, centre, 0.7, -0.4, 0.6, -0.45, 0.13, q,
                     np.empty(STATE_DIM), np.empty((STATE_DIM, STATE_DIM)))
    f = _transition_matrix(0.6, -0.45, 0.13)
    np.testing.assert_allclose(mean, f @ m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cov, f @ p @ f.T + np.diag(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(centre, [3.7, -2.4], rtol=0, atol=1e-15)


@pytest.mark.parametrize(("fvar", "move"), [(0.0, False), (0.4, False), (0.4, True)])
def test_update_in_place_is_the_textbook_batch_update(fvar, move):
    from fieldseek.estimation.kalman import update_in_place

    rng = np.random.default_rng(32)
    m, p = _random_belief(rng)
    at = np.array([10.0, 5.0])
    c = at + (np.array([0.8, -0.3]) if move else 0.0)
    pos = c + rng.normal(scale=2.0, size=(5, 2))
    z = rng.normal(size=5)
    z[2] = np.nan
    r2 = 0.05
    mean, cov, centre = m.copy(), p.copy(), at.copy()
    used, nis, rejected = update_in_place(mean, cov, centre, c[0], c[1], pos, z, r2, fvar, 3,
                                          np.inf, 0.0, np.empty(STATE_DIM),
                                          np.empty((STATE_DIM, STATE_DIM)))  # no gate
    assert rejected == 0
    # Textbook: re-expand at c (exact shift), then one batch update with all valid readings.
    f = _transition_matrix(*(c - at), 0.0)
    m0, p0 = f @ m, f @ p @ f.T
    ok = ~np.isnan(z)
    d = pos[ok] - c
    h = np.c_[np.ones(ok.sum()), d, 0.5 * (d[:, 0] ** 2 + fvar), d[:, 0] * d[:, 1],
              0.5 * (d[:, 1] ** 2 + fvar)]
    s = h @ p0 @ h.T + r2 * np.eye(ok.sum())
    gain = p0 @ h.T @ np.linalg.inv(s)
    innovation = z[ok] - h @ m0
    np.testing.assert_allclose(mean, m0 + gain @ innovation, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cov, (np.eye(STATE_DIM) - gain @ h) @ p0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(centre, c, rtol=0, atol=0)
    assert used == 4
    assert nis == pytest.approx(innovation @ np.linalg.solve(s, innovation), rel=1e-9)


def test_footprint_variance_removes_the_footprint_bias_of_the_value():
    # A footprint reading of a quadratic field is z + ½ σ_f² ∇²z on average: the filter must
    # take σ_f² into account, or its value is off by that much (here 0.21, ~4 noise stds).
    from fieldseek.robots.sensors import footprint_mean, footprint_variance

    grid = Grid(60, 50, 0.5)
    x, y = grid.coordinates()
    curv = np.array([-0.08, -0.12])  # z = 5 + ½ (a x'² + b y'²) about (15, 12)
    field = 5.0 + 0.5 * (curv[0] * (x[:, None] - 15) ** 2 + curv[1] * (y[None, :] - 12) ** 2)
    h = 2.5
    fvar = footprint_variance(h, grid.spacing)
    errors = {}
    for name, used in (("with", fvar), ("without", 0.0)):
        kf = CooperativeKF(NOISE, process_std_value=1e-4, process_std_gradient=1e-4,
                           process_std_hessian=1e-4, footprint_variance=used)
        rng = np.random.default_rng(3)
        state = init(kf, np.array([9.0, 8.0]))
        err = []
        for k in range(80):  # a slow circle about the peak: every curvature is observed
            centre = np.array([15.0, 12.0]) + 5.0 * np.array([np.cos(k / 8), np.sin(k / 8)])
            pos = centre + formation_offsets(4, RADIUS, rotation=0.3 * k)
            readings = footprint_mean(field, grid, pos, h) + NOISE * rng.normal(size=4)
            state = update(recentre(state, centre), kf, centre, pos, readings)
            truth = 5.0 + 0.5 * (curv[0] * (centre[0] - 15) ** 2 + curv[1] * (centre[1] - 12) ** 2)
            err.append(state.value - truth)
        errors[name] = np.median(np.abs(err[40:]))
    bias = 0.5 * fvar * curv.sum()
    assert abs(bias) > 4.0 * NOISE
    # Measured: median |error| 0.012 with σ_f², 0.196 without (the bias is 0.208).
    assert errors["with"] < 0.025
    assert errors["without"] > 0.8 * abs(bias)
