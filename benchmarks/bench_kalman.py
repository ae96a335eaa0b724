"""Time one cooperative-KF step (predict + update) for N = 4 robots on one core.

Run: ``.venv/bin/python benchmarks/bench_kalman.py``. Prints the median over many repeats
and its ratio to the 20 µs per-step target.
"""

from __future__ import annotations

import time

import numpy as np

from fieldseek.estimation import CooperativeKF, init, predict, update
from fieldseek.robots import formation_offsets

TARGET_US = 20.0
STEPS_PER_REPEAT = 2000
REPEATS = 25
WARMUP_STEPS = 200


def _one_repeat(params, state, offsets, readings, step, advection, steps):
    """Shuttle the centre back and forth by ``±step``: a real move each step, bounded."""
    here, there = state.centre.copy(), state.centre + step
    legs = ((step, there + offsets), (-step, here + offsets))
    start = time.perf_counter()
    for k in range(steps):
        move, positions = legs[k % 2]
        state = predict(state, params, move, 1.0, 0.1, advection)
        state = update(state, params, state.centre, positions, readings)
    return (time.perf_counter() - start) / steps * 1e6, state


def main() -> None:
    params = CooperativeKF(0.05)
    rng = np.random.default_rng(0)
    offsets = formation_offsets(4, 3.0)
    state = init(params, np.array([50.0, 50.0]))
    step, advection = np.array([0.6, 0.8]), np.zeros(2)
    readings = 1.0 + 0.05 * rng.standard_normal(4)
    _, state = _one_repeat(params, state, offsets, readings, step, advection, WARMUP_STEPS)
    times = []
    for _ in range(REPEATS):
        us, state = _one_repeat(params, state, offsets, readings, step, advection,
                                STEPS_PER_REPEAT)
        times.append(us)
    median = float(np.median(times))
    print(f"cooperative KF predict+update, N=4: {median:.2f} us/step (median of {REPEATS}"
          f" x {STEPS_PER_REPEAT} steps); ratio to {TARGET_US:.0f} us target: "
          f"{median / TARGET_US:.2f}")


if __name__ == "__main__":
    main()
