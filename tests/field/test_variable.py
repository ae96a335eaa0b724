"""The variable-coefficient stepper: equal to its numpy reference and to the constant
stepper's upwind scheme, conservative, positive, and obeying the maximum principle."""

import numpy as np
import pytest

from fieldseek.field.grid import Grid
from fieldseek.field.pde import make_stepper
from fieldseek.field.variable import (
    WindTable,
    make_variable_stepper,
    stable_substep,
    variable_substep_reference,
)

GRID = Grid(23, 17, 0.7)
BOUNDARIES = ("dirichlet", "neumann", "outflow")


def _uniform(v):
    return np.broadcast_to(np.asarray(v, dtype=float)[:, None, None], (2, *GRID.shape))


def _random_fields(seed):
    rng = np.random.default_rng(seed)
    theta = 0.02 + 0.4 * rng.random(GRID.shape)
    wind = rng.normal(0.0, 0.5, (2, *GRID.shape))
    return rng.random(GRID.shape), theta, wind


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_kernel_equals_the_numpy_reference(boundary):
    z, theta, wind = _random_fields(1)
    stepper = make_variable_stepper(GRID, theta, wind, 1.0, boundary,
                                    source=np.random.default_rng(2).random(GRID.shape))
    out = np.empty_like(z)
    stepper.substep(z, out)
    np.testing.assert_allclose(out, variable_substep_reference(z, stepper), rtol=0, atol=1e-13)


def test_a_wind_table_is_followed_and_equals_the_reference():
    z, theta, _ = _random_fields(3)
    table = WindTable(np.array([0.0, 10.0]), np.array([[0.6, 0.0], [0.0, -0.6]]))
    stepper = make_variable_stepper(GRID, theta, table, 2.0, "outflow")
    out = np.empty_like(z)
    for _ in range(3 * stepper.substeps):
        stepper.substep(z, out)
    h = stepper.h
    t_mid = (3 * stepper.substeps - 0.5) * h  # the last substep's middle
    np.testing.assert_allclose(stepper.wind[:, 0, 0], table.at(t_mid))
    np.testing.assert_allclose(out, variable_substep_reference(z, stepper), atol=1e-13)
    assert table.at(-5.0) == (0.6, 0.0) and table.at(50.0) == (0.0, -0.6)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_constant_coefficients_equal_the_constant_upwind_stepper(boundary):
    z = _random_fields(4)[0]
    variable = make_variable_stepper(GRID, np.full(GRID.shape, 0.15), _uniform([0.3, -0.2]),
                                     1.5, boundary)
    constant = make_stepper(GRID, 0.15, (0.3, -0.2), 1.5, boundary, "upwind")
    assert variable.substeps == constant.substeps
    np.testing.assert_allclose(variable.advance(z.copy(), 5), constant.advance(z.copy(), 5),
                               rtol=0, atol=1e-12)


def test_zero_flux_walls_conserve_mass_with_any_theta_and_wind():
    z, theta, wind = _random_fields(5)
    stepper = make_variable_stepper(GRID, theta, wind, 3.0, "neumann")
    assert stepper.substeps > 1
    total = z.sum()
    out = stepper.advance(z.copy(), 20)
    assert out.sum() == pytest.approx(total, rel=1e-12)
    assert out.min() >= 0.0  # positive under the substep limit, whatever the wind


def test_maximum_principle_with_a_variable_theta_and_a_divergence_free_wind():
    # Open walls: a uniform wind (changing in time) carries mass out or brings clean air in,
    # so the maximum never grows and nothing goes negative; zero-flux walls and no wind: the
    # maximum never grows and the minimum never falls.
    z, theta, _ = _random_fields(6)
    table = WindTable(np.array([0.0, 4.0, 8.0]), np.array([[0.5, 0.1], [-0.3, 0.4], [0, 0]]))
    stepper = make_variable_stepper(GRID, theta, table, 1.0, "outflow")
    still = make_variable_stepper(GRID, theta, _uniform([0.0, 0.0]), 1.0, "neumann")
    calm = z.copy()
    hi = z.max()
    lo_calm, hi_calm = z.min(), z.max()
    for _ in range(10):
        stepper.advance(z, 1)
        still.advance(calm, 1)
        assert z.min() >= 0.0 and z.max() <= hi + 1e-14
        assert calm.min() >= lo_calm - 1e-14 and calm.max() <= hi_calm + 1e-14
        hi, lo_calm, hi_calm = z.max(), calm.min(), calm.max()
    assert hi_calm - lo_calm < 0.5 * (_random_fields(6)[0].max() - _random_fields(6)[0].min())
    # and the substep is chosen from the table's fastest row and the largest θ
    fastest = _uniform(table.fastest)
    assert stepper.stability_limit == stable_substep(theta, fastest[0], fastest[1],
                                                     GRID.spacing, "outflow")


def test_a_large_theta_or_wind_substeps_below_the_limit_and_stays_bounded():
    z, theta, wind = _random_fields(7)
    stepper = make_variable_stepper(GRID, 40.0 * theta, 10.0 * wind, 1.0, "dirichlet")
    assert stepper.substeps * stepper.stability_limit >= stepper.dt
    out = stepper.advance(z.copy(), 3)
    assert np.all(np.isfinite(out)) and out.min() >= 0.0 and out[0].max() == 0.0
    with pytest.raises(ValueError, match="θ must be >= 0"):
        make_variable_stepper(GRID, -theta, wind, 1.0, "neumann")
