import numpy as np
import pytest

from fieldseek.experiment.metrics import mapping_errors, match_sources, path_length


def test_mapping_error_of_perfect_and_zero_estimates():
    z = np.random.default_rng(0).random((30, 20)) - 0.2
    assert mapping_errors(z, z.copy()) == (0.0, 0.0, 0.0)
    e, normalised, rmse = mapping_errors(z, np.zeros_like(z))
    assert e == pytest.approx(np.abs(z).sum(), rel=1e-12)
    assert normalised == pytest.approx(1.0)
    assert rmse == pytest.approx(np.sqrt(np.mean(z**2)))


def test_mapping_error_is_the_sum_of_absolute_differences():
    rng = np.random.default_rng(1)
    z, zh = rng.random((17, 11)), rng.random((17, 11))
    e, normalised, _ = mapping_errors(z, zh)
    assert e == pytest.approx(np.abs(z - zh).sum(), rel=1e-12)
    assert normalised == pytest.approx(e / np.abs(z).sum(), rel=1e-12)


def test_match_sources_is_the_optimal_assignment():
    true = np.array([[0.0, 0.0], [10.0, 0.0]])
    declared = np.array([[9.0, 0.0], [1.0, 0.0], [50.0, 50.0]])
    np.testing.assert_allclose(sorted(match_sources(declared, true)), [1.0, 1.0])
    assert match_sources(np.zeros((0, 2)), true).size == 0


def test_path_length():
    assert path_length(np.array([[0, 0], [3, 4], [3, 5]])) == pytest.approx(6.0)
    assert path_length(np.array([[1.0, 1.0]])) == 0.0
