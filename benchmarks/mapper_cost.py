"""Cost of a mapper step, as ratios measured in one process (issue 22's mapper targets).

Run: ``PYTHONPATH=src .venv/bin/python benchmarks/mapper_cost.py [--seeds 2] [--out DIR]``.

Every figure is a ratio of CPU seconds per mapper step (update + forecast, timed around the
mapper on the process's CPU clock, :class:`CpuTimedMapper`: a wall-clock step on a loaded
machine includes other processes' time slices) of episodes run here, in this process, the two
sides of a ratio back to back for each seed, so that the load of a shared machine cancels: the
median over seeds of the ratio of the episodes' median steps (the mean over a step range for
the growth ratio). Printed beside each target of the issue:

``plume / paper``, ``enkf / paper``
    on ``paper`` (100², ``proposed``), ≤ 10;
``plume 301–1200 / 1–300``
    mean step over steps 301–1200 of a 1200-step ``paper`` episode (``lawnmower``, which
    covers Ω and does not stop early) over its mean of steps 1–300, ≤ 1.2;
``plume worst / median``
    the worst single step of those episodes over their median step, ≤ 10;
``plume 8 / 2 sources``
    ``paper`` with 8 true sources (``max_sources`` 8) over the 2 of ``paper``, ≤ 2.5;
``camera / point``
    ``robots.sensing = "camera"``, ``camera_half_width = 3`` over point readings, per mapper,
    ≤ 2;
``enkf 400² / 100²``
    ``paper`` on a 400² grid (the sources where they are) over 100², ≤ 18.

``--out DIR`` writes the table as ``mapper_cost.md`` there (atomically); nothing is written
otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import fieldseek as fs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reconstruction import TimedMapper  # noqa: E402


class CpuTimedMapper(TimedMapper):
    """:class:`reconstruction.TimedMapper` on this process's CPU clock.

    On a shared machine a wall-clock step may include a few scheduler slices of other
    processes (30-40 ms against a ~1 ms step): the CPU time of the step is its cost.
    """

    def update(self, state: Any, readings: Any, ctx: Any) -> Any:
        """The inner update, CPU-timed."""
        start = time.process_time()
        out = self.inner.update(state, readings, ctx)
        self.worst.append(time.process_time() - start)
        return out

    def forecast(self, state: Any, ctx: Any) -> Any:
        """The inner forecast, CPU-timed with the step's update."""
        start = time.process_time()
        out = self.inner.forecast(state, ctx)
        self.worst[-1] += time.process_time() - start
        return out

#: Steps of the episodes timed (the growth ratio uses LONG_STEPS; the 400² run SHORT_STEPS).
STEPS, LONG_STEPS, SHORT_STEPS = 300, 1200, 60
#: The early and the late range of the growth ratio (1-based steps, inclusive).
EARLY, LATE = (1, 300), (301, 1200)
#: Eight sources over the 100² square (amplitude 10, width 8, as ``paper``'s two).
EIGHT = [[20.0, 30.0], [80.0, 70.0], [25.0, 75.0], [75.0, 25.0], [50.0, 50.0],
         [50.0, 15.0], [15.0, 55.0], [85.0, 45.0]]
#: The issue's targets: (label, bound).
TARGETS = {"plume / paper": 10.0, "enkf / paper": 10.0, "plume 301-1200 / 1-300": 1.2,
           "plume worst / median": 10.0, "plume worst / median, from step 2": 10.0,
           "plume 8 / 2 sources": 2.5,
           "plume camera / point": 2.0, "enkf camera / point": 2.0,
           "enkf 400² / 100²": 18.0}


def step_seconds(sc: fs.Scenario, method: str, seed: int, strategy: str = "proposed",
                 steps: int = STEPS) -> np.ndarray:
    """Seconds of each mapper step (update + forecast) of one episode, shape (K,)."""
    mapper = sc.with_overrides({"estimation.method": method}).estimation.mapper
    timer = CpuTimedMapper(mapper)
    fs.run_episode(sc, strategy=strategy, seed=seed, steps=steps, mapper=timer)
    return np.asarray(timer.worst[1:])


def paired(a: tuple[fs.Scenario, str], b: tuple[fs.Scenario, str], seeds: list[int],
           **kw: Any) -> float:
    """Median over seeds of (median step of ``a``) / (median step of ``b``), run in turn.

    Each seed runs ``a`` then ``b`` back to back, so that a change of the machine's load
    between measures does not enter the ratio.
    """
    ratios = [np.median(step_seconds(*a, s, **kw)) / np.median(step_seconds(*b, s, **kw))
              for s in seeds]
    return float(np.median(ratios))


def measure(seeds: list[int]) -> dict[str, float]:
    """Every ratio of :data:`TARGETS`, measured now."""
    paper = fs.load_scenario("paper")
    out: dict[str, float] = {}
    steps: dict[str, list[float]] = {m: [] for m in ("paper", "plume", "enkf")}
    ratios: dict[str, list[float]] = {"plume": [], "enkf": []}
    for s in seeds:
        for m in steps:
            steps[m].append(float(np.median(step_seconds(paper, m, s))))
        for m in ratios:
            ratios[m].append(steps[m][-1] / steps["paper"][-1])
    out["plume / paper"] = float(np.median(ratios["plume"]))
    out["enkf / paper"] = float(np.median(ratios["enkf"]))
    growth, spikes, later = [], [], []
    for s in seeds:
        t = step_seconds(paper, "plume", s, strategy="lawnmower", steps=LONG_STEPS)
        growth.append(t[LATE[0] - 1: LATE[1]].mean() / t[EARLY[0] - 1: EARLY[1]].mean())
        spikes.append(t.max() / np.median(t))
        later.append(t[1:].max() / np.median(t))  # the first step loads the compiled kernels
    out["plume 301-1200 / 1-300"] = float(np.median(growth))
    out["plume worst / median"] = float(np.max(spikes))
    out["plume worst / median, from step 2"] = float(np.max(later))
    eight = paper.with_overrides({
        "field.sources": [{"position": p, "amplitude": 10.0, "width": 8.0} for p in EIGHT],
        "estimation.plume.max_sources": 8})
    two = paper.with_overrides({"estimation.plume.max_sources": 8})
    out["plume 8 / 2 sources"] = paired((eight, "plume"), (two, "plume"), seeds)
    camera = paper.with_overrides({"robots.sensing": "camera", "robots.camera_half_width": 3.0})
    for m in ("plume", "enkf"):
        out[f"{m} camera / point"] = paired((camera, m), (paper, m), seeds)
    big = paper.with_overrides({"domain.size": [400, 400]})
    out["enkf 400² / 100²"] = paired((big, "enkf"), (paper, "enkf"), seeds, steps=SHORT_STEPS)
    for m in steps:
        out[f"{m} step, ms"] = 1e3 * float(np.median(steps[m]))
    return out


def table(ratios: dict[str, float]) -> str:
    """The ratios as a markdown table with the targets beside them."""
    lines = ["| measure | measured | target | met |", "|---|---|---|---|"]
    for name, value in ratios.items():
        bound = TARGETS.get(name)
        if bound is None:
            lines.append(f"| {name} | {value:.3f} | | |")
        else:
            lines.append(f"| {name} | {value:.2f} | ≤ {bound:g} | "
                         f"{'yes' if value <= bound else 'no'} |")
    return "\n".join(lines)


def write_atomic(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` to ``folder / name`` through a temporary file in the same folder."""
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text + "\n")
    target = folder / name
    os.replace(tmp, target)
    return target


def main() -> None:
    """Measure, print and (with ``--out``) write the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=2, help="seeds per measure [2]")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for mapper_cost.md (nothing written without it)")
    args = parser.parse_args()
    if args.seeds < 1:
        raise SystemExit("--seeds must be at least 1")
    text = table(measure(list(range(args.seeds))))
    print(text, flush=True)
    if args.out is not None:
        print(f"wrote {write_atomic(args.out, 'mapper_cost.md', text)}")


if __name__ == "__main__":
    main()
