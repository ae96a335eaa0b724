"""The state of the ``plume`` mapper: its maps, its model and fit, the reading history.

A leaf of the package beside :mod:`.options`: the helpers (:mod:`.gate`, :mod:`.misfit`,
:mod:`.unseen`, :mod:`.search`) take a :class:`PlumeMapState` and the options, never the
mapper.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fieldseek.estimation.paper.mapper import PaperMapState
from fieldseek.estimation.plume.fit import FitResult, History, Model
from fieldseek.estimation.plume.footprint import Footprint
from fieldseek.estimation.plume.model import KIND_PLUME, quadrature
from fieldseek.field.grid import FloatArray
from fieldseek.field.pde import FieldStepper

__all__ = ["PlumeMapState"]


@dataclass
class PlumeMapState:
    """State of the ``plume`` mapper (its arrays are updated in place).

    Attributes
    ----------
    mean : ndarray, shape (nx, ny)
        The map ẑ (the model map blended with the paper's where the model is doubtful).
    model_map : ndarray, shape (nx, ny)
        The model map M, evolved by the stepper.
    spare : ndarray, shape (nx, ny)
        Second buffer of the propagation.
    doubt : ndarray, shape (nx, ny)
        Blend weight g ∈ [0, 1] of the paper's map.
    paper : PaperMapState
        The paper's reconstruction run alongside.
    model : Model
        The sources, θ and v.
    fit : FitResult
        The last fit.
    history : History
        Every valid reading.
    trusted : ndarray of bool, shape (S,)
        Sources reported in ``sources`` (doubt below
        :data:`~fieldseek.estimation.plume.mapper.TRUST_DOUBT`).
    identify : tuple of str
        The parameters identified this step: ``ctx.identify`` once a source is trusted and
        while the model explains every reading (θ and v must not bend to readings of a
        source the model lacks yet), else none.
    noise : float
        σ the fit weighs the readings with, concentration units: the readings' noise, or the
        residuals' robust scale when larger.
    declared_tried : int
        Declared sources already offered to the search.
    source_doubt : ndarray, shape (S,)
        The gate's doubt per source in [0, 1] (the paper's share where it dominates).
    stepper : FieldStepper
        The stepper of ``model_map`` (θ, v of the model).
    emission : ndarray, shape (nx, ny)
        Release of the fitted emitters per substep (zero without emitters).
    t : float
        Time of the map, time units.
    step : int
        Steps updated so far.
    track : ndarray, shape (K + 1, 3)
        ``[t, x, y]`` of the brightest source's centre per step (for the wind restart).
    track_n : int
        Rows of ``track`` in use.
    quad : tuple of ndarray
        Gauss–Legendre nodes and weights on [0, 1] for the emitters' puff ages.
    unseen, unseen_mean : ndarray, shape (nx, ny), optional
        σ and mean of sources not yet found (:mod:`.unseen`), concentration units, and
        ``unseen_step``, the step it was computed at (it is refreshed every
        ``checks.unseen_every`` steps).
    footprint : Footprint
        The last reading at each node (:mod:`.footprint`): what the gate asks of the
        readings before the fit's window.
    checked : ndarray, shape (S,)
        The misfit tests' doubt per source (:mod:`.misfit`), and ``stale`` (nx, ny)
        the paper's weight where the map holds mass the model does not explain; both are
        refreshed on the steps of the structural search (the only steps S changes).
    """

    mean: FloatArray
    model_map: FloatArray
    spare: FloatArray
    doubt: FloatArray
    paper: PaperMapState
    model: Model
    fit: FitResult
    history: History
    trusted: np.ndarray
    stepper: FieldStepper
    emission: FloatArray
    t: float = 0.0
    step: int = 0
    track: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    track_n: int = 0
    identify: tuple[str, ...] = ()
    noise: float = 1.0
    declared_tried: int = 0
    source_doubt: FloatArray = field(default_factory=lambda: np.zeros(0))
    quad: tuple[FloatArray, FloatArray] = field(default_factory=lambda: quadrature(1))
    unseen: FloatArray | None = None
    unseen_mean: FloatArray | None = None
    unseen_step: int = -1
    checked: FloatArray = field(default_factory=lambda: np.zeros(0))
    stale: FloatArray | None = None
    footprint: Footprint | None = None
    inner: Any = None  # the PaperMapper run inside, set by the mapper's init
    _std: FloatArray | None = None
    _std_fn: Any = None  # state -> std, set by the mapper's init

    def record(self, xy: FloatArray, t: float, values: FloatArray, offsets: FloatArray,
               weights: FloatArray | None = None) -> None:
        """Store readings in the history (the fit's window) and the footprint.

        Parameters
        ----------
        xy : ndarray, shape (M, 2)
            Positions, domain units.
        t : float
            Their time, time units.
        values : ndarray, shape (M,)
            Readings (finite), concentration units.
        offsets : ndarray, shape (OFFSET_ROWS, M) or (M,)
            The walls' offsets (see :meth:`~.fit.History.append`).
        weights : ndarray, shape (M,), optional
            Readings each row stands for (default 1).
        """
        self.history.append(xy, t, values, offsets, weights)
        if self.footprint is not None:
            self.footprint.record(xy, t)

    @property
    def std(self) -> FloatArray:
        """Per-node standard deviation of ``mean``, shape (nx, ny) (computed when read)."""
        if self._std is None:
            self._std = self._std_fn(self)
        return self._std

    @property
    def unseen_std(self) -> FloatArray:
        """The share of ``std`` for sources not yet found, shape (nx, ny), concentration units.

        ``std² = σ_model² + unseen_std²``; a planner with its own model of undiscovered
        sources (``informative``) removes it. Zero when the prior is off.
        """
        std = self.std  # computes the share when it is stale
        return std * 0.0 if self.unseen is None else self.unseen

    @property
    def unseen_expected(self) -> FloatArray:
        """Expected concentration of sources not yet found, shape (nx, ny), concentration units.

        What the map leaves out where no reading has ruled a hidden plume out; the expected
        mapping error counts it in place of the Gaussian √(2/π) ``unseen_std``.
        """
        std = self.std
        return std * 0.0 if self.unseen_mean is None else self.unseen_mean

    @property
    def diffusion(self) -> float:
        """The θ of the model, domain units² per unit time."""
        return float(self.model.theta)

    @property
    def advection(self) -> FloatArray:
        """The v of the model, shape (2,), domain units per unit time."""
        return self.model.v.copy()

    @property
    def sources(self) -> FloatArray:
        """Trusted sources now, shape (S, 2): emitters where they emit, plumes' centres now."""
        m = self.model
        pos = m.src[:, :2] + np.where(m.kinds[:, None] == KIND_PLUME, self.t * m.v[None, :],
                                      0.0)
        return np.asarray(pos[self.trusted].reshape(-1, 2))

