"""The kernels' geometry vector for a model, and the analytic model field on the grid.

Which walls the free-space model mirrors depends on the model's wind and on whether the wind
is identified; :func:`geometry` encodes that for :func:`~.model.predict_kernel` and
:func:`~.model.field_kernel`. Nothing here depends on the mapper's options.
"""

from __future__ import annotations

import numpy as np

from fieldseek.estimation.mapper import MappingContext
from fieldseek.estimation.plume.fit import Model
from fieldseek.estimation.plume.model import field_kernel, mirrors
from fieldseek.field.grid import FloatArray

__all__ = ["geometry", "model_field", "wind_identified"]


def wind_identified(ctx: MappingContext) -> bool:
    """Whether the episode identifies the wind (``"advection"`` in ``ctx.identify``)."""
    # Images are exact only without wind, and a fitted component is never exactly zero:
    # while the wind is identified only a component held at zero has images on its axis.
    return "advection" in ctx.identify


def geometry(ctx: MappingContext, model: Model, h: float) -> FloatArray:
    """The kernels' geometry vector (see :func:`~.model.predict_kernel`) for ``model``.

    Parameters
    ----------
    ctx : MappingContext
        Grid and walls.
    model : Model
        Its wind decides the image axes: images only on a windless axis, and, while the
        wind is identified, only on an axis whose component is held at zero
        (``model.wind_free``).
    h : float
        The emission substep, time units.

    Returns
    -------
    ndarray, shape (10,)
        Spacing, grid size, image signs, mirror lines, h.
    """
    g = ctx.grid
    sign = -1.0 if ctx.boundary == "dirichlet" else 1.0
    fitted = model.wind_free if wind_identified(ctx) else np.zeros(2, dtype=bool)
    images = [sign if model.v[a] == 0.0 and not fitted[a] else 0.0 for a in range(2)]
    return np.array([g.spacing, g.nx, g.ny, images[0], images[1],
                     *mirrors(g.extent, g.spacing, ctx.boundary), h])


def model_field(model: Model, ctx: MappingContext, t: float,
                quad: tuple[FloatArray, FloatArray], h: float,
                which: np.ndarray | None = None) -> FloatArray:
    """The analytic model field at time ``t`` (optionally of some sources only).

    Parameters
    ----------
    model : Model
        Sources, θ and v.
    ctx : MappingContext
        Grid and walls.
    t : float
        Time, time units.
    quad : tuple of ndarray
        Quadrature of [0, 1] for the emitters.
    h : float
        The emission substep, time units.
    which : ndarray of bool, shape (S,), optional
        The sources to include (default: all).

    Returns
    -------
    ndarray, shape (nx, ny)
        The free-space (or mirrored) model on the nodes, concentration units.
    """
    out = np.zeros(ctx.grid.shape)
    use = np.ones(model.count, dtype=bool) if which is None else which
    field_kernel(model.src, model.kinds, model.glob(), t, geometry(ctx, model, h),
                 quad[0], quad[1], use, 1.0, out)
    return out
