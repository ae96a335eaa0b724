"""Values of the ``enkf`` mapper pinned against independent computations (issue 26): the
spread's divisor, the parameters' sensitivities propagated across steps, the map refreshed
everywhere the parameters' shift moved it."""

import math

import numpy as np
import pytest

from fieldseek.estimation.enkf.mapper import TANGENT_STEP, EnKFMapper
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.field.grid import Grid
from fieldseek.field.pde import make_stepper
from fieldseek.field.sources import gaussian_sources

GRID = Grid(24, 20, 1.0)
THETA = 0.1


def _ctx(identify=("diffusion",), dt=0.5):
    return MappingContext(grid=GRID, boundary="dirichlet", scheme="auto", dt=dt,
                          diffusion=THETA, advection=np.zeros(2), noise_std=0.05, steps=10,
                          identify=identify, prior_diffusion=THETA)


def _plume():
    z = gaussian_sources(GRID, np.array([[11.0, 9.0]]), [3.0], [3.0])
    z[0, :] = z[-1, :] = z[:, 0] = z[:, -1] = 0.0
    return z


def _with_mean(mapper, ctx, seed=0):
    """An initial state whose members carry a plume (the prior's mean is exactly zero)."""
    state = mapper.init(ctx, np.random.default_rng(seed))
    plume = _plume()
    state.members += plume
    state.ensemble_mean[:] = state.members.mean(axis=0)
    return state, plume


def test_the_spread_is_the_sample_std_with_divisor_n_minus_one():
    mapper = EnKFMapper(ensemble=5, prior_length=3.0)  # few members: N and N − 1 differ by 25 %
    ctx = _ctx(identify=())
    state, _ = _with_mean(mapper, ctx)
    mapper.forecast(state, ctx)
    np.testing.assert_allclose(state.std, state.members.std(axis=0, ddof=1), rtol=1e-12,
                               atol=1e-15)


def test_the_spread_adds_the_parameters_share_s_p_st():
    mapper = EnKFMapper(ensemble=6, prior_length=3.0, prior_amplitude=0.02)
    ctx = _ctx(identify=("diffusion", "advection"))
    state, _ = _with_mean(mapper, ctx)
    for _ in range(3):
        mapper.forecast(state, ctx)
    state.param_cov = np.array([[0.09, 0.01, -0.004], [0.01, 0.0025, 0.0007],
                                [-0.004, 0.0007, 0.0025]])  # with covariances
    state._spread_fresh = False
    sens = state.sens.reshape(3, -1)
    share = np.array([sens[:, k] @ state.param_cov @ sens[:, k] for k in range(sens.shape[1])])
    expect = np.sqrt(state.members.var(axis=0, ddof=1) + share.reshape(GRID.shape))
    assert share.max() > 0.3 * expect.max() ** 2  # the share matters at this setting
    np.testing.assert_allclose(state.std, expect, rtol=1e-10, atol=1e-15)


def test_the_sensitivities_are_the_derivative_of_the_stepped_mean_over_several_steps():
    # S_q = ∂x̄/∂p_q, carried across steps: after k forecasts it is the derivative of
    # M(θ)^k x̄₀ in log θ. Reference: the project's stepper at θ e^{±δ}, central difference.
    # The tangent's one-sided difference is O(TANGENT_STEP) relative per step: over 6 steps
    # ~1e-4; the tolerance 1e-3 is 10× that, and a sensitivity that is not carried over
    # (only the last step's share) is off by ~5/6.
    mapper = EnKFMapper(ensemble=4, prior_length=3.0, diffusion_spread=0.3)
    ctx = _ctx()
    state, _ = _with_mean(mapper, ctx)
    x0 = state.ensemble_mean.copy()
    steps = 6
    for _ in range(steps):
        mapper.forecast(state, ctx)
    delta = 1e-4
    ends = []
    for sign in (1.0, -1.0):
        stepper = make_stepper(GRID, THETA * math.exp(sign * delta), np.zeros(2), ctx.dt,
                               "dirichlet", "auto")
        assert stepper.substeps == state.substeps == 1
        ends.append(stepper.advance(x0.copy(), steps))
    reference = (ends[0] - ends[1]) / (2 * delta)
    assert np.abs(reference).max() > 0.1  # a diffusing plume: a sizeable derivative
    err = np.abs(state.sens[0] - reference).max() / np.abs(reference).max()
    assert err < 1e-3, err
    assert err > 0.0 or TANGENT_STEP == 0.0  # the tangent is its own computation


def test_after_an_analysis_the_map_is_the_positive_mean_everywhere():
    # A reading moves the parameters, and the field follows by S Δp over the whole grid:
    # the map must be refreshed everywhere, not only within the localisation box.
    mapper = EnKFMapper(ensemble=8, prior_length=3.0, localization=2.0)
    ctx = _ctx()
    state, _ = _with_mean(mapper, ctx)
    for _ in range(4):
        mapper.forecast(state, ctx)
    before = state.param_mean.copy()
    far_before = state.mean[20:, 15:].copy()
    reading = Readings(step=4, positions=np.array([[11.0, 12.0]]), values=np.array([2.5]),
                       noise_std=0.05, centre=np.array([11.0, 12.0]), filter_mean=np.zeros(6))
    mapper.update(state, reading, ctx)
    assert abs(state.param_mean[0] - before[0]) > 1e-3  # the parameter learnt
    np.testing.assert_array_equal(state.mean, np.maximum(state.ensemble_mean, 0.0))
    np.testing.assert_allclose(state.ensemble_mean, state.members.mean(axis=0), atol=1e-12)
    # the far corner is beyond 2 c of the reading, moved only by the shift
    assert not np.array_equal(state.mean[20:, 15:], far_before)


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_the_prior_members_have_zero_mean_and_the_amplitude_at_every_wall_kind(boundary):
    mapper = EnKFMapper(ensemble=16, prior_length=4.0, prior_amplitude=0.7)
    x = mapper.prior_ensemble(GRID, boundary, np.random.default_rng(2))
    np.testing.assert_allclose(x.mean(axis=0), 0.0, atol=1e-12)
    if boundary == "dirichlet":
        assert not x[:, 0, :].any() and not x[:, :, -1].any()
        assert x[:, 1:-1, 1:-1].std() == pytest.approx(0.7, rel=0.1)  # walls cut after scaling
    else:
        assert x.std() == pytest.approx(0.7, rel=1e-12)  # scaled to it exactly


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann", "outflow"])
@pytest.mark.parametrize("identify", [(), ("diffusion", "advection")])
def test_members_step_as_the_projects_stepper_at_every_wall_kind(boundary, identify):
    # The member kernels take the stepper's wall code; outflow walls were stepped as
    # Dirichlet ones (the members' walls zeroed: an error of the field's size there).
    v = np.array([0.3, -0.2])
    ctx = MappingContext(grid=GRID, boundary=boundary, scheme="lax-wendroff", dt=0.25,
                         diffusion=THETA, advection=v, noise_std=0.05, steps=10,
                         identify=identify, prior_diffusion=THETA, prior_advection=v)
    mapper = EnKFMapper(ensemble=3, prior_length=3.0, parameter_update="ensemble",
                        diffusion_spread=0.2, advection_spread=0.05)
    state = mapper.init(ctx, np.random.default_rng(1))
    state.members += 1.0  # a field at the walls, where the wall kinds differ
    before, params = state.members.copy(), state.params.copy()
    mapper.forecast(state, ctx)
    for n in range(3):
        theta, wind = THETA, v
        if identify:
            theta, wind = math.exp(params[n, 0]), params[n, 1:]
        stepper = make_stepper(GRID, theta, wind, ctx.dt, boundary, "lax-wendroff")
        assert stepper.substeps == state.substeps == 1
        np.testing.assert_allclose(state.members[n], stepper.advance(before[n].copy()),
                                   rtol=1e-12, atol=1e-13)
