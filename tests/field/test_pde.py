"""Properties of the advection-diffusion stepper that a wrong simulator would break."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fieldseek as fs
from fieldseek.field.grid import Grid
from fieldseek.field.pde import BOUNDARIES, make_stepper, substep_reference
from fieldseek.field.sources import gaussian_sources
from fieldseek.field.stencil import (
    Coefficients,
    amplification_max,
    interior_stencil,
    resolve_scheme,
    stable_dt,
)

SCHEMES = ["upwind", "central", "lax-wendroff"]


def moments(grid: Grid, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y = grid.coordinates()
    m0 = z.sum()
    mean = np.array([(x[:, None] * z).sum(), (y[None, :] * z).sum()]) / m0
    var = np.array([((x[:, None] - mean[0]) ** 2 * z).sum(),
                    ((y[None, :] - mean[1]) ** 2 * z).sum()]) / m0
    return mean, var


def gaussian(grid: Grid, centre, width: float) -> np.ndarray:
    return gaussian_sources(grid, np.array([centre]), np.array([1.0]), np.array([width]))


def test_pure_diffusion_matches_analytic_variance_within_one_percent():
    grid = Grid(101, 101, 1.0)
    z = gaussian(grid, (50.0, 50.0), 5.0)
    _, var0 = moments(grid, z)
    theta, dt, steps = 0.5, 0.4, 100
    stepper = make_stepper(grid, theta, (0.0, 0.0), dt)
    stepper.advance(z, steps)
    mean, var = moments(grid, z)
    expected = var0 + 2 * theta * dt * steps
    np.testing.assert_allclose(var, expected, rtol=0.01)
    np.testing.assert_allclose(mean, [50.0, 50.0], atol=1e-9)


def test_default_scheme_at_advection_scenario_settings():
    sc = fs.load_scenario("advection")
    grid = Grid(161, 161, sc.domain.spacing)
    v = np.array(sc.field.advection)
    z = gaussian(grid, (50.0, 50.0), 6.0)
    mean0, var0 = moments(grid, z)
    steps = 200
    stepper = make_stepper(grid, sc.field.diffusion, v, sc.field.dt, scheme=sc.field.scheme)
    stepper.advance(z, steps)
    mean, var = moments(grid, z)
    t = steps * sc.field.dt
    np.testing.assert_allclose(var, var0 + 2 * sc.field.diffusion * t, rtol=0.02)
    np.testing.assert_allclose(mean, mean0 + v * t, rtol=0, atol=1e-9)


def test_upwind_numerical_diffusion_is_what_theory_predicts():
    # Upwind adds about |v|Δ/2 (1 − C) of diffusion along each axis: the reason it is not
    # the default. This pins the measured figure quoted in the docs.
    grid = Grid(201, 51, 1.0)
    v, theta, dt, steps = np.array([0.4, 0.0]), 0.1, 0.5, 200
    z = gaussian(grid, (60.0, 25.0), 5.0)
    _, var0 = moments(grid, z)
    make_stepper(grid, theta, v, dt, scheme="upwind").advance(z, steps)
    _, var = moments(grid, z)
    courant = v[0] * dt / grid.spacing
    numerical = v[0] * grid.spacing / 2 * (1 - courant)
    np.testing.assert_allclose(var[0] - var0[0], 2 * (theta + numerical) * dt * steps, rtol=0.01)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_neumann_walls_conserve_mass(scheme):
    grid = Grid(40, 30, 0.5)
    rng = np.random.default_rng(1)
    z = rng.random(grid.shape)
    mass = z.sum()
    stepper = make_stepper(grid, 0.05, (0.2, -0.15), 0.5, boundary="neumann", scheme=scheme)
    stepper.advance(z, 300)
    assert abs(z.sum() - mass) < 1e-10 * mass


@settings(max_examples=25, deadline=None)
@given(theta=st.floats(0.0, 1.0), vx=st.floats(-1.0, 1.0), vy=st.floats(-1.0, 1.0),
       seed=st.integers(0, 2**16))
def test_upwind_obeys_maximum_principle_and_positivity(theta, vx, vy, seed):
    # Dirichlet: no new extremum anywhere. Neumann walls: positivity (a wind blowing into a
    # closed wall piles mass up against it, so the maximum may rightly grow there).
    grid = Grid(24, 20, 1.0)
    start = np.random.default_rng(seed).random(grid.shape)
    for boundary in ("dirichlet", "neumann"):
        z = start.copy()
        hi = z.max()
        stepper = make_stepper(grid, theta, (vx, vy), 1.0, boundary=boundary, scheme="upwind")
        for _ in range(20):
            stepper.advance(z)
            assert z.min() >= 0.0
            if boundary == "dirichlet":
                assert z.max() <= hi + 1e-12


@settings(max_examples=30, deadline=None)
@given(scheme=st.sampled_from(SCHEMES), boundary=st.sampled_from(BOUNDARIES),
       theta=st.floats(0.01, 1.0), vx=st.floats(-1.0, 1.0), vy=st.floats(-1.0, 1.0),
       source=st.booleans(), seed=st.integers(0, 2**16))
def test_compiled_kernel_equals_numpy_reference(scheme, boundary, theta, vx, vy, source, seed):
    grid = Grid(17, 13, 0.7)
    rng = np.random.default_rng(seed)
    s = rng.random(grid.shape) if source else None
    stepper = make_stepper(grid, theta, (vx, vy), 0.3, boundary, scheme, s)
    z = rng.random(grid.shape)
    out = np.empty_like(z)
    stepper.substep(z, out)
    np.testing.assert_allclose(out, substep_reference(z, stepper), rtol=0, atol=1e-13)


def test_laplacian_converges_at_second_order():
    errors = []
    for n in (17, 33, 65):
        h = 1.0 / (n - 1)
        grid = Grid(n, n, h)
        x, y = grid.coordinates()
        z = np.sin(np.pi * x)[:, None] * np.sin(2 * np.pi * y)[None, :]
        dt = 1e-3 * h * h
        stepper = make_stepper(grid, 1.0, (0.0, 0.0), dt)
        out = np.empty_like(z)
        stepper.substep(z, out)
        numeric = (out - z)[1:-1, 1:-1] / dt
        exact = -5 * np.pi**2 * z[1:-1, 1:-1]
        errors.append(np.abs(numeric - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.9), orders


def test_unstable_dt_is_substepped_and_stays_bounded():
    grid = Grid(50, 50, 1.0)
    z = gaussian(grid, (25.0, 25.0), 3.0)
    theta, dt = 1.0, 10.0  # 40x the limit of 0.25
    stepper = make_stepper(grid, theta, (0.3, 0.0), dt)
    assert stepper.substeps > 1
    assert stepper.dt / stepper.substeps <= stepper.stability_limit
    peak = z.max()
    stepper.advance(z, 20)
    assert np.all(np.isfinite(z))
    assert z.max() <= peak
    # Substepping is exactly equivalent to stepping with the small dt by hand.
    manual = gaussian(grid, (25.0, 25.0), 3.0)
    small = make_stepper(grid, theta, (0.3, 0.0), dt / stepper.substeps)
    assert small.substeps == 1
    small.advance(manual, 20 * stepper.substeps)
    np.testing.assert_allclose(z, manual, rtol=0, atol=1e-15)


def test_subnormals_are_flushed():
    grid = Grid(10, 10, 1.0)
    z = np.full(grid.shape, 1e-310)
    make_stepper(grid, 0.1, (0.0, 0.0), 1.0, boundary="neumann").advance(z)
    assert np.all(z == 0.0)


def test_stencil_weights_sum_to_one():
    for scheme in SCHEMES:
        w = interior_stencil(Coefficients(0.1, 0.3, -0.2, scheme))
        assert w.sum() == pytest.approx(1.0, abs=1e-15)


def test_auto_scheme_picks_lax_wendroff_at_low_peclet_and_upwind_at_high():
    assert resolve_scheme("auto", 0.1, np.array([0.1, 0.05]), 1.0, 1.0) == "lax-wendroff"
    assert resolve_scheme("auto", 0.001, np.array([1.0, 0.0]), 1.0, 0.1) == "upwind"


def test_central_without_diffusion_is_refused():
    with pytest.raises(ValueError, match="unstable"):
        make_stepper(Grid(10, 10, 1.0), 0.0, (0.5, 0.0), 0.5, scheme="central")


def test_emission_adds_mass_at_the_given_rate():
    grid = Grid(60, 60, 1.0)
    rate = gaussian(grid, (30.0, 30.0), 3.0)
    z = np.zeros(grid.shape)
    make_stepper(grid, 0.1, (0.0, 0.0), 1.0, boundary="neumann", source=rate).advance(z, 10)
    assert z.sum() == pytest.approx(10 * rate.sum(), rel=1e-12)


def test_the_stability_limit_is_sharp():
    for scheme in SCHEMES:
        v = np.array([0.3, 0.2])
        limit = stable_dt(0.2, v, 1.0, scheme)
        at = Coefficients(0.2 * limit, v[0] * limit, v[1] * limit, scheme)
        over = Coefficients(0.2 * limit * 1.2, v[0] * limit * 1.2, v[1] * limit * 1.2, scheme)
        assert amplification_max(at) <= 1.0 + 1e-9
        assert amplification_max(over) > 1.0 + 1e-6


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_five_point_path_equals_numpy_reference(scheme, boundary):
    # No wind (and upwind in any wind) leaves the stencil's corners zero: the stepper then
    # takes its 5-point kernel, which must agree with the reference like the 9-point one.
    grid = Grid(15, 11, 0.5)
    rng = np.random.default_rng(7)
    stepper = make_stepper(grid, 0.05, (0.0, 0.0), 0.5, boundary, scheme, rng.random(grid.shape))
    z = rng.random(grid.shape)
    out = np.empty_like(z)
    stepper.substep(z, out)
    np.testing.assert_allclose(out, substep_reference(z, stepper), rtol=0, atol=1e-13)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("wind", [(0.3, 0.2), (-0.3, 0.2), (0.25, -0.35), (-0.2, -0.1)])
def test_outflow_kernel_equals_numpy_reference(scheme, wind):
    # Every wall is an outflow wall for some sign of the wind: all four are exercised.
    grid = Grid(14, 11, 0.8)
    rng = np.random.default_rng(3)
    stepper = make_stepper(grid, 0.05, wind, 0.5, "outflow", scheme, rng.random(grid.shape))
    z = rng.random(grid.shape)
    out = np.empty_like(z)
    stepper.substep(z, out)
    np.testing.assert_allclose(out, substep_reference(z, stepper), rtol=0, atol=1e-13)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_outflow_mass_balance_is_the_outward_wind_flux(scheme):
    # Interior faces conserve; the only change of mass is what the wind carries out through
    # the downwind walls, max(c·n, 0) z_wall per outer face (nothing comes in upwind).
    grid = Grid(20, 16, 1.0)
    cx, cy = 0.3, -0.2
    stepper = make_stepper(grid, 0.1, (cx, cy), 1.0, "outflow", scheme)
    assert stepper.substeps == 1
    z = np.random.default_rng(5).random(grid.shape)
    out = stepper.substep(z, np.empty_like(z))
    leaving = cx * z[-1, :].sum() + (-cy) * z[:, 0].sum()
    assert out.sum() == pytest.approx(z.sum() - leaving, rel=1e-13)


def test_outflow_without_wind_is_neumann():
    grid = Grid(16, 12, 0.5)
    z = np.random.default_rng(2).random(grid.shape)
    a = make_stepper(grid, 0.05, (0.0, 0.0), 0.5, "outflow").advance(z.copy(), 5)
    b = make_stepper(grid, 0.05, (0.0, 0.0), 0.5, "neumann").advance(z.copy(), 5)
    np.testing.assert_array_equal(a, b)


def _plume_into_the_east_wall(boundary: str, nx: int) -> np.ndarray:
    grid = Grid(nx, 41, 1.0)
    z = gaussian(grid, (40.0, 20.0), 4.0)
    make_stepper(grid, 0.1, (0.5, 0.0), 1.0, boundary).advance(z, 60)  # centre reaches x = 70
    return z


def test_plume_leaves_through_an_outflow_wall_without_piling_up():
    # A plume blown into the east wall (x = 70 on a 71-node grid): an outflow wall lets it
    # leave as if the domain went on (a grid twice as long is the reference); a Neumann wall
    # piles it up, a Dirichlet wall pins the wall to zero.
    free = _plume_into_the_east_wall("outflow", 141)[:71]
    outflow = _plume_into_the_east_wall("outflow", 71)
    neumann = _plume_into_the_east_wall("neumann", 71)
    start = gaussian(Grid(71, 41, 1.0), (40.0, 20.0), 4.0).sum()
    # Measured: 52.7 % of the mass left (free plume: 52.6 %), wall max 0.463 (free 0.460,
    # Neumann 3.57), largest difference from the free plume 0.6 % of its peak.
    assert outflow.sum() < 0.55 * start < neumann.sum()
    assert outflow.sum() == pytest.approx(free.sum(), rel=0.01)
    assert neumann.sum() == pytest.approx(start, rel=1e-12)
    wall = slice(64, 71)
    assert outflow[wall].max() < 0.2 * neumann[wall].max()
    assert outflow[wall].max() <= free[wall].max() * 1.02
    # Zero gradient: close to the free plume up to the wall.
    assert np.abs(outflow - free).max() < 0.012 * free.max()


@pytest.mark.parametrize("scheme", SCHEMES)
def test_the_boundary_changes_only_the_perimeter_and_outflow_only_downwind_walls(scheme):
    # One substep from the same field: the interior is the same whatever the walls;
    # Dirichlet zeroes the perimeter; outflow differs from Neumann only on the walls the
    # wind blows out through (east and south here), by exactly the outgoing flux.
    grid = Grid(15, 12, 0.6)
    z = np.random.default_rng(8).random(grid.shape)
    out = {}
    for boundary in BOUNDARIES:
        stepper = make_stepper(grid, 0.05, (0.2, -0.1), 0.5, boundary, scheme)
        out[boundary] = stepper.substep(z, np.empty_like(z))
    c = stepper.coefficients
    for boundary in ("neumann", "outflow"):
        np.testing.assert_array_equal(out[boundary][1:-1, 1:-1], out["dirichlet"][1:-1, 1:-1])
    assert not out["dirichlet"][[0, -1], :].any() and not out["dirichlet"][:, [0, -1]].any()
    diff = out["neumann"] - out["outflow"]
    expected = np.zeros_like(z)
    expected[-1, :] += c.cx * z[-1, :]
    expected[:, 0] += -c.cy * z[:, 0]
    np.testing.assert_allclose(diff, expected, rtol=0, atol=1e-14)
