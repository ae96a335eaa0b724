"""Options of the ``plume`` mapper: the fit, the search, the gate and the σ terms.

Every field of :class:`PlumeOptions` and of its group :class:`GateOptions` is an option
(:func:`fieldseek.options.option`): default, range and a one-line doc with units. The
scenario reads them all from the ``[estimation.plume]`` table (the group's keys included), and
an object built in Python is held to the same ranges (:func:`~fieldseek.options.check_fields`).
Why each default is what it is, with the measurements behind it: ``docs/plume.md``.

This module imports no other module of the mapper: the helpers take a :class:`PlumeOptions`
and the state, and :class:`~fieldseek.estimation.plume.mapper.PlumeMapper` is a
:class:`PlumeOptions` with the methods added.
"""

from __future__ import annotations

from dataclasses import dataclass

from fieldseek.checks import choice, integer, pair, real
from fieldseek.errors import ScenarioError
from fieldseek.estimation.paper.fill import FILL_MODES
from fieldseek.options import check_fields, group, option

__all__ = ["GateOptions", "PlumeOptions"]

#: Most sources a model may hold (the cost of a step grows with their number).
MAX_SOURCES = 64
#: Most readings the fit's window may hold (a step's cost grows with it).
MAX_FIT_WINDOW = 1_000_000
#: Most Levenberg–Marquardt iterations per fit (each costs two passes over the window).
MAX_ITERATIONS = 100
#: Most Gauss–Legendre nodes over an emitter's puff ages (each a term of every prediction).
MAX_QUADRATURE_ORDER = 100
#: Largest width, domain units or grid spacings: a width's square must not overflow.
MAX_WIDTH = 1e6
#: Largest bound of the identified wind, domain units per unit time (the stepper's substeps
#: grow with it).
MAX_WIND = 100.0


def _ordered(obj: object, *pairs: tuple[str, str]) -> None:
    """Raise unless each named ``low`` field is below its ``high`` field."""
    for low, high in pairs:
        lo, hi = getattr(obj, low), getattr(obj, high)
        if not lo < hi:
            raise ScenarioError(f"{type(obj).__name__}: {low} = {lo!r} must be below "
                                f"{high} = {hi!r}")


@dataclass(frozen=True)
class GateOptions:
    """Thresholds of the misfit tests and of the σ of sources not yet found.

    Each field is an option of ``[estimation.plume]`` (its doc in the field's metadata;
    :func:`fieldseek.options.options_of` lists them).

    Parameters
    ----------
    misfit_radius : float
        A reading belongs to a source within this many of its widths of its centre [3].
    misfit_low, misfit_high : float
        Reduced χ² of a source's readings (nominal noise) at which its doubt starts and is
        full [6, 24].
    misfit_min_readings : int
        Readings a source needs before its χ² is judged [20].
    growth_low, growth_high : float
        Relative mass an emitter gained since a reading last came within ``misfit_radius``
        of its widths, at which doubt starts and is full [0.1, 0.5].
    stale_low, stale_high : float
        Relative difference ``|M − F| / max(|M|, |F|)`` of the map and the analytic model
        at which the paper's map starts to replace the model and does fully [0.25, 0.5].
    stale_floor : float
        Floor of that ratio's denominator, relative to the map's peak [0.01].
    unseen_sigmas : float
        A plume is detected by a reading where it exceeds this many noise σ [3].
    unseen_prior : float
        Expected number of sources beyond the trusted ones, a priori [1].
    unseen_every : int
        Steps between refreshes of the σ of sources not yet found [10].
    unseen_floor : float
        That σ is dropped where it is below this many noise σ [1].

    Raises
    ------
    ScenarioError
        For a value outside its range, or a ``*_low`` not below its ``*_high``.
    """

    misfit_radius: float = option(
        3.0, real(0.0, strict=True),
        "a reading belongs to a source within this many of its widths of its centre")
    misfit_low: float = option(
        6.0, real(0.0), "reduced χ² of a source's readings (nominal noise) where doubt starts")
    misfit_high: float = option(
        24.0, real(0.0), "reduced χ² where the doubt is full (above misfit_low)")
    misfit_min_readings: int = option(
        20, integer(0), "readings a source needs before its χ² is judged")
    growth_low: float = option(
        0.1, real(0.0),
        "relative mass an emitter gained since a reading came near, where doubt starts")
    growth_high: float = option(
        0.5, real(0.0), "relative mass gained where the doubt is full (above growth_low)")
    stale_low: float = option(
        0.25, real(0.0),
        "relative map-model difference |M − F| / max(|M|, |F|) where the paper's map starts")
    stale_high: float = option(
        0.5, real(0.0), "relative map-model difference where the paper's map takes over")
    stale_floor: float = option(
        0.01, real(0.0, strict=True),
        "floor of that difference's denominator, relative to the map's peak")
    unseen_sigmas: float = option(
        3.0, real(0.0, strict=True),
        "noise σ a plume must exceed at a reading to be detected (sources not yet found)")
    unseen_prior: float = option(
        1.0, real(0.0), "expected number of sources beyond the trusted ones, a priori")
    unseen_every: int = option(
        10, integer(1), "steps between refreshes of the σ of sources not yet found")
    unseen_floor: float = option(
        1.0, real(0.0), "that σ is dropped where below this many noise σ")

    def __post_init__(self) -> None:
        check_fields(self)
        _ordered(self, ("misfit_low", "misfit_high"), ("growth_low", "growth_high"),
                 ("stale_low", "stale_high"))


@dataclass(frozen=True)
class PlumeOptions:
    """The options of the ``plume`` mapper (its class without the methods).

    Each field is an option of ``[estimation.plume]`` (its doc in the field's metadata;
    :func:`fieldseek.options.options_of` lists them).

    Parameters
    ----------
    fill : {"local-model", "interpolate", "truth"}
        Fill of the paper's reconstruction run inside ["local-model"].
    max_sources : int
        Upper bound on the number of sources K, at most :data:`MAX_SOURCES`; the BIC chooses
        below it [8].
    fit_window : int
        Readings (rows: a camera's block counts once) the fit re-reads every step; older
        ones are folded into a Gaussian prior on the parameters (:mod:`.prior`), so a step
        costs the same at any step index [800].
    initial_width : float
        Width of a new source, domain units; the fit moves it [5].
    width_bounds : tuple of float
        Bounds (low < high) of a source's width, grid spacings [(0.5, 30)].
    quadrature_order : int
        Gauss–Legendre nodes over an emitter's puff ages [12].
    iterations : int
        Levenberg–Marquardt iterations per step, warm-started [1].
    search_every : int
        Steps between structural moves [5].
    search_iterations : int
        Iterations given to a structural candidate before its BIC is compared [3].
    add_iterations : int
        Iterations given to an *add* candidate [3].
    bic_margin : float
        BIC decrease (χ² units) a move adding parameters must achieve [10].
    add_threshold : float
        Worst residual, in the readings' noise σ (not the fit's noise scale), that triggers
        an *add* move [6].
    gate_low, gate_high : float
        Uncertainty ``sd(log mass) + sd(position)/width`` of a source (its field's relative
        L1 change under one standard deviation) below which it is trusted fully and above
        which the paper's map replaces it [0.3, 1.0].
    gate_seen : float
        A trusted source had a reading within this many widths of its centre [2].
    discrepancy : float
        Relative model discrepancy at the map's peak (dimensionless): the std term
        ``σ_disc = discrepancy · M_max^(1-p) |M|^p`` [0.0005].
    discrepancy_power : float
        The exponent p ∈ (0, 1] of that term [0.8].
    wall_discrepancy : float
        Fraction of the walls' effect on the map (map minus free-space model) taken as
        uncertain [0].
    max_wind : float
        Bound of each identified wind component, domain units per unit time [1].
    checks : GateOptions
        The misfit tests and the σ of sources not yet found.

    Raises
    ------
    ScenarioError
        For a value outside its range, ``gate_low`` not below ``gate_high`` or the width
        bounds out of order.
    """

    fill: str = option("local-model", choice(*FILL_MODES),
                       "fill of the paper's reconstruction run inside")
    max_sources: int = option(8, integer(1, MAX_SOURCES),
                              "most sources K of the model; the BIC chooses below it")
    fit_window: int = option(
        800, integer(1, MAX_FIT_WINDOW),
        "readings the fit re-reads each step; older ones live on as a prior on the parameters")
    initial_width: float = option(5.0, real(0.0, strict=True, hi=MAX_WIDTH),
                                  "width of a new source, domain units")
    width_bounds: tuple[float, float] = option(
        (0.5, 30.0), pair(real(0.0, strict=True, hi=MAX_WIDTH)),
        "bounds (low < high) of a source's width, grid spacings")
    quadrature_order: int = option(12, integer(1, MAX_QUADRATURE_ORDER),
                                   "Gauss–Legendre nodes over an emitter's puff ages")
    iterations: int = option(1, integer(1, MAX_ITERATIONS),
                             "Levenberg–Marquardt iterations per step, warm-started")
    search_every: int = option(5, integer(1), "steps between structural moves")
    search_iterations: int = option(
        3, integer(1, MAX_ITERATIONS),
        "LM iterations of a structural candidate before its BIC is compared")
    add_iterations: int = option(3, integer(1, MAX_ITERATIONS),
                                 "LM iterations of an add candidate")
    bic_margin: float = option(10.0, real(0.0),
                               "BIC decrease a move adding parameters must achieve, χ² units")
    add_threshold: float = option(
        6.0, real(0.0), "worst residual that triggers an add move, readings' noise σ")
    gate_low: float = option(
        0.3, real(0.0),
        "source uncertainty sd(log mass) + sd(position)/width below which it is trusted")
    gate_high: float = option(
        1.0, real(0.0), "source uncertainty above which the paper's map replaces it")
    gate_seen: float = option(
        2.0, real(0.0), "a trusted source had a reading within this many of its widths")
    discrepancy: float = option(
        0.0005, real(0.0), "relative model discrepancy at the map's peak (a std term)")
    discrepancy_power: float = option(
        0.8, real(0.0, strict=True, hi=1.0),
        "exponent p of the discrepancy term discrepancy · M_max^(1-p) |M|^p")
    wall_discrepancy: float = option(
        0.0, real(0.0), "fraction of the walls' effect on the map taken as uncertain")
    max_wind: float = option(
        1.0, real(0.0, hi=MAX_WIND),
        "bound of each identified wind component, domain units per unit time")
    checks: GateOptions = group(GateOptions)

    def __post_init__(self) -> None:
        check_fields(self)
        if not isinstance(self.checks, GateOptions):
            raise ScenarioError(f"{type(self).__name__}: checks = {self.checks!r} must be a "
                                "GateOptions")
        _ordered(self, ("gate_low", "gate_high"))
        lo, hi = self.width_bounds
        if not lo < hi:
            raise ScenarioError(f"{type(self).__name__}: width_bounds = {self.width_bounds!r}"
                                " must be (low, high) with low < high")
