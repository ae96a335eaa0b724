"""Figures and animations, drawn from saved results only (never inside a run).

Plots show x to the right and y up: ``imshow(field.T, origin="lower")`` (DESIGN.md §3).
Every figure is written atomically.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from fieldseek.experiment.io import write_atomic  # noqa: E402
from fieldseek.field.grid import FloatArray, Grid  # noqa: E402

if TYPE_CHECKING:
    from fieldseek.experiment.result import EpisodeResult
    from fieldseek.studies.report import AxisSeries
    from fieldseek.studies.sweep import Sweep

#: Resolution of saved figures, dots per inch.
FIGURE_DPI = 110
#: Colour map for concentration fields.
FIELD_CMAP = "viridis"


def field_extent(grid: Grid) -> tuple[float, float, float, float]:
    """``imshow`` extent placing node centres at their coordinates."""
    h = grid.spacing / 2.0
    lx, ly = grid.extent
    return (-h, lx + h, -h, ly + h)


#: Colour of each built-in strategy in every figure (the paper's Fig. 5: proposed red,
#: lawn-mower green, random black); others cycle through :data:`OTHER_COLOURS`.
STRATEGY_COLOURS = {"proposed": "red", "lawnmower": "green", "random": "black",
                    "gradient": "orange"}
OTHER_COLOURS = ("tab:blue", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan",
                 "tab:gray")


def strategy_colour(name: str, others: list[str] | None = None) -> str:
    """The colour of a strategy (or a ``strategy+method`` arm) in every figure.

    Parameters
    ----------
    name : str
        Strategy name, or ``strategy+method``: the arm takes its strategy's colour.
    others : list of str, optional
        Names that have no fixed colour, in the order they get one of :data:`OTHER_COLOURS`.

    Returns
    -------
    str
        A matplotlib colour.
    """
    base = name.split("+", 1)[0]
    if base in STRATEGY_COLOURS:
        return STRATEGY_COLOURS[base]
    # a stable index (Python's str hash changes from process to process)
    index = others.index(base) if others and base in others else zlib.crc32(base.encode())
    return OTHER_COLOURS[index % len(OTHER_COLOURS)]


#: Line styles of the reconstruction methods when one figure shows several.
METHOD_STYLES = ("-", "--", ":", "-.")


def show_field(ax: plt.Axes, grid: Grid, z: FloatArray, vmax: float | None = None,
               colourbar: bool = True) -> None:
    """Draw a field on ``ax`` with x right and y up, with a colourbar.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    grid : Grid
        The field's grid.
    z : ndarray, shape (nx, ny)
        The field.
    vmax : float, optional
        Top of the colour scale (default: the field's maximum).
    colourbar : bool, optional
        Draw a colourbar beside the axes (default True).
    """
    img = ax.imshow(z.T, origin="lower", extent=field_extent(grid), cmap=FIELD_CMAP, vmin=0.0,
                    vmax=vmax if vmax is not None else max(float(z.max()), 1e-12))
    if colourbar:
        ax.figure.colorbar(img, ax=ax, shrink=0.8, label="concentration")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def mark_sources(ax: plt.Axes, positions: FloatArray) -> None:
    """Mark true source positions (shape (Q, 2), domain units) with cyan crosses."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if len(pos):
        ax.plot(pos[:, 0], pos[:, 1], "c+", ms=10, mew=2, label="true source")


#: Errors whose largest positive value is at least this many times their smallest get a log
#: axis (a decade: the late differences the tables discuss are invisible on a linear one).
LOG_SPAN = 10.0
#: Head-room above the largest curve on a linear error axis, and each side on a log one.
AXIS_MARGIN = 1.15


def error_axis(ax: plt.Axes, values: list[FloatArray]) -> None:
    """Scale ``ax``'s y axis for errors: log when they span :data:`LOG_SPAN`, else from 0.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    values : list of ndarray
        The curves drawn (NaN and non-positive values are ignored for the log range).
    """
    finite = [np.asarray(v, dtype=np.float64) for v in values if len(v)]
    flat = np.concatenate(finite) if finite else np.zeros(1)
    positive = flat[np.isfinite(flat) & (flat > 0.0)]
    if positive.size and positive.max() >= LOG_SPAN * positive.min():
        ax.set_yscale("log")
        ax.set_ylim(positive.min() / AXIS_MARGIN, positive.max() * AXIS_MARGIN)
        return
    top = float(positive.max()) if positive.size else 1.0
    ax.set_ylim(0.0, AXIS_MARGIN * top)


def legend_outside(ax: plt.Axes, **kwargs: object) -> None:
    """The legend of ``ax`` to the right of its axes, clear of the data.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    **kwargs
        Passed to :meth:`matplotlib.axes.Axes.legend` (e.g. ``title``, ``fontsize``).
    """
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kwargs)


def run_title(result: EpisodeResult) -> str:
    """``scenario / strategy / mapper``: what every figure of one run names."""
    return f"{result.scenario} / {result.strategy} / {result.estimation_method}"


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Save and close a figure atomically as PNG."""
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=FIGURE_DPI, format="png"))
    finally:
        plt.close(fig)


def save_snapshot_strip(grid: Grid, times: FloatArray, frames: FloatArray, path: str | Path,
                        title: str = "", panels: int = 5) -> Path:
    """A row of up to ``panels`` snapshots evenly spread over the run.

    Parameters
    ----------
    grid : Grid
        The node grid.
    times : ndarray, shape (T,)
        Time of each frame.
    frames : ndarray, shape (T, nx, ny)
        Field snapshots.
    path : str or Path
        PNG to write.
    title : str, optional
        Figure title.
    panels : int, optional
        Most panels to draw.

    Returns
    -------
    Path
        The written file.
    """
    picks = np.unique(np.linspace(0, len(times) - 1, min(panels, len(times))).round().astype(int))
    # constrained layout keeps the suptitle, labels and the shared colourbar inside the figure
    fig, axes = plt.subplots(1, len(picks), figsize=(3.3 * len(picks) + 1.0, 3.6),
                             squeeze=False, layout="constrained")
    vmax = float(frames[picks].max()) or 1.0
    for ax, k in zip(axes[0], picks, strict=True):
        show_field(ax, grid, frames[k], vmax, colourbar=False)
        ax.set_title(f"t = {times[k]:g}")
    fig.colorbar(axes[0, 0].images[0], ax=axes[0].tolist(), shrink=0.85, label="concentration")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


#: Colours of the planner modes in trajectory plots (the paper's Fig. 3: seek black, explore red).
MODE_COLOURS = {"seek": "black", "explore": "red"}
#: Colour of any other mode (baselines).
OTHER_MODE_COLOUR = "white"


def _mode_colours(modes: np.ndarray) -> list[str]:
    return [MODE_COLOURS.get(str(m), OTHER_MODE_COLOUR) for m in modes]


def plot_trajectory(result: EpisodeResult, path: str | Path, panels: int = 3) -> Path:
    """The paper's Fig. 3 (:func:`draw_trajectory`) written as a PNG.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    path : str or Path
        PNG to write.
    panels : int, optional
        Number of reconstruction snapshots.

    Returns
    -------
    Path
        The written file.
    """
    return save_figure(draw_trajectory(result, panels), path)


def draw_trajectory(result: EpisodeResult, panels: int = 3) -> Figure:
    """The paper's Fig. 3: the centre's path over the truth, beside reconstruction snapshots.

    Every panel has a colourbar; the true sources are marked on the truth.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    panels : int, optional
        Number of reconstruction snapshots (spread over the run, the last included).

    Returns
    -------
    Figure
        The figure (close it, or save it with :func:`save_figure`).
    """
    grid = result.grid
    picks = np.unique(np.linspace(0, len(result.snapshot_steps) - 1,
                                  min(panels, len(result.snapshot_steps))).round().astype(int))
    fig, axes = plt.subplots(1, 1 + len(picks), figsize=(4.6 * (1 + len(picks)), 4.2),
                             squeeze=False)
    ax = axes[0, 0]
    last = int(result.snapshot_steps[-1])
    vmax = float(result.truth_snapshots.max()) or 1.0
    show_field(ax, grid, result.truth_final, vmax)
    mark_sources(ax, result.true_sources_at(last))
    ax.scatter(result.center[:, 0], result.center[:, 1], s=4, c=_mode_colours(result.mode))
    ax.scatter(*result.center[0], marker="o", s=50, facecolors="none", edgecolors="cyan",
               label="start")
    if len(result.sources_found):
        ax.scatter(result.sources_found[:, 0], result.sources_found[:, 1], marker="*", s=160,
                   c="gold", edgecolors="black", label="declared source")
    if len(result.destinations):
        ax.scatter(result.destinations[:, 0], result.destinations[:, 1], marker="x", s=40,
                   c="magenta", label="destination")
    modes = set(result.mode.tolist())
    legend = ("seek black, explore red" if modes <= set(MODE_COLOURS)
              else f"{', '.join(sorted(modes))} steps in white")
    ax.set_title(f"{result.strategy}: path ({legend});\ntruth at t = {last * result.dt:g}",
                 fontsize=10)
    for a, k in zip(axes[0, 1:], picks, strict=True):
        show_field(a, grid, result.estimate_snapshots[k], vmax)
        step = int(result.snapshot_steps[k])
        a.plot(result.center[: step + 1, 0], result.center[: step + 1, 1], lw=0.6, c="white")
        a.set_title(f"{result.estimation_method} map, k = {step}")
    # below the panels, clear of the path and of the colourbars
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=9,
               frameon=False)
    fig.suptitle(f"{run_title(result)}: the formation's path and the map")
    fig.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    return fig


def plot_concentration(result: EpisodeResult, path: str | Path) -> Path:
    """The paper's Fig. 4 (:func:`draw_concentration`) written to ``path`` (PNG); returns it."""
    return save_figure(draw_concentration(result), path)


def draw_concentration(result: EpisodeResult) -> Figure:
    """The paper's Fig. 4: concentration at the formation centre along the trajectory.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.

    Returns
    -------
    Figure
        The figure.
    """
    fig, ax = plt.subplots(figsize=(8.4, 3.6))
    steps = np.arange(result.steps + 1)
    ax.plot(steps, result.value_true, c="black", lw=1.2, label="true z(r_c)")
    ax.plot(steps, result.value_estimate, c="tab:blue", lw=0.8, label="filter estimate")
    ax.fill_between(steps, result.value_estimate - 2 * result.value_std,
                    result.value_estimate + 2 * result.value_std, color="tab:blue", alpha=0.25,
                    lw=0, label="± 2σ (filter)")
    for k in result.source_steps:
        ax.axvline(int(k), c="gold", lw=1.0, ls="--")
    ax.set_xlabel("step k")
    ax.set_ylabel("concentration at r_c")
    ax.set_title(f"{run_title(result)}: dashed lines mark declared sources", fontsize=10)
    legend_outside(ax, fontsize=8)
    fig.tight_layout()
    return fig


def plot_mapping_error(curves: dict[str, FloatArray], path: str | Path, dt: float = 1.0,
                       bands: dict[str, tuple[FloatArray, FloatArray]] | None = None,
                       title: str = "mapping error e_M(k), eq. (11)") -> Path:
    """The paper's Fig. 5 (:func:`draw_mapping_error`) written as a PNG.

    Parameters
    ----------
    curves : dict of str to ndarray, shape (K+1,)
        Mapping error per strategy (a mean curve in comparisons).
    path : str or Path
        PNG to write.
    dt : float, optional
        Step length, to label the axis in steps.
    bands : dict of str to (lo, hi), optional
        95% bands per strategy.
    title : str, optional
        Axes title.

    Returns
    -------
    Path
        The written file.
    """
    return save_figure(draw_mapping_error(curves, dt, bands, title), path)


def draw_mapping_error(curves: dict[str, FloatArray], dt: float = 1.0,
                       bands: dict[str, tuple[FloatArray, FloatArray]] | None = None,
                       title: str = "mapping error e_M(k), eq. (11)") -> Figure:
    """The paper's Fig. 5: mapping error over time, one line per strategy.

    The y axis is logarithmic when the curves span a decade (:func:`error_axis`), and the
    legend sits right of the axes.

    Parameters
    ----------
    curves : dict of str to ndarray, shape (K+1,)
        Mapping error per strategy (a mean curve in comparisons).
    dt : float, optional
        Step length, to label the axis in steps.
    bands : dict of str to (lo, hi), optional
        95% bands per strategy.
    title : str, optional
        Axes title (name the scenario, the strategies and the mapper).

    Returns
    -------
    Figure
        The figure.
    """
    fig, ax = plt.subplots(figsize=(8.4, 4.0))
    others = sorted({n.split("+", 1)[0] for n in curves} - set(STRATEGY_COLOURS))
    methods = list(dict.fromkeys(n.split("+", 1)[1] for n in curves if "+" in n))
    for name, curve in curves.items():
        steps = np.arange(len(curve))
        colour = strategy_colour(name, others)
        style = (METHOD_STYLES[methods.index(name.split("+", 1)[1]) % len(METHOD_STYLES)]
                 if "+" in name else "-")
        ax.plot(steps, curve, label=name, c=colour, ls=style, lw=1.4)
        if bands and name in bands:
            lo, hi = bands[name]
            # e_M >= 0: a t-band of few seeds may reach below; it is drawn from zero up
            ax.fill_between(steps, np.maximum(lo, 0.0), hi, color=colour, alpha=0.2, lw=0)
    error_axis(ax, list(curves.values()))  # the means in view, not a wide band
    ax.set_xlabel("step k")
    ax.set_ylabel("e_M = Σ |z − ẑ|")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both" if ax.get_yscale() == "log" else "major")
    legend_outside(ax)
    fig.tight_layout()
    return fig


#: Resolution of animation frames, dots per inch (with ANIMATION_SIZE: 864 x 432 pixels).
ANIMATION_DPI = 90
#: Size of an animation frame, inches.
ANIMATION_SIZE = (9.6, 4.8)
#: Font size of an animation's text, points (readable at the frame's own size).
ANIMATION_FONT = 12


def save_animation(result: EpisodeResult, path: str | Path, fps: int = 8) -> Path:
    """Animated GIF of truth, reconstruction and robots at every snapshot.

    Frames are drawn once each on one figure and quantised with Pillow's fast octree
    (a few ms per frame; matplotlib's own GIF writer spends ~150 ms per frame on quantising).

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    path : str or Path
        GIF to write.
    fps : int, optional
        Frames per second.

    Returns
    -------
    Path
        The written file.
    """
    with plt.rc_context({"font.size": ANIMATION_FONT}):  # ticks too are made inside
        images = _animation_frames(result)
    return write_atomic(path, lambda tmp: images[0].save(
        tmp, format="GIF", save_all=True, append_images=images[1:],
        duration=int(1000 / fps), loop=0))


def _animation_frames(result: EpisodeResult) -> list[Any]:
    """Every frame of :func:`save_animation`, drawn on one figure, quantised by Pillow."""
    from PIL import Image

    fig, (left, right) = plt.subplots(1, 2, figsize=ANIMATION_SIZE, dpi=ANIMATION_DPI)
    panels = _animation_panels(result, left, right)
    (trail,) = right.plot([], [], lw=0.8, c="white")
    images = []
    try:
        for n, step in enumerate(result.snapshot_steps.tolist()):
            for img, frames, dot in panels:
                img.set_data(frames[n].T)
                dot.set_data(result.robots[step, :, 0], result.robots[step, :, 1])
            trail.set_data(result.center[: step + 1, 0], result.center[: step + 1, 1])
            fig.suptitle(f"{run_title(result)}, k = {step}", fontsize=ANIMATION_FONT + 1)
            if n == 0:
                fig.tight_layout()
            fig.canvas.draw()
            rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3]  # type: ignore[attr-defined]
            images.append(Image.fromarray(rgb).quantize(method=Image.Quantize.FASTOCTREE))
    finally:
        plt.close(fig)
    return images


def _animation_panels(result: EpisodeResult, left: plt.Axes,
                      right: plt.Axes) -> list[tuple[Any, FloatArray, Any]]:
    """Truth and map panels of the animation at the first snapshot: (image, frames, dots)."""
    grid = result.grid
    vmax = float(result.truth_snapshots.max()) or 1.0
    panels = []
    for ax, frames, label in ((left, result.truth_snapshots, "truth"),
                              (right, result.estimate_snapshots,
                               f"{result.estimation_method} map")):
        show_field(ax, grid, frames[0], vmax)
        (dot,) = ax.plot([], [], "o", ms=4, c="red")
        panels.append((ax.images[0], frames, dot))
        ax.set_title(label)
    return panels


#: Colour map of the error and standard-deviation maps (sequential, zero at white).
ERROR_CMAP = "magma_r"


def _map_panel(fig: Figure, ax: plt.Axes, grid: Grid, z: FloatArray, title: str, label: str,
               cmap: str, vmax: float) -> None:
    img = ax.imshow(z.T, origin="lower", extent=field_extent(grid), cmap=cmap, vmin=0.0,
                    vmax=max(vmax, 1e-12))
    fig.colorbar(img, ax=ax, shrink=0.8, label=label)
    ax.set_title(title)
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def plot_map_quality(result: EpisodeResult, path: str | Path) -> Path:
    """The final map beside its error |z − ẑ| and its standard deviation σ, with colourbars.

    The true sources (where they are at the last step) are marked on every panel. A method
    without an uncertainty model (``paper``) gets a note in place of the σ map.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    path : str or Path
        PNG to write.

    Returns
    -------
    Path
        The written file.
    """
    grid, k = result.grid, int(result.snapshot_steps[-1])
    truth, est, std = result.truth_final, result.estimate_final, result.estimate_std_final
    err = np.abs(truth - est)
    fig, axes = plt.subplots(1, 3, figsize=(14.5, 4.4))
    top = max(float(truth.max()), float(est.max()))
    _map_panel(fig, axes[0], grid, np.clip(est, 0.0, None), "map ẑ", "concentration",
               FIELD_CMAP, top)
    _map_panel(fig, axes[1], grid, err, f"error |z − ẑ| (e_M = {err.sum():.4g})",
               "concentration", ERROR_CMAP, float(err.max()))
    if np.isfinite(std).all():
        cal = float(result.calibration[-1])
        _map_panel(fig, axes[2], grid, std, f"σ ({100 * cal:.0f}% of nodes within 2σ)",
                   "concentration", ERROR_CMAP, max(float(std.max()), float(err.max()) / 2))
    else:
        axes[2].axis("off")
        axes[2].text(0.5, 0.5, f"method {result.estimation_method!r}\nhas no uncertainty model",
                     ha="center", va="center", transform=axes[2].transAxes)
    where = result.true_sources_at(k)
    for ax in axes[: 3 if np.isfinite(std).all() else 2]:
        mark_sources(ax, where)
        if len(result.source_estimates):
            ax.plot(result.source_estimates[:, 0], result.source_estimates[:, 1], "gx", ms=8,
                    mew=2, label="mapper's source")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=9,
               frameon=False)
    fig.suptitle(f"{run_title(result)}: the map at t = {k * result.dt:g} (step {k})")
    fig.tight_layout(rect=(0.0, 0.09, 1.0, 1.0))
    return save_figure(fig, path)


def plot_coverage(result: EpisodeResult, path: str | Path) -> Path:
    """Visited fraction of Ω and normalised mapping error over the run.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    path : str or Path
        PNG to write.

    Returns
    -------
    Path
        The written file.
    """
    return save_figure(draw_coverage(result), path)


def draw_coverage(result: EpisodeResult) -> Figure:
    """Visited fraction of Ω and normalised mapping error over the run.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.

    Returns
    -------
    Figure
        The figure.
    """
    fig, ax = plt.subplots(figsize=(8.4, 3.6))
    steps = np.arange(result.steps + 1)
    colour = strategy_colour(result.strategy)
    ax.plot(steps, result.coverage, c=colour, lw=1.4, label="coverage (visited fraction)")
    ax.plot(steps, result.normalized_error, c=colour, ls="--", lw=1.2,
            label=f"normalised e_M ({result.estimation_method})")
    ax.set_ylim(0.0, max(1.05, float(np.nanmax(result.normalized_error)) * 1.05))
    ax.set_xlabel("step k")
    ax.set_ylabel("fraction")
    ax.set_title(f"{run_title(result)}: coverage and mapping error", fontsize=10)
    ax.grid(alpha=0.3)
    legend_outside(ax, fontsize=8)
    fig.tight_layout()
    return fig


def plot_paired_differences(differences: dict[str, FloatArray], path: str | Path,
                            title: str = "paired differences of the final e_M") -> Path:
    """Strip plot of per-seed paired differences, one row per pair, with the mean and 95% CI.

    Parameters
    ----------
    differences : dict of str to ndarray, shape (n,)
        ``"a - b"`` → the final e_M of ``a`` minus that of ``b`` on each seed.
    path : str or Path
        PNG to write.
    title : str, optional
        Axes title.

    Returns
    -------
    Path
        The written file.
    """
    from fieldseek.studies.stats import summarize

    fig, ax = plt.subplots(figsize=(7.0, 1.2 + 0.6 * max(len(differences), 1)))
    rng = np.random.default_rng(0)  # jitter only: the figure is the same on every call
    for row, (name, diff) in enumerate(differences.items()):
        d = np.asarray(diff, dtype=np.float64)
        ax.scatter(d, row + rng.uniform(-0.15, 0.15, d.size), s=14, alpha=0.7,
                   c=strategy_colour(name.split(" - ", 1)[1]))
        s = summarize(d)
        if s.n:
            ax.errorbar([s.mean], [row], xerr=[[s.mean - s.ci95[0]], [s.ci95[1] - s.mean]],
                        fmt="D", c="black", capsize=4, ms=5)
    ax.axvline(0.0, c="gray", lw=0.8)
    ax.set_yticks(range(len(differences)), list(differences))
    ax.set_xlabel("per-seed difference of the final e_M (negative: the first is better)")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def draw_sweep_figures(out_dir: str | Path, sweep: Sweep | None = None) -> list[Path]:
    """One PNG per axis of a sweep: mean final e_M with 95 % error bars against its values.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder; figures go to ``DIR/figures/<axis>.png``, atomically.
    sweep : Sweep, optional
        The sweep (default: read from ``DIR/sweep.json``).

    Returns
    -------
    list of Path
        The written figures (none when the sweep has no axis).
    """
    from fieldseek.studies.report import axis_series
    from fieldseek.studies.sweep_runs import read_manifest

    sweep = read_manifest(out_dir) if sweep is None else sweep
    return [save_figure(draw_sweep_axis(series, sweep),
                        Path(out_dir) / "figures" / f"{series.axis}.png")
            for series in axis_series(out_dir, sweep)]


def _fixed(sweep: Sweep, key: str, default: str) -> str | None:
    """A key's value in every run of ``sweep`` (None when it is an axis)."""
    if key in {name for name, _ in sweep.axes}:
        return None
    return str(sweep.overrides.get(key, default))


def draw_sweep_axis(series: AxisSeries, sweep: Sweep) -> Figure:
    """Mean final e_M with 95 % error bars against one axis of a sweep.

    Parameters
    ----------
    series : AxisSeries
        The axis' statistics (:func:`fieldseek.studies.report.axis_series`).
    sweep : Sweep
        The sweep (its title names the strategy and mapper unless they are axes).

    Returns
    -------
    Figure
        The figure: log y axis when the means span a decade, legend right of the axes.
    """
    fig, ax = plt.subplots(figsize=(7.4, 4.0))
    lines = list(series.lines)
    drawn = []
    for n_line, (line, stats) in enumerate(series.lines.items()):
        means = [s.mean for s in stats]
        lo = [s.mean - s.ci95[0] for s in stats]
        hi = [s.ci95[1] - s.mean for s in stats]
        drawn.append(np.asarray(means, dtype=np.float64))
        # categorical x: offset the lines a little so their error bars do not overlap
        shift = 0.0 if series.numeric else 0.06 * (n_line - (len(lines) - 1) / 2)
        ax.errorbar([x + shift for x in series.xs], means, yerr=[lo, hi], marker="o",
                    capsize=4, label=line or None,
                    linestyle="-" if series.numeric else "none",
                    color=strategy_colour(line, lines) if line else None)
    if not series.numeric or len(series.xs) <= 12:
        ax.set_xticks(series.xs, series.labels)
    error_axis(ax, drawn)
    ax.set_xlabel(series.axis)
    ax.set_ylabel("final mapping error $e_M$ (mean, 95% CI)")
    fixed = [f"{label} {value}" for label, value in (
        ("strategy", _fixed(sweep, "planner.strategy", sweep.base.planner.strategy)),
        ("mapper", _fixed(sweep, "estimation.method", sweep.base.estimation.method)))
        if value is not None]
    ax.set_title(f"{sweep.name}" + (f" ({', '.join(fixed)})" if fixed else "")
                 + f": {len(sweep.seeds)} seeds per cell"
                 + (f",\npooled over {', '.join(series.pooled)}" if series.pooled else ""),
                 fontsize=10)
    if lines != [""]:
        legend_outside(ax, title="planner.strategy")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def save_run_figures(result: EpisodeResult, folder: str | Path,
                     animation: bool = True) -> list[Path]:
    """Every figure of ``fieldseek run``.

    Parameters
    ----------
    result : EpisodeResult
        A finished episode.
    folder : str or Path
        Where to write them.
    animation : bool, optional
        Also write the GIF (a few seconds).

    Returns
    -------
    list of Path
        ``trajectory.png``, ``concentration.png``, ``mapping_error.png``, ``map_quality.png``,
        ``coverage.png`` and ``animation.gif``.
    """
    folder = Path(folder)
    paths = [
        plot_trajectory(result, folder / "trajectory.png"),
        plot_concentration(result, folder / "concentration.png"),
        plot_mapping_error({result.strategy: result.mapping_error}, folder / "mapping_error.png",
                           result.dt, title=f"{run_title(result)}: mapping error e_M(k), "
                                            "eq. (11)"),
        plot_map_quality(result, folder / "map_quality.png"),
        plot_coverage(result, folder / "coverage.png"),
    ]
    if animation:
        paths.append(save_animation(result, folder / "animation.gif"))
    return paths
