"""Figures stand alone: colourbars on maps, one colour per strategy everywhere, the new plots."""

import os
import subprocess
import sys

import numpy as np

import fieldseek as fs
from fieldseek import plotting


def test_each_strategy_has_one_colour_in_every_process():
    assert plotting.strategy_colour("proposed") == "red"
    assert plotting.strategy_colour("proposed+plume") == "red"  # an arm keeps its colour
    # Not Python's per-process string hash: another process, whose string hash seed is set
    # to differ from this one's, gives each name the colour it has here (one process started
    # instead of two; several names, so that a hash-picked colour cannot match by chance).
    names = ["mine", "yours", "theirs", "ours", "x", "y", "z", "w"]
    code = f"from fieldseek.plotting import strategy_colour as c; print([c(n) for n in {names}])"
    seed = "2" if os.environ.get("PYTHONHASHSEED") == "1" else "1"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env={**os.environ, "PYTHONHASHSEED": seed}).stdout
    assert other.strip() == str([plotting.strategy_colour(n) for n in names])
    assert plotting.strategy_colour("a", ["a", "b"]) != plotting.strategy_colour("b", ["a", "b"])


def test_run_figures_have_colourbars_and_the_new_plots(small_scenario, tmp_path):
    res = fs.run_episode(small_scenario, strategy="random", seed=0)
    paths = plotting.save_run_figures(res, tmp_path)
    names = {p.name for p in paths}
    assert {"map_quality.png", "coverage.png", "trajectory.png"} <= names
    fig, ax = plotting.plt.subplots()
    plotting.show_field(ax, res.grid, res.truth_final)
    assert len(fig.axes) == 2  # the map and its colourbar
    plotting.plt.close(fig)


def test_paired_strip_plot_is_written(tmp_path):
    path = plotting.plot_paired_differences({"proposed - random": np.array([-3.0, -1.0, 0.5])},
                                            tmp_path / "p.png")
    assert path.stat().st_size > 1000
