"""Time one destination selection: Algorithm 1 (K = 36) and ``informative``'s.

Algorithm 1 on 100² and 1000² grids: the distance d = 30 cells and the visited trajectory
around the centre are the same on both grids, so the cost must not grow with the grid.

``informative`` (issue 11: at most 5 ms on the paper grid, growing no faster than the node
count) on the paper's domain (100 × 100 units) at spacing 1 (100² nodes) and 0.5 (200²
nodes): the same problem (two plumes, one found, the path so far, the same candidates) with
4 × the nodes. Its σ strip is sampled per node spacing and its σ and ẑ maps are read whole,
so it grows with the grid; its search runs on a planning grid fixed in domain units. Prints
the median time of one selection per grid and, for ``informative``, the ratio of the two
times beside the ratio of the node counts. Run:
``.venv/bin/python benchmarks/bench_destination.py``.
"""

from __future__ import annotations

import timeit
from dataclasses import dataclass

import numpy as np

from fieldseek.field.grid import Grid
from fieldseek.planning.analytic_loop import diamond
from fieldseek.planning.base import PlanningContext
from fieldseek.planning.destination import DestinationParams, select_destination
from fieldseek.planning.informative import CoveredObservation, InformativePlanner
from fieldseek.planning.search_cover import cover_shape, mark_cover
from fieldseek.planning.visited import VisitedMap

REPEATS = 7
NUMBER = 200
INFORMATIVE_NUMBER = 20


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


@dataclass
class _Map:
    mean: np.ndarray
    std: np.ndarray
    sources: np.ndarray


def informative_setup(spacing: float) -> tuple[InformativePlanner, CoveredObservation,
                                                PlanningContext]:
    """The paper's domain at ``spacing``: plumes at (20, 30) (found) and (80, 70), a path."""
    n = round(100.0 / spacing) + 1
    grid = Grid(n, n, spacing)
    x = np.arange(n)[:, None] * spacing
    y = np.arange(n)[None, :] * spacing
    mean = sum(10.0 * np.exp(-((x - a) ** 2 + (y - b) ** 2) / 128.0)
               for a, b in ((20.0, 30.0), (80.0, 70.0)))
    std = 0.002 * mean + 1e-4
    ctx = PlanningContext(grid=grid, speed=1.0, dt=1.0, margin=3.0,
                          start=np.array([10.0, 10.0]), scope_width=6.0, source_limit=None)
    planner = InformativePlanner()
    cover = planner.init(ctx, np.random.default_rng(0)).cover
    _, cell = cover_shape(grid.extent, planner.informative.detection)
    vm = VisitedMap(grid)
    path = np.linspace([10.0, 10.0], [30.0, 40.0], 40)
    for p in path:
        mark_cover(cover, cell, float(p[0]), float(p[1]), planner.informative.detection)
        vm.mark_polygon(diamond(p, 3.0))
    obs = CoveredObservation(40, path[-1], 1.0, np.zeros(2), np.eye(2), vm,
                             _Map(mean, std, np.array([[20.0, 30.0]])), cover=cover)
    return planner, obs, ctx


def time_informative(spacing: float) -> tuple[float, int]:
    planner, obs, ctx = informative_setup(spacing)
    rng = np.random.default_rng(0)
    planner.choose_destination(obs, ctx, rng)  # compile / warm up
    times = timeit.repeat(lambda: planner.choose_destination(obs, ctx, rng),
                          repeat=REPEATS, number=INFORMATIVE_NUMBER)
    return float(np.median(times)) / INFORMATIVE_NUMBER, ctx.grid.node_count


def main() -> None:
    small, large = time_one(100), time_one(1000)
    print(f"select_destination K=36 d=30: 100x100 {small * 1e6:8.1f} us")
    print(f"select_destination K=36 d=30: 1000x1000 {large * 1e6:6.1f} us")
    print(f"ratio 1000^2 / 100^2: {large / small:.2f}  (target: ~1, and < 1 ms each)")
    (a, na), (b, nb) = time_informative(1.0), time_informative(0.5)
    side_a, side_b = round(na ** 0.5), round(nb ** 0.5)
    print(f"informative choose_destination: {side_a}x{side_a} {a * 1e3:6.2f} ms")
    print(f"informative choose_destination: {side_b}x{side_b} {b * 1e3:6.2f} ms")
    print(f"ratio {side_b}^2 / {side_a}^2: {b / a:.2f} against a node ratio of {nb / na:.2f}  "
          "(target: <= 5 ms on the paper grid, ratio <= node ratio)")


if __name__ == "__main__":
    main()
