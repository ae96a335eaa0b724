"""The study reads a short budget off a long run: nothing in an episode depends on its budget."""

import numpy as np

import fieldseek as fs


def test_a_short_run_is_the_first_steps_of_a_long_one(small_scenario):
    sc = small_scenario.with_overrides({"estimation.method": "plume"})
    short = fs.run_episode(sc, strategy="informative", seed=3, steps=40)
    long = fs.run_episode(sc, strategy="informative", seed=3, steps=80)
    np.testing.assert_array_equal(short.normalized_error, long.normalized_error[:41])
    np.testing.assert_array_equal(short.center, long.center[:41])
    early = long.source_steps <= 40
    np.testing.assert_array_equal(short.sources_found, long.sources_found[early])
