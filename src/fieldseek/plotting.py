"""Figures and animations, drawn from saved results only (never inside a run).

Plots show x to the right and y up: ``imshow(field.T, origin="lower")`` (DESIGN.md §3).
Every figure is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from fieldseek.experiment.io import write_atomic  # noqa: E402
from fieldseek.field.grid import FloatArray, Grid  # noqa: E402

#: Resolution of saved figures, dots per inch.
FIGURE_DPI = 110
#: Colour map for concentration fields.
FIELD_CMAP = "viridis"


def field_extent(grid: Grid) -> tuple[float, float, float, float]:
    """``imshow`` extent placing node centres at their coordinates."""
    h = grid.spacing / 2.0
    lx, ly = grid.extent
    return (-h, lx + h, -h, ly + h)


def show_field(ax: plt.Axes, grid: Grid, z: FloatArray, vmax: float | None = None) -> None:
    """Draw a field on ``ax`` with x right and y up."""
    ax.imshow(z.T, origin="lower", extent=field_extent(grid), cmap=FIELD_CMAP, vmin=0.0,
              vmax=vmax if vmax is not None else max(float(z.max()), 1e-12))
    ax.set_xlabel("x")
    ax.set_ylabel("y")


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
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 3.4), squeeze=False)
    vmax = float(frames[picks].max()) or 1.0
    for ax, k in zip(axes[0], picks, strict=True):
        show_field(ax, grid, frames[k], vmax)
        ax.set_title(f"t = {times[k]:g}")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)
