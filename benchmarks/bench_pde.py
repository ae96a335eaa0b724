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


def interleaved_seconds(steps: dict[str, Callable[[], object]], rounds: int = 15,
                        batch_seconds: float = 0.05) -> dict[str, float]:
    """Seconds per call of each candidate: the best batch over rounds taken in turn.

    Interleaving puts every candidate under the same machine conditions (frequency, other
    load), so the printed ratios are measured side by side rather than minutes apart.
    """
    calls: dict[str, int] = {}
    for name, step in steps.items():  # warm up and size each batch to ~batch_seconds
        step()
        start, n = time.perf_counter(), 0
        while time.perf_counter() - start < batch_seconds:
            step()
            n += 1
        calls[name] = max(n, 1)
    best = dict.fromkeys(steps, np.inf)
    for _ in range(rounds):
        for name, step in steps.items():
            start = time.perf_counter()
            for _ in range(calls[name]):
                step()
            best[name] = min(best[name], (time.perf_counter() - start) / calls[name])
    return {k: float(v) for k, v in best.items()}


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
        candidates: dict[str, Callable[[], object]] = {
            "fieldseek": lambda s=stepper, z=z, o=out: s.substep(z, o),
            "numpy reference": lambda s=stepper, z=z: substep_reference(z, s),
            "np.copyto": lambda z=z, o=out: np.copyto(o, z),
        }
        other = pypde_step(n)
        if other is not None:
            candidates["py-pde numba"] = other
        timings = interleaved_seconds(candidates)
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
