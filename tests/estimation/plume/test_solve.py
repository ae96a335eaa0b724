"""The fit's small solves: compiled, readable and numpy's agree; singular is refused."""

import numpy as np
import pytest

from fieldseek.estimation.plume.solve import SingularError, solve_reference, solve_small


@pytest.mark.parametrize("n", [1, 3, 13, 43])
def test_compiled_and_readable_solves_equal_numpy(n):
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n)) + n * np.eye(n) * rng.uniform(0.1, 1.0)
    b = rng.standard_normal(n)
    expected = np.linalg.solve(a, b)
    np.testing.assert_allclose(solve_small(a, b), expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(solve_reference(a, b), expected, rtol=1e-9, atol=1e-12)
    many = rng.standard_normal((n, 3))
    np.testing.assert_allclose(solve_small(a, many), np.linalg.solve(a, many), rtol=1e-9,
                               atol=1e-12)
    a_copy = a.copy()
    solve_small(a, b)
    np.testing.assert_array_equal(a, a_copy)  # the input is not modified


def test_a_pivot_needing_system_and_a_singular_one():
    a = np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(solve_small(a, np.array([2.0, 3.0])), [3.0, 2.0])
    with pytest.raises(SingularError):
        solve_small(np.ones((2, 2)), np.ones(2))
    with pytest.raises(SingularError):
        solve_reference(np.ones((2, 2)), np.ones(2))
