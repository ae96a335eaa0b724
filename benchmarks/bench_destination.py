"""Time one destination selection (Algorithm 1, K = 36) on 100² and 1000² grids.

The distance d = 30 cells and the visited trajectory around the centre are the same on both
grids, so the cost must not grow with the grid. Prints the median time of one selection per
grid and their ratio. Run: ``.venv/bin/python benchmarks/bench_destination.py``.
"""

from __future__ import annotations

import timeit

import numpy as np

from fieldseek.field.grid import Grid
from fieldseek.planning._harness import diamond
from fieldseek.planning.destination import DestinationParams, select_destination
from fieldseek.planning.visited import VisitedMap

REPEATS = 7
NUMBER = 200


def setup(n: int) -> tuple[np.ndarray, VisitedMap]:
    grid = Grid(n, n, 1.0)
    vm = VisitedMap(grid)
    centre = np.array([50.0, 50.0])
    angles = np.linspace(0, 4 * np.pi, 200)
    for a in angles:  # a spiral of Γ around the centre, identical on both grids
        vm.mark_polygon(diamond(centre + a * np.array([np.cos(a), np.sin(a)]), 3.0))
    return centre, vm


def time_one(n: int) -> float:
    centre, vm = setup(n)
    params = DestinationParams(distance=30.0, candidates=36)
    rng = np.random.default_rng(0)
    select_destination(centre, vm, 3.0, params, rng)  # compile / warm up
    times = timeit.repeat(lambda: select_destination(centre, vm, 3.0, params, rng),
                          repeat=REPEATS, number=NUMBER)
    return float(np.median(times)) / NUMBER


def main() -> None:
    small, large = time_one(100), time_one(1000)
    print(f"select_destination K=36 d=30: 100x100 {small * 1e6:8.1f} us")
    print(f"select_destination K=36 d=30: 1000x1000 {large * 1e6:6.1f} us")
    print(f"ratio 1000^2 / 100^2: {large / small:.2f}  (target: ~1, and < 1 ms each)")


if __name__ == "__main__":
    main()
