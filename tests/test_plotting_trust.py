"""Figures a reader trusts: log axes where errors span decades, the run (scenario, strategy,
mapper) in every title, legends clear of the data, a readable animation."""

import numpy as np
import pytest

import fieldseek as fs
from fieldseek import plotting


@pytest.fixture(scope="module")
def result(small_scenario):
    return fs.run_episode(small_scenario, strategy="random", seed=0)


def legend_outside_axes(fig, ax, legend=None):
    """True when the legend's box and the axes' box do not overlap (pixels, after a draw)."""
    fig.canvas.draw()
    legend = legend if legend is not None else ax.get_legend()
    assert legend is not None
    a, b = ax.get_window_extent(), legend.get_window_extent()
    return b.x0 >= a.x1 or b.x1 <= a.x0 or b.y0 >= a.y1 or b.y1 <= a.y0


def test_error_curves_spanning_decades_get_a_log_axis():
    k = np.arange(301)
    decades = {"proposed": 7000.0 * np.exp(-k / 30.0), "random": 7000.0 * np.exp(-k / 90.0)}
    fig = plotting.draw_mapping_error(decades, title="paper / proposed, random / mapper plume")
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    assert lo <= decades["proposed"].min() and hi >= 7000.0
    assert legend_outside_axes(fig, ax)
    plotting.plt.close(fig)


def test_error_curves_within_a_decade_stay_linear_from_zero():
    k = np.arange(301)
    flat = {"proposed": 8000.0 - 9.0 * k, "lawnmower": 8000.0 - 3.0 * k}  # 5300 to 8000
    fig = plotting.draw_mapping_error(flat)
    ax = fig.axes[0]
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
    plotting.plt.close(fig)


@pytest.mark.parametrize("draw", [plotting.draw_trajectory, plotting.draw_concentration,
                                  plotting.draw_coverage])
def test_every_run_figure_names_scenario_strategy_and_mapper(draw, result):
    fig = draw(result)
    titles = " ".join([fig._suptitle.get_text() if fig._suptitle else ""]
                      + [ax.get_title() for ax in fig.axes])
    for name in (result.scenario, result.strategy, result.estimation_method):
        assert name in titles, (name, titles)
    plotting.plt.close(fig)


@pytest.mark.parametrize("draw", [plotting.draw_concentration, plotting.draw_coverage])
def test_run_figure_legends_are_outside_the_axes(draw, result):
    fig = draw(result)
    assert legend_outside_axes(fig, fig.axes[0])
    plotting.plt.close(fig)


def test_the_trajectory_has_colourbars_true_sources_and_a_legend_clear_of_the_maps(result):
    fig = plotting.draw_trajectory(result)
    maps = [ax for ax in fig.axes if ax.images]
    assert len(fig.axes) == 2 * len(maps)  # each map has its colourbar
    labels = fig.legends[0].get_texts()
    assert "true source" in [t.get_text() for t in labels]
    for ax in maps:
        assert legend_outside_axes(fig, ax, fig.legends[0])
    plotting.plt.close(fig)


def test_sweep_figures_name_the_fixed_strategy_and_mapper(tmp_path):
    from fieldseek.studies.report import axis_series
    from fieldseek.studies.sweep import sweep_from_dict
    from fieldseek.studies.sweep_runs import run_sweep

    def fake(scenario, strategy, seed):
        count = scenario.robots.count
        return {"final_mapping_error": 10.0 ** count + seed, "final_normalized_error": 0.1,
                "coverage": 0.1, "sources_found": 0, "steps_per_second": 1.0,
                "path_length": 1.0}

    sw = sweep_from_dict({"name": "s", "scenario": "paper", "seeds": 2,
                          "overrides": {"estimation.method": "paper"},
                          "axes": {"robots.count": [3, 4, 5]}})
    run_sweep(sw, tmp_path, run_fn=fake, progress=False)
    (series,) = axis_series(tmp_path, sw)
    fig = plotting.draw_sweep_axis(series, sw)
    ax = fig.axes[0]
    assert "strategy proposed" in ax.get_title() and "mapper paper" in ax.get_title()
    assert ax.get_yscale() == "log"  # 1e3 to 1e5
    plotting.plt.close(fig)


def test_the_animation_frames_are_large_with_readable_text(result, tmp_path):
    from PIL import Image

    path = plotting.save_animation(result, tmp_path / "a.gif")
    with Image.open(path) as gif:
        width, height = gif.size
        frames = gif.n_frames
    assert (width, height) == (round(plotting.ANIMATION_SIZE[0] * plotting.ANIMATION_DPI),
                               round(plotting.ANIMATION_SIZE[1] * plotting.ANIMATION_DPI))
    assert width >= 800 and frames == len(result.snapshot_steps)
    assert plotting.ANIMATION_FONT * plotting.ANIMATION_DPI / 72 >= 14  # text height, pixels
