"""PDE stepper speed: ns per node per step, with ratios measured in this one run.

Run: ``.venv/bin/python benchmarks/bench_pde.py`` (or ``make bench``). Set
``NUMBA_NUM_THREADS=1`` for the one-thread figures the targets speak of (``make bench`` does).

Compared, on the same grid and PDE (θ = 0.1, v = [0.1, 0.05], Dirichlet):
our compiled stepper, the numpy reference (``substep_reference``), ``np.copyto`` of the same
array (the memory-bandwidth bound: one read and one write stream), and py-pde's numba explicit
Euler stepper when py-pde is installed (the ``bench`` extra).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from fieldseek.field.grid import Grid
from fieldseek.field.pde import make_stepper, substep_reference

THETA, WIND, DT = 0.1, (0.1, 0.05), 1.0
SIZES = (256, 1024)


def per_step_seconds(step: Callable[[], object], min_seconds: float = 0.4) -> float:
    """Best of several timed batches: seconds per call."""
    step()
    best = np.inf
    for _ in range(5):
        n, start = 0, time.perf_counter()
        while True:
            step()
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed > min_seconds / 5:
                break
        best = min(best, elapsed / n)
    return float(best)


def pypde_step(n: int) -> Callable[[], object] | None:
    """One Euler step of py-pde's numba stepper on the same PDE, or None without py-pde."""
    try:
        import pde
        from pde.solvers import EulerSolver
    except ImportError:
        return None
    grid = pde.CartesianGrid([[0, n], [0, n]], [n, n])
    state = pde.ScalarField.random_uniform(grid)
    eq = pde.PDE({"c": f"{THETA} * laplace(c) - {WIND[0]} * d_dx(c) - {WIND[1]} * d_dy(c)"},
                 bc={"value": 0})
    solver = EulerSolver(eq, backend="numba", adaptive=False)
    stepper = solver.make_stepper(state, dt=DT)
    clock = [0.0]

    def step() -> object:
        clock[0] = stepper(state, clock[0], clock[0] + DT)
        return state

    return step


def main() -> None:
    rows: dict[int, dict[str, float]] = {}
    for n in SIZES:
        grid = Grid(n, n, 1.0)
        z = np.random.default_rng(0).random(grid.shape)
        out = np.empty_like(z)
        stepper = make_stepper(grid, THETA, WIND, DT)
        timings = {
            "fieldseek": per_step_seconds(lambda s=stepper, z=z, o=out: s.substep(z, o)),
            "numpy reference": per_step_seconds(lambda s=stepper, z=z: substep_reference(z, s)),
            "np.copyto": per_step_seconds(lambda z=z, o=out: np.copyto(o, z)),
        }
        other = pypde_step(n)
        if other is not None:
            timings["py-pde numba"] = per_step_seconds(other)
        rows[n] = {k: v / grid.node_count * 1e9 for k, v in timings.items()}
        print(f"\n{n}x{n} grid, scheme {stepper.scheme}: ns per node per step")
        base = rows[n]["fieldseek"]
        for name, ns in rows[n].items():
            print(f"  {name:16s} {ns:8.3f}   ({ns / base:6.2f}x fieldseek)")
    big, small = rows[SIZES[1]], rows[SIZES[0]]
    print("\nTargets")
    print(f"  fieldseek / copyto bound at {SIZES[1]}²: "
          f"{big['fieldseek'] / big['np.copyto']:.2f} (target <= 1.5)")
    if "py-pde numba" in big:
        print(f"  py-pde / fieldseek at {SIZES[1]}²: "
              f"{big['py-pde numba'] / big['fieldseek']:.2f} (target >= 3)")
    ratio = big["fieldseek"] * SIZES[1] ** 2 / (small["fieldseek"] * SIZES[0] ** 2)
    print(f"  cost per step {SIZES[1]}² / {SIZES[0]}²: {ratio:.1f} "
          f"(linear: {(SIZES[1] / SIZES[0]) ** 2:.0f}, target within 20%)")


if __name__ == "__main__":
    main()
