"""The mapper interface: the field reconstruction as a pluggable component beside the planner.

A *mapper* turns the robots' readings into a map of the whole field. Like a planner it is a
small frozen dataclass of hyperparameters (so a sweep over methods is a list of objects), and
its state is created by :meth:`Mapper.init` and threaded explicitly through
:meth:`Mapper.update` (assimilate one step's readings) and :meth:`Mapper.forecast` (carry the
map across one step of the field's evolution). The runner drives it, the recorder observes
its :class:`MapState`, and planners may read that state (``Observation.map``).

A mapper owns the arrays of its state: it may update them in place and returns the state;
nobody else writes to them. The same state, readings and generator give the same map.

Built-in mappers, by ``estimation.method``:

``"paper"`` (:mod:`fieldseek.estimation.paper.mapper`)
    The paper's reconstruction (Section III-C): PDE propagation with the known θ and v, and
    the view-scope Γ overwritten each step. It has no uncertainty model: its ``std`` is NaN.
``"plume"`` (:mod:`fieldseek.estimation.plume.mapper`)
    Source-term estimation: the field as the PDE's evolution of a few plumes whose number,
    positions and strengths are fitted to every reading so far.
``"enkf"`` (:mod:`fieldseek.estimation.enkf.mapper`)
    A shape-free ensemble Kalman filter over the grid with the PDE as its forecast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from fieldseek.errors import EpisodeError
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.field.pde import FieldStepper, make_stepper

__all__ = [
    "IDENTIFIABLE",
    "MapState",
    "Mapper",
    "MappingContext",
    "Readings",
    "check_map_outputs",
    "compiled",
    "expected_error_terms",
    "fused_fill",
    "has_std",
    "known_std",
    "needs_truth",
]

#: Field parameters a mapper can be asked to learn from the readings (``estimation.identify``).
IDENTIFIABLE = ("diffusion", "advection")


@dataclass(frozen=True)
class MappingContext:
    """Static facts of an episode that a mapper may use.

    Parameters
    ----------
    grid : Grid
        The node grid of Ω.
    boundary : str
        The walls: ``"dirichlet"`` or ``"neumann"`` (or another boundary the stepper knows).
    scheme : str
        The advection scheme of ``field.scheme`` (``"auto"`` resolves per θ and v).
    dt : float
        Step length t_s, time units.
    diffusion : float
        The scenario's θ, domain units² per unit time: the value to use when θ is not
        identified (the paper hands it to the reconstruction).
    advection : ndarray, shape (2,)
        The scenario's wind v, domain units per unit time (the same, for v).
    noise_std : float
        The readings' noise standard deviation, concentration units.
    steps : int
        The episode's step budget K.
    identify : tuple of str, optional
        Parameters to learn from the readings alone, a subset of :data:`IDENTIFIABLE`.
    prior_diffusion : float, optional
        Starting θ where ``"diffusion"`` is identified.
    prior_advection : ndarray, shape (2,), optional
        Starting v where ``"advection"`` is identified.
    """

    grid: Grid
    boundary: str
    scheme: str
    dt: float
    diffusion: float
    advection: FloatArray
    noise_std: float
    steps: int
    identify: tuple[str, ...] = ()
    prior_diffusion: float = 0.05
    prior_advection: FloatArray = field(default_factory=lambda: np.zeros(2))

    @property
    def start_diffusion(self) -> float:
        """θ the mapper starts from: the prior when identified, else the scenario's."""
        return self.prior_diffusion if "diffusion" in self.identify else self.diffusion

    @property
    def start_advection(self) -> FloatArray:
        """The wind the mapper starts from: the prior when identified, else the scenario's."""
        v = self.prior_advection if "advection" in self.identify else self.advection
        return np.asarray(v, dtype=np.float64).copy()

    def stepper(self, diffusion: float | None = None,
                advection: FloatArray | None = None) -> FieldStepper:
        """The project's PDE stepper on this grid and walls (no source term).

        Parameters
        ----------
        diffusion : float, optional
            θ (default: :attr:`start_diffusion`).
        advection : ndarray, shape (2,), optional
            v (default: :attr:`start_advection`).

        Returns
        -------
        FieldStepper
            Substeps automatically where ``dt`` exceeds the stability limit.
        """
        theta = self.start_diffusion if diffusion is None else float(diffusion)
        v = self.start_advection if advection is None else np.asarray(advection, np.float64)
        return make_stepper(self.grid, theta, v, self.dt, self.boundary, self.scheme)


@dataclass(frozen=True)
class Readings:
    """One step's measurements, as the mapper receives them.

    Parameters
    ----------
    step : int
        Step index k (time ``k * dt``).
    positions : ndarray, shape (M, 2)
        Where each reading was taken, domain units: the reporting robots, or with camera
        sensing every node of their patches (M = robots × nodes).
    values : ndarray, shape (M,)
        The readings, concentration units; NaN where a reading is missing.
    noise_std : float
        Their noise standard deviation, concentration units.
    centre : ndarray, shape (2,)
        The formation centre r_c, domain units.
    filter_mean : ndarray, shape (6,)
        The cooperative filter's ``[z, z_x, z_y, z_xx, z_xy, z_yy]`` at ``centre`` after this
        step's update (the paper's fill of Γ uses it).
    declared : ndarray, shape (S, 2), optional
        Sources the planner has declared so far, domain units (a mapper may seed its model
        with them).
    oracle : ndarray, shape (nx, ny), optional
        The true field, given only for the ``"truth"`` fill of the ``paper`` mapper (an
        oracle for studies); None otherwise.
    sensors : ndarray, shape (N', 2), optional
        The reporting robots' positions when ``positions`` are not the robots (camera
        sensing); None when they are.
    """

    step: int
    positions: FloatArray
    values: FloatArray
    noise_std: float
    centre: FloatArray
    filter_mean: FloatArray
    declared: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    oracle: FloatArray | None = None
    sensors: FloatArray | None = None


class MapState(Protocol):
    """What every mapper's state exposes (read-only for everyone but its mapper).

    A state may also expose ``unseen_std`` (nx, ny): the share of ``std`` that stands for
    sources no reading has found yet (``std² = σ_model² + unseen_std²``), so that a planner
    with its own model of undiscovered sources does not count them twice; and
    ``unseen_expected`` (nx, ny): their expected concentration, which the map leaves out and
    the expected mapping error counts (:func:`expected_error_terms`).
    """

    @property
    def mean(self) -> FloatArray:
        """The map ẑ, shape (nx, ny), concentration units."""
        ...

    @property
    def std(self) -> FloatArray:
        """Per-node standard deviation of ẑ, shape (nx, ny); NaN where the method has none."""
        ...

    @property
    def diffusion(self) -> float:
        """The θ the map is propagated with (estimated or given)."""
        ...

    @property
    def advection(self) -> FloatArray:
        """The v the map is propagated with, shape (2,)."""
        ...

    @property
    def sources(self) -> FloatArray:
        """The method's sources now, shape (S, 2), domain units.

        An emitter where it emits, an initial plume where its centre is at this step (empty
        when the method has no source model).
        """
        ...


class Mapper(Protocol):
    """A field reconstruction method (functional: state passed explicitly).

    Besides these, a mapper may declare capabilities the runner asks for instead of testing
    its type: ``identifies`` (the parameters of :data:`IDENTIFIABLE` it can learn; absent:
    all), ``compiled`` (its steps call compiled kernels; :func:`compiled`), ``needs_truth``
    (an oracle; :func:`needs_truth`), ``has_std`` (its map carries a σ; :func:`has_std`) and
    ``fused_fill()`` (:func:`fused_fill`).
    """

    @property
    def name(self) -> str:
        """Method name, as in ``estimation.method``."""
        ...

    def init(self, ctx: MappingContext, rng: np.random.Generator) -> Any:
        """Return the initial state (a :class:`MapState`) for an episode."""
        ...

    def update(self, state: Any, readings: Readings, ctx: MappingContext) -> Any:
        """Assimilate one step's readings; return the state.

        Parameters
        ----------
        state : MapState
            The state after the previous forecast (from :meth:`init` on step 0).
        readings : Readings
            This step's readings (NaN where missing).
        ctx : MappingContext
            Static facts of the episode.

        Returns
        -------
        MapState
            The state whose ``mean`` is the map at this step, given the readings so far.
        """
        ...

    def forecast(self, state: Any, ctx: MappingContext) -> Any:
        """Carry the map across one step ``dt`` of the field's evolution; return the state."""
        ...


def fused_fill(mapper: object) -> int | None:
    """The fill code the runner's compiled step may run in place of the mapper, or None.

    A mapper whose whole ``update``/``forecast`` is the paper's view-scope fill and a PDE
    step says so by a method ``fused_fill() -> int | None``
    (:class:`~fieldseek.estimation.paper.mapper.PaperMapper`); the runner then fuses it into
    its compiled observe call instead of calling the mapper each step.

    Parameters
    ----------
    mapper : Mapper
        Any mapper.

    Returns
    -------
    int or None
        A code of :data:`~fieldseek.estimation.paper.fill.FILL_CODES`; None to drive the
        mapper through ``update`` and ``forecast``.
    """
    method = getattr(mapper, "fused_fill", None)
    return None if method is None else method()


def has_std(mapper: object) -> bool:
    """Whether the mapper's state carries a σ map (attribute ``has_std``; absent: True).

    Parameters
    ----------
    mapper : Mapper
        Any mapper; ``paper``'s map has no σ (its ``std`` is NaN).

    Returns
    -------
    bool
        False only for a mapper that says it has none.
    """
    return bool(getattr(mapper, "has_std", True))


def check_map_outputs(mapper: object, step: int, diffusion: float, advection: Any,
                      std: FloatArray | None = None) -> None:
    """Hold a mapper's outputs to the rules a built-in's keep: finite θ̂ ≥ 0 and v̂, σ ≥ 0.

    The runner calls this where it reads them (θ̂ and v̂ every step, σ at snapshots), so a
    plugin's NaN or negative σ ends the run with one line instead of reaching a result.

    Parameters
    ----------
    mapper : Mapper
        The mapper (its ``name`` is quoted).
    step : int
        The step, for the message.
    diffusion : float
        θ̂, length² per unit time.
    advection : array_like, shape (2,)
        v̂, length per unit time.
    std : ndarray, shape (nx, ny), optional
        σ map (checked when given; NaN only allowed when the mapper has no σ).

    Raises
    ------
    EpisodeError
        Naming the mapper, the output and the step.
    """
    name = getattr(mapper, "name", type(mapper).__name__)
    vx, vy = (float(a) for a in advection)
    theta = float(diffusion)
    if not (math.isfinite(theta) and theta >= 0.0 and math.isfinite(vx) and math.isfinite(vy)):
        raise EpisodeError(f"mapper {name!r} reported θ = {theta:g}, v = [{vx:g}, {vy:g}] at "
                           f"step {step}; a mapper's θ must be finite and >= 0, its v finite")
    if std is None:
        return
    with np.errstate(invalid="ignore"):
        bad = bool(np.any(std < 0.0)) or bool(np.any(np.isposinf(std)))
    if bad or (has_std(mapper) and bool(np.isnan(std).any())):
        raise EpisodeError(f"mapper {name!r} reported a σ map with negative, infinite or NaN "
                           f"values at step {step}; σ must be finite and >= 0")


def needs_truth(mapper: object) -> bool:
    """Whether the mapper is an oracle that reads the true field (attribute ``needs_truth``)."""
    return bool(getattr(mapper, "needs_truth", False))


def compiled(mapper: object) -> bool:
    """Whether the mapper's steps call compiled kernels worth loading before the clock starts.

    Parameters
    ----------
    mapper : Mapper
        Any mapper; its optional attribute ``compiled`` says so (the built-ins do).

    Returns
    -------
    bool
        False for a mapper that does not say.
    """
    return bool(getattr(mapper, "compiled", False))


def known_std(state: object, std: FloatArray) -> FloatArray:
    """``std`` without the state's share for sources not yet found, shape (nx, ny).

    Parameters
    ----------
    state : MapState
        A mapper's state; its optional ``unseen_std`` (nx, ny) is the share of σ that stands
        for sources no reading has found yet.
    std : ndarray, shape (nx, ny)
        Its σ, concentration units.

    Returns
    -------
    ndarray, shape (nx, ny)
        √(σ² − σ_unseen²), the σ of what the mapper models (``std`` itself without the
        attribute), concentration units.
    """
    unseen = getattr(state, "unseen_std", None)
    if unseen is None:
        return std
    return np.sqrt(np.maximum(std * std - unseen * unseen, 0.0))


def expected_error_terms(state: object) -> tuple[FloatArray, float]:
    """What the map's expected mapping error is made of: a σ and an expected missing mass.

    The modelled part of the error is taken as Gaussian of σ :func:`known_std`; sources not
    yet found are rare and positive, so their expected |error| is their expected
    concentration (``unseen_expected``) summed over the nodes, not √(2/π) σ_unseen.

    Parameters
    ----------
    state : MapState
        A mapper's state.

    Returns
    -------
    std : ndarray, shape (nx, ny)
        σ of the modelled part, concentration units.
    missing : float
        Σ of the expected concentration of sources not yet found over the nodes
        (concentration units; 0 without ``unseen_expected``).
    """
    std = known_std(state, state.std)  # type: ignore[attr-defined]
    expected = getattr(state, "unseen_expected", None)
    return std, 0.0 if expected is None else float(np.sum(expected))
