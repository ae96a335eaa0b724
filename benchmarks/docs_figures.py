"""Redraw the committed figures of ``docs/figures`` (``make figures``).

Run: ``.venv/bin/python benchmarks/docs_figures.py --out docs/figures [--workers 2]
[--paper-only]``.

The paper's Figs. 3 and 4 come from ``fieldseek run paper --method paper`` (seed 0), Fig. 5
from 20 seeds of proposed, lawn-mower and random with the paper's mapper (the README's "The
paper's claim, reproduced"). Unless ``--paper-only``, the studies the README cites then redraw
their own figures into the same folder: ``informative_study.py`` (``informative_em_*.png``,
with ``plume`` and, on ``non-gaussian``, ``enkf``) and ``reconstruction.py curves``
(``reconstruction_error.png``); those take many minutes on 2 cores. Every figure comes from
episodes run here.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

import fieldseek as fs
from fieldseek.plotting import (
    draw_concentration,
    draw_mapping_error,
    draw_trajectory,
    save_figure,
)
from fieldseek.studies.compare import compare_strategies

HERE = Path(__file__).resolve().parent
#: Seeds of the paper's Fig. 5 (as in the README's table).
FIG5_SEEDS = 20
#: The strategies of the paper's Fig. 5.
FIG5_STRATEGIES = ("proposed", "lawnmower", "random")


def paper_figures(out: Path, workers: int) -> list[Path]:
    """Figs. 3, 4 and 5 of the paper, with its own mapper, into ``out``."""
    sc = fs.load_scenario("paper", {"estimation.method": "paper"})
    res = fs.run_episode(sc, strategy="proposed", seed=0)
    paths = [save_figure(draw_trajectory(res), out / "paper_fig3_trajectory.png"),
             save_figure(draw_concentration(res), out / "paper_fig4_concentration.png")]
    doc = compare_strategies(sc, FIG5_STRATEGIES, range(FIG5_SEEDS), workers)
    arms = doc["strategies"]
    curves = {n: np.array(a["mean_curve"]) for n, a in arms.items()}
    bands = {n: (np.array(a["band95"][0]), np.array(a["band95"][1])) for n, a in arms.items()}
    title = (f"paper / {', '.join(FIG5_STRATEGIES)} / mapper paper:\n"
             f"mean mapping error over {FIG5_SEEDS} seeds (95% band)")
    paths.append(save_figure(draw_mapping_error(curves, sc.field.dt, bands, title),
                             out / "paper_fig5_mapping_error.png"))
    return paths


def study_figures(out: Path, workers: int) -> None:
    """The studies' own figures (they print their tables too)."""
    py = sys.executable
    runs = [
        [py, str(HERE / "informative_study.py"), "--workers", str(workers), "--out", str(out)],
        [py, str(HERE / "informative_study.py"), "--workers", str(workers), "--method", "enkf",
         "--scenarios", "non-gaussian", "--out", str(out)],
        [py, str(HERE / "reconstruction.py"), "curves", "--workers", str(workers),
         "--out", str(out)],
    ]
    for args in runs:
        print("$", " ".join(args[1:]), flush=True)
        subprocess.run(args, check=True)


def main() -> None:
    """Parse the options and draw."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, type=Path, help="folder for the figures")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--paper-only", action="store_true",
                        help="only the paper's Figs. 3-5 (a minute), not the studies' figures")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for path in paper_figures(args.out, args.workers):
        print(f"wrote {path} ({path.stat().st_size // 1024} kB)", flush=True)
    if not args.paper_only:
        study_figures(args.out, args.workers)


if __name__ == "__main__":
    main()
