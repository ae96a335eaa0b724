import numpy as np
import pytest

from fieldseek.experiment.metrics import (
    calibration,
    classify_sources,
    mapping_errors,
    match_sources,
    path_length,
)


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


def test_classify_sources_matches_each_declaration_to_its_nearest_source():
    true = np.array([[25.0, 25.0], [75.0, 30.0], [50.0, 78.0]])
    declared = np.array([[26.0, 25.0], [25.0, 27.3], [75.0, 30.5], [90.0, 95.0]])
    m = classify_sources(declared, true, radius=6.0)
    np.testing.assert_allclose(m.errors[:3], [1.0, 2.3, 0.5])
    np.testing.assert_array_equal(m.nearest, [0, 0, 1, 2])
    np.testing.assert_array_equal(m.found, [True, True, True, False])
    np.testing.assert_array_equal(m.duplicate, [False, True, False, False])
    assert (m.true_sources_found, m.duplicate_declarations, m.false_declarations) == (2, 1, 1)
    # One-to-one matching forces the duplicate onto the third source, 53 cells away.
    assert match_sources(declared[:3], true).max() > 50.0
    three = classify_sources(declared[:3], true, radius=6.0)
    np.testing.assert_allclose(three.errors, [1.0, 2.3, 0.5])
    assert (three.true_sources_found, three.duplicate_declarations) == (2, 1)
    empty = classify_sources(np.zeros((0, 2)), true, radius=6.0)
    assert empty.errors.size == 0 and empty.true_sources_found == 0


def test_classify_sources_measures_to_a_segment_and_per_declaration_positions():
    start = np.array([[[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]]])  # (S=3, Q=1, 2)
    end = np.array([[[10.0, 0.0]], [[10.0, 0.0]], [[0.0, 0.0]]])
    declared = np.array([[4.0, 3.0], [13.0, 4.0], [3.0, 4.0]])
    m = classify_sources(declared, start, end, radius=4.5)
    np.testing.assert_allclose(m.errors, [3.0, 5.0, 5.0])  # beside, beyond the end, a point
    np.testing.assert_array_equal(m.found, [True, False, False])


def test_error_sums_kernel_equals_numpy_sums():
    from fieldseek.experiment.metrics import error_sums_kernel

    rng = np.random.default_rng(4)
    truth, est = rng.normal(size=(23, 14)), rng.normal(size=(23, 14))
    abs_err, sq_err, mass = error_sums_kernel(truth, est)
    assert abs_err == pytest.approx(np.abs(truth - est).sum(), rel=1e-12)
    assert sq_err == pytest.approx(((truth - est) ** 2).sum(), rel=1e-12)
    assert mass == pytest.approx(np.abs(truth).sum(), rel=1e-12)


def test_calibration_on_signal_nodes_differs_from_all_nodes():
    # A 10x10 field with a 2x2 blob of signal; the map misses the blob by far more than 2σ,
    # and is exact (both 0) on the 96 far-field nodes, which any σ covers.
    truth = np.zeros((10, 10))
    truth[4:6, 4:6] = 10.0
    estimate = np.zeros_like(truth)
    estimate[4, 4] = 10.0          # one of the four signal nodes is right
    estimate[8, 8] = 0.5           # a spurious bump above 1% of the peak: a signal node too
    std = np.full_like(truth, 0.1)
    # all nodes: 96 far-field zeros (95 exact, the bump 0.5 > 0.2 not) + 1 blob node right
    assert calibration(truth, estimate, std, signal_only=False) == pytest.approx(96 / 100)
    # signal nodes: the 4 blob nodes and the bump; only the one exact blob node is covered
    assert calibration(truth, estimate, std) == pytest.approx(1 / 5)
    # a stack of snapshots gives one value each; a NaN σ (no σ) gives NaN
    stack = calibration(np.stack([truth, truth]), np.stack([estimate, truth]),
                        np.stack([std, std]))
    np.testing.assert_allclose(stack, [1 / 5, 1.0])
    assert np.isnan(calibration(truth, estimate, np.full_like(truth, np.nan)))


def test_calibration_of_an_all_zero_truth_and_map_is_nan_on_signal_nodes():
    z = np.zeros((5, 5))
    assert np.isnan(calibration(z, z, np.ones_like(z)))
    assert calibration(z, z, np.ones_like(z), signal_only=False) == 1.0
