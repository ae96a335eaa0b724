"""The readings that left the fit's window: their quadratic, its structure moves, the fit."""

import numpy as np

from fieldseek.estimation.plume.fit import Bounds, History, Model, lm_fit, marginalise
from fieldseek.estimation.plume.model import KIND_PLUME, mirrors, predict_kernel, quadrature
from fieldseek.estimation.plume.prior import Prior
from fieldseek.field.grid import Grid

QUAD = quadrature(12)


def _rows(rng, m, p):
    return rng.standard_normal((m, p)), rng.standard_normal(m), rng.uniform(1.0, 4.0, m)


def test_folded_rows_give_their_exact_linearised_sum_of_squares_wherever_they_were_centred():
    rng = np.random.default_rng(0)
    p = 13
    prior = Prior.empty(p)
    parts = []
    for _ in range(3):  # each batch linearised at its own point
        at = rng.standard_normal(p)
        jac, resid, w = _rows(rng, 7, p)
        prior.fold(at, jac, resid, w)
        parts.append((at, jac, resid, w))
    for _ in range(5):
        theta = rng.standard_normal(p)
        direct = sum(float(w @ (r - j @ (theta - at)) ** 2) for at, j, r, w in parts)
        assert np.isclose(prior.value(theta), direct, rtol=1e-10)
        # −∇Q/2 by differences.
        eps = 1e-6
        grad = np.array([(prior.value(theta + eps * e) - prior.value(theta - eps * e))
                         / (2 * eps) for e in np.eye(p)])
        np.testing.assert_allclose(prior.descent(theta), -0.5 * grad, rtol=1e-5, atol=1e-6)
    assert prior.count == sum(float(w.sum()) for *_, w in parts)


def test_a_new_source_adds_nothing_and_a_dropped_one_is_conditioned_on_no_amplitude():
    rng = np.random.default_rng(1)
    s = 2
    p = 5 * s + 3
    prior = Prior.empty(p)
    at = rng.standard_normal(p)
    prior.fold(at, *_rows(rng, 30, p))
    theta = rng.standard_normal(p)
    grown = prior.copy()
    row = rng.standard_normal(5)
    grown.add_source(row)
    for new in (row, rng.standard_normal(5)):  # whatever the new source's parameters
        vec = np.concatenate([theta[:5 * s], new, theta[5 * s:]])
        assert np.isclose(grown.value(vec), prior.value(theta), rtol=1e-12)
    # Drop source 0: Q of the rest equals Q with its A and R at zero.
    dropped = prior.copy()
    dropped.drop_source(0, theta[:5])
    held = theta.copy()
    held[3:5] = 0.0
    assert np.isclose(dropped.value(theta[5:]), prior.value(held), rtol=1e-10)


def _synthetic(truth, grid, steps, rng):
    hist = History.allocate(8)
    geom = np.array([grid.spacing, grid.nx, grid.ny, 0.0, 0.0,
                     *mirrors(grid.extent, grid.spacing, "dirichlet"), 1.0])
    for k in range(steps):
        centre = np.array([30.0, 32.0]) + 8.0 * np.array([np.cos(k / 8.0), np.sin(k / 8.0)])
        pts = centre + np.array([[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]])
        out = np.empty(4)
        predict_kernel(truth.src, truth.kinds, truth.glob(), pts[:, 0].copy(),
                       pts[:, 1].copy(), np.full(4, float(k)), geom, *QUAD, out,
                       np.empty((0, 0)), False)
        hist.append(pts, float(k), out + 0.05 * rng.standard_normal(4), np.zeros(4))
    return hist, geom


def test_a_windowed_fit_with_its_prior_recovers_what_the_whole_history_does():
    grid = Grid(60, 60, 1.0)
    truth = Model(np.array([[28.0, 31.0, np.log(6.0), 8.0, 0.0]]), np.array([KIND_PLUME]),
                  0.1, np.zeros(2))
    bounds = Bounds(np.zeros(2), np.array(grid.extent), (np.log(0.5), np.log(30.0)),
                    (np.log(0.005), np.log(2.0)), 1.0)
    start = np.array([[26.0, 33.0, np.log(5.0), 6.0, 0.0]])
    full_hist, geom = _synthetic(truth, grid, 200, np.random.default_rng(3))
    whole = Model(start.copy(), np.array([KIND_PLUME]), 0.1, np.zeros(2))
    whole_fit = lm_fit(whole, full_hist, 0.05, ("diffusion",), bounds, geom, QUAD, 40)
    # The same readings arriving step by step, the fit keeping 60 of them (15 steps).
    hist = History.allocate(8)
    online = Model(start.copy(), np.array([KIND_PLUME]), 0.1, np.zeros(2))
    d = full_hist.data
    for k in range(200):
        sl = slice(4 * k, 4 * k + 4)
        hist.append(np.stack([d[0, sl], d[1, sl]], axis=1), float(k), d[3, sl], np.zeros(4))
        marginalise(online, hist, 60, geom, QUAD)
        fit = lm_fit(online, hist, 0.05, ("diffusion",), bounds, geom, QUAD, 2)
    assert hist.size == 60 and online.prior is not None and online.prior.count == 740
    assert fit.n == 800  # the BIC's N counts every reading
    np.testing.assert_allclose(online.src, whole.src, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(online.theta, whole.theta, rtol=5e-3)
    assert abs(fit.chi2 - whole_fit.chi2) < 0.05 * whole_fit.chi2
    # Without the prior the window alone pins the plume down far less well.
    alone = Model(start.copy(), np.array([KIND_PLUME]), 0.1, np.zeros(2))
    alone_fit = lm_fit(alone, hist, 0.05, ("diffusion",), bounds, geom, QUAD, 40)
    assert np.trace(np.linalg.inv(alone_fit.normal)) > 3.0 * np.trace(np.linalg.inv(fit.normal))
