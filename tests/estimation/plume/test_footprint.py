"""The footprint: the last reading per node, queried in a source's reach as brute force does."""

import numpy as np

from fieldseek.estimation.plume.footprint import Footprint
from fieldseek.estimation.plume.model import KIND_EMITTER, KIND_PLUME


def test_distances_in_a_sources_reach_equal_the_brute_force_over_the_last_readings():
    rng = np.random.default_rng(7)
    shape, spacing = (40, 30), 1.0
    foot = Footprint.empty(shape, spacing)
    last: dict[tuple[int, int], tuple[float, float, float]] = {}
    for k in range(60):
        xy = rng.uniform([0.0, 0.0], [39.0, 29.0], (5, 2))
        foot.record(xy, float(k))
        for x, y in xy:
            last[(int(np.rint(x)), int(np.rint(y)))] = (float(k), x, y)
    theta, v, t = 0.1, np.array([0.05, -0.03]), 60.0
    for kind in (KIND_PLUME, KIND_EMITTER):
        src = np.array([20.0, 15.0, np.log(3.0), 1.0, 0.1])
        d2, times = foot.distance2(src, kind, theta, v, t, radius=2.0)
        ts = np.array([a[0] for a in last.values()])
        xs = np.array([a[1] for a in last.values()])
        ys = np.array([a[2] for a in last.values()])
        shift = ts if kind == KIND_PLUME else 0.0
        brute = ((xs - (src[0] + v[0] * shift)) ** 2 + (ys - (src[1] + v[1] * shift)) ** 2) / (
            np.exp(2 * src[2]) + 2 * theta * ts)
        near = brute <= 4.0
        # Every reading within the radius is found (the box may hold farther ones too).
        assert np.isclose(d2.min(), brute.min())
        np.testing.assert_allclose(np.sort(d2[d2 <= 4.0]), np.sort(brute[near]))
        assert times[d2 <= 4.0].max() == ts[near].max()
    assert not np.isfinite(Footprint.empty(shape, spacing).time).any()
