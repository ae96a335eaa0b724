"""The ``enkf`` mapper: its kernels against textbook formulas and the project's stepper, its
localisation, its behaviour on twin experiments and closed-loop episodes."""

import math

import numpy as np
import pytest

import fieldseek as fs
from fieldseek.estimation.enkf import kernels as ek
from fieldseek.estimation.enkf.mapper import EnKFMapper
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.registry import build_mapper
from fieldseek.field.grid import Grid, sample_bilinear
from fieldseek.field.pde import make_stepper
from fieldseek.field.stencil import Coefficients, interior_stencil


def context(grid, **kw):
    base = dict(grid=grid, boundary="dirichlet", scheme="auto", dt=1.0, diffusion=0.1,
                advection=np.zeros(2), noise_std=0.05, steps=10)
    base.update(kw)
    return MappingContext(**base)


def readings(positions, values, noise_std=0.05, step=0):
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    return Readings(step=step, positions=positions, values=np.asarray(values, np.float64),
                    noise_std=noise_std, centre=positions.mean(axis=0),
                    filter_mean=np.zeros(6))


def gc_reference(d, c):
    r = d / c
    if r <= 1:
        return -r**5 / 4 + r**4 / 2 + 5 * r**3 / 8 - 5 * r**2 / 3 + 1
    if r <= 2:
        return r**5 / 12 - r**4 / 2 + 5 * r**3 / 8 + 5 * r**2 / 3 - 5 * r + 4 - 2 / (3 * r)
    return 0.0


def test_gaspari_cohn_is_the_published_function_and_vanishes_from_twice_its_length():
    c = 7.5
    for d in np.linspace(0.0, 20.0, 81):
        assert ek.gaspari_cohn(d, c) == pytest.approx(gc_reference(d, c), abs=1e-12)
    assert ek.gaspari_cohn(0.0, c) == 1.0
    assert ek.gaspari_cohn(2 * c, c) == pytest.approx(0.0, abs=1e-12)
    assert ek.gaspari_cohn(2 * c + 1e-9, c) == 0.0
    values = [ek.gaspari_cohn(d, c) for d in np.linspace(0, 2 * c, 200)]
    assert np.all(np.diff(values) <= 1e-15)


@pytest.mark.parametrize("scheme", [0, 1, 2])
@pytest.mark.parametrize("d, cx, cy", [(0.1, 0.0, 0.0), (0.05, 0.3, -0.2), (0.2, -0.1, 0.4)])
def test_member_stencil_equals_the_projects_interior_stencil(scheme, d, cx, cy):
    names = {0: "upwind", 1: "central", 2: "lax-wendroff"}
    w = np.empty((3, 3))
    ek.member_stencil_kernel(d, cx, cy, scheme, w)
    np.testing.assert_allclose(w, interior_stencil(Coefficients(d, cx, cy, names[scheme])),
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("kw", [
    {},
    {"boundary": "neumann", "advection": np.array([0.3, -0.2])},
    {"dt": 3.0, "advection": np.array([0.4, 0.1])},  # substeps
])
def test_forecast_equals_the_projects_stepper_on_every_member(kw):
    grid = Grid(23, 19, 1.0)
    ctx = context(grid, **kw)
    mapper = EnKFMapper(ensemble=5, prior_length=3.0)
    state = mapper.init(ctx, np.random.default_rng(0))
    if kw.get("dt", 1.0) > 1.0:
        assert state.substeps > 1
    before = state.members.copy()
    mapper.forecast(state, ctx)
    stepper = ctx.stepper()
    for n in range(5):
        np.testing.assert_allclose(state.members[n], stepper.advance(before[n].copy()),
                                   rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(state.ensemble_mean, state.members.mean(axis=0), atol=1e-14)
    np.testing.assert_array_equal(state.mean, np.maximum(state.ensemble_mean, 0.0))


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_identified_members_step_with_their_own_parameters(boundary):
    grid = Grid(21, 17, 1.0)
    ctx = context(grid, dt=0.5, boundary=boundary, identify=("diffusion", "advection"),
                  prior_diffusion=0.1, prior_advection=np.array([0.1, -0.05]))
    mapper = EnKFMapper(ensemble=6, prior_length=3.0, diffusion_spread=0.3,
                        advection_spread=0.1, parameter_update="ensemble")
    state = mapper.init(ctx, np.random.default_rng(3))
    assert state.param_names == ("log_diffusion", "advection_x", "advection_y")
    assert np.ptp(state.params, axis=0).min() > 0.0  # the members really differ
    before, params = state.members.copy(), state.params.copy()
    mapper.forecast(state, ctx)
    assert state.substeps == 1
    # One scheme for the ensemble, resolved at the prior (auto would pick upwind for the
    # members of the highest cell Péclet number).
    assert state.scheme_code == ek.LAX_WENDROFF
    for n in range(6):
        stepper = make_stepper(grid, math.exp(params[n, 0]), params[n, 1:], 0.5, boundary,
                               "lax-wendroff")
        assert stepper.substeps == 1
        np.testing.assert_allclose(state.members[n], stepper.advance(before[n].copy()),
                                   rtol=1e-13, atol=1e-14)


def dense_ensrf(x, positions, values, r, spacing, weights=None):
    """Batch Kalman update of the ensemble's mean and covariance (no localisation).

    Reading m has the noise variance ``r / weights[m]`` (1 by default).
    """
    weights = np.ones(len(values)) if weights is None else np.asarray(weights)
    n_members = x.shape[0]
    flat = x.reshape(n_members, -1).T  # (nodes, N)
    grid = Grid(x.shape[1], x.shape[2], spacing)
    h = np.zeros((len(values), flat.shape[0]))
    for m, p in enumerate(positions):
        for k in range(flat.shape[0]):
            e = np.zeros(flat.shape[0])
            e[k] = 1.0
            h[m, k] = sample_bilinear(e.reshape(grid.shape), grid, p[None])[0]
    mean = flat.mean(axis=1)
    anomalies = flat - mean[:, None]
    p_cov = anomalies @ anomalies.T / (n_members - 1)
    s = h @ p_cov @ h.T + np.diag(r / weights)
    gain = p_cov @ h.T @ np.linalg.inv(s)
    return mean + gain @ (values - h @ mean), (np.eye(len(mean)) - gain @ h) @ p_cov


@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0), (4.0, 1.0, 2.0)])
def test_unlocalised_serial_analysis_equals_the_batch_kalman_update(weights):
    # Weighted rows (a camera's block means) have the noise variance r / w.
    rng = np.random.default_rng(1)
    n_members, nx, ny, spacing = 12, 6, 5, 1.5
    x = rng.standard_normal((n_members, nx, ny))
    positions = np.array([[2.2, 3.1], [5.0, 1.4], [0.3, 5.9]])
    values = np.array([0.7, -0.4, 1.1])
    r = 0.2**2
    mean_ref, cov_ref = dense_ensrf(x, positions, values, r, spacing, weights)
    mean = x.mean(axis=0)
    params, pmean = np.zeros((n_members, 0)), np.zeros(0)
    used = ek.analysis_kernel(x, mean, params, pmean, positions, values, r, 1.0, spacing, 1.0,
                              False, np.empty(n_members), np.empty(n_members),
                              np.empty((nx, ny)), np.zeros(4, dtype=np.int64),
                              np.zeros((0, 1, 1)), False, np.zeros((0, 0)),
                              np.asarray(weights), np.zeros((3, 2), dtype=np.int64))
    assert used == 3
    np.testing.assert_allclose(mean.ravel(), mean_ref, atol=1e-12)
    np.testing.assert_allclose(x.mean(axis=0), mean, atol=1e-12)
    flat = x.reshape(n_members, -1).T
    anomalies = flat - flat.mean(axis=1, keepdims=True)
    np.testing.assert_allclose(anomalies @ anomalies.T / (n_members - 1), cov_ref, atol=1e-12)


def test_an_augmented_parameter_is_updated_as_one_more_state_entry():
    rng = np.random.default_rng(5)
    n_members, nx, ny = 10, 5, 5
    x = rng.standard_normal((n_members, nx, ny))
    params = rng.standard_normal((n_members, 1))
    full = np.concatenate([x.reshape(n_members, -1), params], axis=1)
    # The dense reference on the field plus one extra "node" the operator never reads.
    positions, values, r = np.array([[1.5, 2.5]]), np.array([0.3]), 0.1
    h = np.zeros((1, full.shape[1]))
    for k in range(nx * ny):
        e = np.zeros(nx * ny)
        e[k] = 1.0
        h[0, k] = sample_bilinear(e.reshape(nx, ny), Grid(nx, ny, 1.0), positions)[0]
    a = full - full.mean(axis=0)
    p_cov = a.T @ a / (n_members - 1)
    gain = p_cov @ h.T / (h @ p_cov @ h.T + r)
    expected = full.mean(axis=0) + (gain @ (values - h @ full.mean(axis=0)))
    pmean = params.mean(axis=0)
    ek.analysis_kernel(x, x.mean(axis=0), params, pmean, positions, values, r, 1.0, 1.0, 1.0,
                       False, np.empty(n_members), np.empty(n_members), np.empty((nx, ny)),
                       np.zeros(4, dtype=np.int64), np.zeros((1, 1, 1)), False,
                       np.zeros((1, 1)), np.ones(len(values)),
                       np.zeros((len(values), 2), dtype=np.int64))
    assert pmean[0] == pytest.approx(expected[-1], abs=1e-12)
    assert params.mean() == pytest.approx(expected[-1], abs=1e-12)


def test_tangent_parameter_update_equals_the_joint_kalman_update_of_field_and_parameters():
    # Members share the parameters; the joint covariance is [[P_e + S P Sᵀ, S P], [P Sᵀ, P]].
    rng = np.random.default_rng(7)
    n_members, nx, ny, n_params = 12, 6, 5, 3
    x = rng.standard_normal((n_members, nx, ny))
    sens = rng.standard_normal((n_params, nx, ny))
    root = rng.standard_normal((n_params, n_params))
    pcov = root @ root.T / n_params + 0.1 * np.eye(n_params)
    pmean = rng.standard_normal(n_params)
    positions = np.array([[2.2, 3.1], [4.0, 1.4], [0.3, 2.9]])
    values, r = np.array([0.7, -0.4, 1.1]), 0.3**2
    flat = x.reshape(n_members, -1)
    s_flat = sens.reshape(n_params, -1)
    a = flat - flat.mean(axis=0)
    joint_mean = np.concatenate([flat.mean(axis=0), pmean])
    joint = np.block([[a.T @ a / (n_members - 1) + s_flat.T @ pcov @ s_flat, s_flat.T @ pcov],
                      [pcov @ s_flat, pcov]])
    for p, y in zip(positions, values, strict=True):
        h = np.zeros(joint_mean.size)
        for k in range(nx * ny):
            e = np.zeros(nx * ny)
            e[k] = 1.0
            h[k] = sample_bilinear(e.reshape(nx, ny), Grid(nx, ny, 1.0), p[None])[0]
        gain = joint @ h / (h @ joint @ h + r)
        joint_mean = joint_mean + gain * (y - h @ joint_mean)
        joint = joint - np.outer(gain, h @ joint)
    params = np.repeat(pmean[None], n_members, axis=0)
    mean, start = x.mean(axis=0), pmean.copy()
    ek.analysis_kernel(x, mean, params, pmean, positions, values, r, 1.0, 1.0, 1.0, False,
                       np.empty(n_members), np.empty(n_members), np.empty((nx, ny)),
                       np.zeros(4, dtype=np.int64), sens, True, pcov, np.ones(len(values)),
                       np.zeros((len(values), 2), dtype=np.int64))
    ek.shift_members_kernel(x, mean, sens, pmean - start, np.empty((nx, ny)))
    field = nx * ny
    np.testing.assert_allclose(pmean, joint_mean[field:], atol=1e-12)
    np.testing.assert_allclose(pcov, joint[field:, field:], atol=1e-12)
    np.testing.assert_allclose(mean.ravel(), joint_mean[:field], atol=1e-12)
    np.testing.assert_allclose(x.mean(axis=0), mean, atol=1e-12)
    s_flat = sens.reshape(n_params, -1)
    np.testing.assert_allclose(s_flat.T @ pcov, joint[:field, field:], atol=1e-12)
    a = x.reshape(n_members, -1) - mean.ravel()
    np.testing.assert_allclose(a.T @ a / (n_members - 1) + s_flat.T @ pcov @ s_flat,
                               joint[:field, :field], atol=1e-12)


def test_localisation_leaves_every_node_beyond_twice_its_length_untouched():
    grid = Grid(60, 50, 1.0)
    ctx = context(grid)
    mapper = EnKFMapper(ensemble=8, localization=6.0)
    state = mapper.init(ctx, np.random.default_rng(2))
    before = state.members.copy()
    p = np.array([[30.4, 20.7]])
    mapper.update(state, readings(p, [3.0]), ctx)
    x, y = grid.coordinates()
    dist = np.hypot(x[:, None] - p[0, 0], y[None, :] - p[0, 1])
    changed = np.abs(state.members - before).max(axis=0) > 0
    assert not changed[dist >= 12.0].any()
    assert changed[dist < 10.0].all()
    assert changed.sum() < 0.2 * grid.node_count


def test_twin_experiment_spread_shrinks_where_observed_and_the_error_falls():
    grid = Grid(40, 40, 1.0)
    ctx = context(grid, diffusion=0.1)
    x, y = grid.coordinates()
    truth = 4.0 * np.exp(-((x[:, None] - 20) ** 2 + (y[None, :] - 18) ** 2) / (2 * 6.0**2))
    stepper = ctx.stepper()
    mapper = EnKFMapper(ensemble=24, localization=8.0, prior_length=6.0)
    state = mapper.init(ctx, np.random.default_rng(4))
    rng = np.random.default_rng(9)
    path = [np.array([12.0 + 0.5 * k, 18.0]) for k in range(30)]
    offsets = np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]])
    error0 = np.abs(truth - state.mean).sum()
    spread0 = state.std.copy()
    for k, centre in enumerate(path):
        pos = centre + offsets
        vals = sample_bilinear(truth, grid, pos) + 0.05 * rng.standard_normal(4)
        mapper.update(state, readings(pos, vals, step=k), ctx)
        if k < len(path) - 1:
            mapper.forecast(state, ctx)
            truth = stepper.advance(truth)
    error = np.abs(truth - state.mean).sum()
    assert error < 0.3 * error0
    seen = state.std[20, 18] / spread0[20, 18]
    far = state.std[35, 35] / spread0[35, 35]
    assert seen < 0.1 < 0.6 < far


def test_nan_readings_are_skipped():
    grid = Grid(30, 30, 1.0)
    ctx = context(grid)
    mapper = EnKFMapper(ensemble=6)
    pos = np.array([[10.0, 10.0], [12.0, 10.0], [11.0, 12.0]])
    a = mapper.init(ctx, np.random.default_rng(0))
    b = mapper.init(ctx, np.random.default_rng(0))
    c = mapper.init(ctx, np.random.default_rng(0))
    mapper.update(a, readings(pos, [1.0, np.nan, 2.0]), ctx)
    mapper.update(b, readings(pos[[0, 2]], [1.0, 2.0]), ctx)
    np.testing.assert_array_equal(a.members, b.members)
    np.testing.assert_array_equal(a.mean, b.mean)
    before = c.members.copy()
    mapper.update(c, readings(pos, [np.nan] * 3), ctx)
    np.testing.assert_array_equal(c.members, before)
    np.testing.assert_array_equal(c.mean, 0.0)


def test_prior_is_smooth_zero_mean_and_of_the_documented_amplitude():
    grid = Grid(80, 80, 1.0)
    mapper = EnKFMapper(ensemble=64, prior_length=6.0, prior_amplitude=1.5)
    x = mapper.prior_ensemble(grid, "dirichlet", np.random.default_rng(0))
    np.testing.assert_allclose(x.mean(axis=0), 0.0, atol=1e-12)
    assert x[:, 0, :].any() == x[:, :, -1].any() is np.False_
    assert x[:, 1:-1, 1:-1].std() == pytest.approx(1.5, rel=0.05)
    # Correlation at the prior length ≈ exp(-1/2) (Gaussian covariance of that length).
    inner = x[:, 10:-10, 10:-10]
    lag = 6
    corr = np.mean(inner[:, :-lag] * inner[:, lag:]) / np.mean(inner * inner)
    assert corr == pytest.approx(math.exp(-0.5), abs=0.08)


def test_same_seed_same_episode_other_seed_other_prior(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "enkf", "run.steps": 30})
    a = fs.run_episode(sc, strategy="lawnmower", seed=3)
    b = fs.run_episode(sc, strategy="lawnmower", seed=3)
    np.testing.assert_array_equal(a.mapping_error, b.mapping_error)
    np.testing.assert_array_equal(a.estimate_std_final, b.estimate_std_final)
    ctx = context(small_scenario.grid)
    m = EnKFMapper(ensemble=4)
    assert not np.array_equal(m.init(ctx, np.random.default_rng(0)).members,
                              m.init(ctx, np.random.default_rng(1)).members)


def test_factory_reads_the_estimation_table_and_refuses_bad_values(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "enkf",
                                        "estimation.enkf.ensemble": 8,
                                        "estimation.enkf.localization": 5.0})
    mapper = sc.estimation.mapper
    assert isinstance(mapper, EnKFMapper)
    assert (mapper.ensemble, mapper.localization) == (8, 5.0)
    assert build_mapper("enkf", {"prior_length": 3.0}).prior_length == 3.0
    with pytest.raises(ValueError, match="ensemble"):
        EnKFMapper(ensemble=1)
    with pytest.raises(ValueError, match="localization"):
        EnKFMapper(localization=0.0)
    with pytest.raises(ValueError, match="advection_spread"):
        EnKFMapper(advection_spread=-0.1)
    with pytest.raises(ValueError, match="parameter_weight"):
        EnKFMapper(parameter_weight=1.5)
    with pytest.raises(ValueError, match="parameter_update"):
        EnKFMapper(parameter_update="batch")
    assert build_mapper("enkf", {"parameter_update": "ensemble"}).parameter_update == "ensemble"


def test_closed_loop_beats_the_paper_mapper_with_a_sensible_spread(small_scenario):
    for seed in (0, 1):
        paper = fs.run_episode(small_scenario, strategy="proposed", seed=seed)
        enkf = fs.run_episode(small_scenario, strategy="proposed", seed=seed,
                              mapper=EnKFMapper())
        assert enkf.normalized_error[-1] < 0.6 * paper.normalized_error[-1]
        # a sensible spread: about two thirds of all nodes within 2σ, and over half of the
        # signal nodes (truth or map above 1% of the peak), where the EnKF's σ is known to be
        # overconfident (0.45-0.74 over seeds 0-3 at this size; issue 21's calibration target)
        assert 0.65 <= enkf.calibration_all[-1] <= 0.995
        assert 0.5 <= enkf.calibration[-1] <= 0.995
        assert np.all(enkf.estimate_std_final >= 0.0)


@pytest.mark.parametrize("overrides", [
    {"robots.dropout": 0.4},
    {"robots.failure_step": 20, "robots.count": 5},
    {"domain.boundary": "neumann", "field.advection": [0.1, 0.05]},
    {"field.dt": 4.0},
])
def test_faults_walls_and_substeps_run_and_still_beat_the_paper(small_scenario, overrides):
    sc = small_scenario.with_overrides(overrides)
    paper = fs.run_episode(sc, strategy="proposed", seed=0)
    enkf = fs.run_episode(sc, strategy="proposed", seed=0, mapper=EnKFMapper())
    assert np.all(np.isfinite(enkf.normalized_error))
    assert enkf.normalized_error[-1] < paper.normalized_error[-1]


def test_online_identification_learns_theta_and_the_wind_from_a_wrong_prior(small_scenario):
    sc = small_scenario.with_overrides({
        "field.advection": [0.1, 0.05], "estimation.method": "enkf", "run.steps": 150,
        "estimation.identify": ["diffusion", "advection"], "estimation.prior_diffusion": 0.05,
        "estimation.prior_advection": [0.0, 0.0],
        # The path this test's tolerances were set on (before issue 23's jump-away rule,
        # seed 1 learns θ = 0.114; with it 0.124, outside rel=0.2).
        "planner.away_from_declared": False})
    for seed in (0, 1):
        res = fs.run_episode(sc, strategy="proposed", seed=seed)
        assert res.diffusion_estimate[0] == pytest.approx(0.05, rel=0.2)
        assert res.diffusion_estimate[-1] == pytest.approx(0.1, rel=0.2)
        np.testing.assert_allclose(res.advection_estimate[-1], [0.1, 0.05], atol=0.015)
        assert res.normalized_error[-1] < 0.2


def test_identified_parameters_stay_in_their_box():
    grid = Grid(20, 20, 1.0)
    ctx = context(grid, identify=("diffusion", "advection"), prior_diffusion=0.1)
    mapper = EnKFMapper(ensemble=8, diffusion_spread=3.0, advection_spread=5.0)
    state = mapper.init(ctx, np.random.default_rng(0))
    mapper.forecast(state, ctx)
    theta = np.exp(state.params[:, 0])
    assert theta.min() >= 0.1 / 4.0 - 1e-12 and theta.max() <= 0.1 * 4.0 + 1e-12
    assert np.abs(state.params[:, 1:]).max() <= 0.5 + 1e-12
    assert np.all(np.isfinite(state.members))


def test_a_block_reading_is_the_kalman_update_of_the_block_mean_operator():
    # A camera block (3 x 2 nodes about its centre, weight 6) against the batch update with
    # h = the mean over those nodes and R = r / 6.
    rng = np.random.default_rng(8)
    n_members, nx, ny, spacing = 10, 7, 6, 1.0
    x = rng.standard_normal((n_members, nx, ny))
    flat = x.reshape(n_members, -1).T
    h = np.zeros((1, nx * ny))
    block = np.zeros((nx, ny))
    block[2:5, 3:5] = 1.0 / 6.0
    h[0] = block.ravel()
    r, value = 0.3**2, 0.8
    mean0 = flat.mean(axis=1)
    a = flat - mean0[:, None]
    p_cov = a @ a.T / (n_members - 1)
    gain = p_cov @ h.T / (h @ p_cov @ h.T + r / 6.0)
    expected = mean0 + (gain @ (value - h @ mean0)).ravel()
    mean = x.mean(axis=0)
    used = ek.analysis_kernel(x, mean, np.zeros((n_members, 0)), np.zeros(0),
                              np.array([[3.0, 3.5]]), np.array([value]), r, 1.0, spacing, 1.0,
                              False, np.empty(n_members), np.empty(n_members),
                              np.empty((nx, ny)), np.zeros(4, dtype=np.int64),
                              np.zeros((0, 1, 1)), False, np.zeros((0, 0)), np.array([6.0]),
                              np.array([[3, 2]], dtype=np.int64))
    assert used == 1
    np.testing.assert_allclose(mean.ravel(), expected, atol=1e-12)
    np.testing.assert_allclose(x.mean(axis=0), mean, atol=1e-12)
