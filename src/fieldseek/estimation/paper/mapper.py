"""The paper's reconstruction as a mapper: PDE propagation plus the view-scope fill (III-C).

ẑ starts from zero; each step the nodes inside Γ(k) are overwritten from the readings
(:class:`~fieldseek.estimation.paper.fill.ViewScopeFill`) and the map is carried across
the step by the project's stepper with the scenario's θ and v (the paper hands the true
parameters to its reconstruction; ``estimation.identify`` does not apply to it). It knows no
source terms and has no uncertainty model, so its ``std`` is NaN and ``sources`` is empty.

The runner keeps a compiled fast path for this mapper: the fill runs inside the step kernel
(:mod:`fieldseek.experiment.step_kernels`) and the propagation ping-pongs the state's two
buffers. :meth:`PaperMapper.update` and :meth:`PaperMapper.forecast` are the readable path of
the same numerics; a test checks that the two give the same episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from fieldseek.checks import choice
from fieldseek.estimation.mapper import MappingContext, Readings
from fieldseek.estimation.paper.fill import FILL_CODES, ViewScopeFill, overwrite_nodes_kernel
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import FieldStepper
from fieldseek.options import check_fields, option

__all__ = ["PaperMapState", "PaperMapper"]


@dataclass
class PaperMapState:
    """State of the paper's reconstruction.

    Attributes
    ----------
    mean : ndarray, shape (nx, ny)
        The map ẑ.
    spare : ndarray, shape (nx, ny)
        The propagation's second buffer.
    stepper : FieldStepper
        The PDE stepper with the scenario's θ and v (no source term).
    grid : Grid
        The node grid.
    diffusion : float
        θ of the propagation (the scenario's).
    advection : ndarray, shape (2,)
        v of the propagation (the scenario's).
    """

    mean: FloatArray
    spare: FloatArray
    stepper: FieldStepper
    grid: Grid
    diffusion: float
    advection: FloatArray

    @property
    def std(self) -> FloatArray:
        """NaN everywhere: the paper's method carries no uncertainty."""
        return np.full(self.grid.shape, np.nan)

    @property
    def sources(self) -> FloatArray:
        """No source model: shape (0, 2)."""
        return np.zeros((0, 2))


@dataclass(frozen=True)
class PaperMapper:
    """The paper's reconstruction (10): fill Γ, propagate with the known PDE.

    Parameters
    ----------
    fill : {"local-model", "interpolate", "truth"}
        How Γ is filled (``[estimation.paper] fill``; see
        :mod:`fieldseek.estimation.paper.fill`); ``"truth"`` is an oracle for studies.
    """

    fill: str = option("local-model", choice(*FILL_CODES), "how Γ is filled from the readings")
    name: str = "paper"
    #: It learns neither θ nor v: it propagates with the scenario's.
    identifies: ClassVar[tuple[str, ...]] = ()
    #: Its fill and propagation are compiled kernels.
    compiled: ClassVar[bool] = True
    #: Its map carries no σ (``std`` is NaN): nothing to be confident about.
    has_std: ClassVar[bool] = False

    def __post_init__(self) -> None:
        check_fields(self)
        ViewScopeFill(self.fill)  # validates the mode

    @property
    def needs_truth(self) -> bool:
        """Whether the fill is the oracle that reads the true field (``"truth"``)."""
        return self.fill == "truth"

    def fused_fill(self) -> int | None:
        """The fill code for the runner's compiled step, or None for a subclass.

        Returns
        -------
        int or None
            :attr:`fill_code` when ``update`` and ``forecast`` are this class's own (the
            numerics the compiled step reproduces); None when a subclass overrides either.
        """
        cls = type(self)
        own = cls.update is PaperMapper.update and cls.forecast is PaperMapper.forecast
        return self.fill_code if own else None

    @property
    def fill_code(self) -> int:
        """The fill mode's code as the step kernel takes it."""
        return FILL_CODES[self.fill]

    def init(self, ctx: MappingContext, rng: np.random.Generator) -> PaperMapState:
        """Zero map and the scenario's stepper.

        Parameters
        ----------
        ctx : MappingContext
            Grid, walls, θ and v of the episode.
        rng : numpy.random.Generator
            Not used (the method draws nothing).

        Returns
        -------
        PaperMapState
            ẑ = 0.
        """
        stepper = ctx.stepper(ctx.diffusion, ctx.advection)
        shape = ctx.grid.shape
        return PaperMapState(np.zeros(shape), np.empty(shape), stepper, ctx.grid,
                             float(ctx.diffusion), np.asarray(ctx.advection, np.float64).copy())

    def update(self, state: PaperMapState, readings: Readings,
               ctx: MappingContext) -> PaperMapState:
        """Overwrite the nodes of Γ (the polygon of the robots), and a camera's nodes.

        Parameters
        ----------
        state : PaperMapState
            Modified in place.
        readings : Readings
            This step's readings, the filter's local model and (for the ``"truth"`` fill)
            the oracle.
        ctx : MappingContext
            Supplies the grid.

        Returns
        -------
        PaperMapState
            ``state``.
        """
        fill = ViewScopeFill(self.fill)
        if readings.sensors is None:
            fill.apply(state.mean, ctx.grid, readings.positions, readings.values,
                       readings.filter_mean, readings.centre, readings.oracle)
            return state
        # A camera: Γ of the robots (the fan's corners from the filter's model), then every
        # node read overwritten with its reading.
        robots = np.ascontiguousarray(readings.sensors, dtype=np.float64).reshape(-1, 2)
        fill.apply(state.mean, ctx.grid, robots, np.full(robots.shape[0], np.nan),
                   readings.filter_mean, readings.centre, readings.oracle)
        overwrite_nodes_kernel(state.mean,
                               np.ascontiguousarray(readings.positions, dtype=np.float64),
                               np.ascontiguousarray(readings.values, dtype=np.float64),
                               float(ctx.grid.spacing))
        return state

    def forecast(self, state: PaperMapState, ctx: MappingContext) -> PaperMapState:
        """One PDE step of the map (ping-pong between the two buffers).

        Parameters
        ----------
        state : PaperMapState
            Modified in place.
        ctx : MappingContext
            Not used: the stepper was built at :meth:`init`.

        Returns
        -------
        PaperMapState
            ``state``.
        """
        state.mean, state.spare = state.stepper.advance_into(state.mean, state.spare)
        return state

