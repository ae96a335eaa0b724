"""Strategies (× reconstruction methods) × seeds on one scenario: Fig. 5 with statistics.

``compare_strategies`` runs every (arm, seed) pair, in parallel worker processes when asked,
and aggregates the final mapping errors (mean, std, 95% t-interval), the mean mapping error
curve with a 95% band per step, and paired tests of every arm against the first. An *arm* is a
strategy with the scenario's mapper, or, when several ``methods`` are given, a
``strategy+method`` pair; then every strategy's methods are also compared pairwise with its
first method (``paired_methods``).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fieldseek.experiment.metrics import steps_to_error
from fieldseek.experiment.runner import run_episode
from fieldseek.plugins import load_plugins
from fieldseek.scenario import Scenario, ScenarioError
from fieldseek.studies.backends import worker_setup
from fieldseek.studies.stats import median_with_interval, paired_comparison, summarize

#: The strategies ``fieldseek compare`` runs by default (the paper's Fig. 5).
DEFAULT_STRATEGIES = ("proposed", "lawnmower", "random")
#: Summary keys aggregated per strategy besides the final mapping error.
AGGREGATED_KEYS = ("final_normalized_error", "coverage", "sources_found", "path_length",
                   "steps_per_second", "final_calibration", "final_calibration_all",
                   "final_std_mean")


@dataclass(frozen=True)
class EpisodeOutcome:
    """What a comparison keeps of one episode: its summary and its mapping-error curves.

    ``normalized_error`` (e_M / Σ|z| per step) lets the comparison report steps to any
    normalised error, not only the summary's ``ERROR_TARGETS``.
    """

    strategy: str
    seed: int
    summary: dict[str, Any]
    mapping_error: list[float]
    method: str | None = None
    normalized_error: list[float] = field(default_factory=list)

    @property
    def arm(self) -> str:
        """``strategy``, or ``strategy+method`` when the method was chosen for it."""
        return arm_name(self.strategy, self.method)


@dataclass(frozen=True)
class FailedRun:
    """An (arm, seed) run that raised: kept by a comparison that goes on past failures."""

    strategy: str
    seed: int
    method: str | None
    error: str

    @property
    def arm(self) -> str:
        """The arm's name (:func:`arm_name`)."""
        return arm_name(self.strategy, self.method)

    def describe(self) -> str:
        """``arm seed N: Error: message`` on one line."""
        return " ".join(f"{self.arm} seed {self.seed}: {self.error}".split())


def _failed(strategy: str, seed: int, method: str | None, err: BaseException) -> FailedRun:
    return FailedRun(strategy, seed, method, f"{type(err).__name__}: {err}")


def arm_name(strategy: str, method: str | None) -> str:
    """Name of a comparison arm: ``strategy`` or ``strategy+method``."""
    return strategy if method is None else f"{strategy}+{method}"


def run_one(scenario: Scenario, strategy: str, seed: int, method: str | None = None,
            plugins: Sequence[str] = ()) -> EpisodeOutcome:
    """Run one episode and keep its outcome (top-level, so worker processes can pickle it).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategy : str
        A registered strategy name.
    seed : int
        The episode's seed.
    method : str, optional
        A registered reconstruction method (default: the scenario's ``estimation.method``).
    plugins : sequence of str, optional
        Plugin modules to import first (they register strategies; once per process).

    Returns
    -------
    EpisodeOutcome
        Its summary and mapping-error curve.
    """
    if plugins:
        load_plugins(plugins)
    res = run_episode(scenario, strategy=strategy, seed=seed, method=method)
    return EpisodeOutcome(strategy, seed, res.summary(), res.mapping_error.tolist(), method,
                          res.normalized_error.tolist())


def _arms(strategies: Sequence[str],
          methods: Sequence[str] | None) -> list[tuple[str, str | None]]:
    if not methods:
        return [(s, None) for s in strategies]
    return [(s, m) for s in strategies for m in methods]


def _variant(scenario: Scenario, strategy: str, method: str | None) -> Scenario:
    """The scenario of one arm: its strategy and method as overrides of the file's keys."""
    overrides: dict[str, str] = {}
    if strategy != scenario.planner.strategy:
        overrides["planner.strategy"] = strategy
    if method is not None and method != scenario.estimation.method:
        overrides["estimation.method"] = method
    return scenario.with_overrides(overrides) if overrides else scenario


Arms = dict[tuple[str, str | None], Scenario]
"""The scenario of each arm, by (strategy, method or None)."""


def arm_scenarios(scenario: Scenario, strategies: Sequence[str],
                  methods: Sequence[str] | None = None) -> Arms:
    """The scenario of every arm, each read and checked once (a bad arm is refused first).

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategies : sequence of str
        Registered strategy names.
    methods : sequence of str, optional
        Reconstruction methods crossed with the strategies (default: the scenario's).

    Returns
    -------
    dict
        (strategy, method or None) → the scenario with ``planner.strategy`` and
        ``estimation.method`` overridden.

    Raises
    ------
    ScenarioError
        For an arm the scenario refuses (``method = "paper"`` with ``estimation.identify``).
    """
    return {arm: _variant(scenario, *arm) for arm in _arms(strategies, methods)}


def iterate_outcomes(scenario: Scenario, strategies: Sequence[str], seeds: Sequence[int],
                     workers: int = 1, methods: Sequence[str] | None = None,
                     plugins: Sequence[str] = (), variants: Arms | None = None,
                     keep_going: bool = False) -> Iterator[EpisodeOutcome | FailedRun]:
    """Yield the outcome of every (arm, seed) pair as it completes.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategies : sequence of str
        Registered strategy names.
    seeds : sequence of int
        Seeds; every strategy runs every seed (paired comparisons).
    workers : int, optional
        Worker processes (1: in this process; never more than the runs). They exit when
        this process dies and ignore Ctrl-C (:func:`~fieldseek.studies.backends.worker_setup`).
    methods : sequence of str, optional
        Reconstruction methods; every strategy runs with each (default: the scenario's).
    plugins : sequence of str, optional
        Plugin modules every worker imports before its episodes.
    variants : dict, optional
        The arms' scenarios (:func:`arm_scenarios`), when the caller built them already.
    keep_going : bool, optional
        Yield a :class:`FailedRun` for a run that raised and go on (default: the first
        failure raises). A lost worker pool or a :class:`ScenarioError` always raises.

    Yields
    ------
    EpisodeOutcome or FailedRun
        In completion order (a FailedRun only with ``keep_going``).
    """
    arms = _arms(strategies, methods)
    if variants is None:
        variants = arm_scenarios(scenario, strategies, methods)
    runs = [(s, m, seed) for s, m in arms for seed in seeds]
    plugins = tuple(plugins)
    workers = min(workers, len(runs))
    if workers <= 1:
        for s, m, seed in runs:
            try:
                yield run_one(variants[s, m], s, seed, m, plugins)
            except (ScenarioError, BrokenProcessPool):
                raise
            except Exception as err:
                if not keep_going:
                    raise
                yield _failed(s, seed, m, err)
        return
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=worker_setup, initargs=(plugins, os.getpid())) as pool:
        futures = {pool.submit(run_one, variants[s, m], s, seed, m, plugins): (s, m, seed)
                   for s, m, seed in runs}
        try:
            for future in as_completed(futures):
                try:
                    yield future.result()
                except (ScenarioError, BrokenProcessPool):
                    raise
                except Exception as err:
                    if not keep_going:
                        raise
                    s, m, seed = futures[future]
                    yield _failed(s, seed, m, err)
        finally:  # a failure that ends the comparison: do not wait for the others
            for future in futures:
                future.cancel()


def _curve_stats(curves: list[list[float]]) -> tuple[list[float], list[float], list[float]]:
    """Per-step mean and 95% band; runs that ended early contribute up to their end."""
    length = max(len(c) for c in curves)
    table = np.full((len(curves), length), np.nan)
    for n, c in enumerate(curves):
        table[n, : len(c)] = c
    stats = [summarize(table[:, k]) for k in range(length)]
    return ([s.mean for s in stats], [s.ci95[0] for s in stats], [s.ci95[1] for s in stats])


def aggregate(scenario_name: str, seeds: Sequence[int], strategies: Sequence[str],
              outcomes: Sequence[EpisodeOutcome], methods: Sequence[str] | None = None,
              error_targets: Sequence[float] = ()) -> dict[str, Any]:
    """The ``comparison.json`` document (DESIGN.md §4) from a list of outcomes.

    Parameters
    ----------
    scenario_name : str
        Scenario name.
    seeds : sequence of int
        The seeds, in order.
    strategies : sequence of str
        The strategies, in order; the first is compared pairwise with each other.
    outcomes : sequence of EpisodeOutcome
        One per (arm, seed), any order.
    methods : sequence of str, optional
        The reconstruction methods each strategy ran with, in order (None: the scenario's).
    error_targets : sequence of float, optional
        Normalised errors to report steps to, besides the summary's ``ERROR_TARGETS``
        (read from each outcome's ``normalized_error``).

    Returns
    -------
    dict
        ``{"scenario", "seeds", "strategies": {arm: {"final_mapping_error": {"mean", "std",
        "ci95", "values"}, "mean_curve", "band95", <other keys>}}, "paired": {...}}``, and
        ``"methods"`` and ``"paired_methods"`` when methods were given.
    """
    by_key = {(o.arm, o.seed): o for o in outcomes}
    arms = [arm_name(s, m) for s, m in _arms(strategies, methods)]
    doc: dict[str, Any] = {"scenario": scenario_name, "seeds": list(seeds), "strategies": {}}
    finals: dict[str, list[float]] = {}
    for name in arms:
        runs = [by_key[(name, seed)] for seed in seeds]
        finals[name] = [float(o.summary["final_mapping_error"]) for o in runs]
        mean_curve, lo, hi = _curve_stats([o.mapping_error for o in runs])
        entry: dict[str, Any] = {
            "final_mapping_error": {**summarize(finals[name]).as_dict(),
                                    "values": finals[name]},
            "mean_curve": mean_curve,
            "band95": [lo, hi],
        }
        entry["steps_to_error"] = {
            target: median_with_interval([_steps(o.summary, target) for o in runs]).as_dict()
            for target in runs[0].summary.get("steps_to_error", {})}
        for x in error_targets:
            entry["steps_to_error"].setdefault(f"{x:g}", median_with_interval(
                [_steps_on_curve(o, x) for o in runs]).as_dict())
        entry["steps_to_confidence"] = median_with_interval(
            [_confidence_step(o.summary) for o in runs]).as_dict()
        for key in AGGREGATED_KEYS:
            entry[key] = summarize([np.nan if o.summary[key] is None else float(o.summary[key])
                                    for o in runs]).as_dict()
        doc["strategies"][name] = entry
    doc["paired"] = {f"{arms[0]} - {other}": _paired(finals, arms[0], other)
                     for other in arms[1:]}
    if methods:
        doc["methods"] = list(methods)
        doc["paired_methods"] = {
            f"{arm_name(s, methods[0])} - {arm_name(s, m)}":
                _paired(finals, arm_name(s, methods[0]), arm_name(s, m))
            for s in strategies for m in methods[1:]}
    return doc


def _steps(summary: dict[str, Any], target: str) -> float:
    """A run's steps to a normalised error, +inf where it never got there."""
    k = summary["steps_to_error"][target]
    return float("inf") if k is None else float(k)


def _steps_on_curve(outcome: EpisodeOutcome, target: float) -> float:
    """A run's steps to a normalised error read off its curve, +inf where never."""
    k = steps_to_error(np.asarray(outcome.normalized_error, dtype=np.float64), target)
    return float("inf") if k is None else float(k)


def _confidence_step(summary: dict[str, Any]) -> float:
    """The step at which ``planner.confidence`` ended a run, +inf where it did not."""
    k = summary.get("confidence_step")
    return float("inf") if k is None else float(k)


def _paired(finals: dict[str, list[float]], first: str, other: str) -> dict[str, Any]:
    pc = paired_comparison(finals[first], finals[other])
    return {"n": pc.n, "mean_difference": pc.mean_difference, "ci95": list(pc.ci95),
            "t_pvalue": pc.t_pvalue, "wilcoxon_pvalue": pc.wilcoxon_pvalue,
            f"{first}_better": pc.a_better}


def compare_strategies(scenario: Scenario, strategies: Sequence[str] = DEFAULT_STRATEGIES,
                       seeds: Sequence[int] = tuple(range(20)), workers: int = 1,
                       on_outcome: Callable[[EpisodeOutcome | FailedRun], None] | None = None,
                       methods: Sequence[str] | None = None,
                       plugins: Sequence[str] = (),
                       error_targets: Sequence[float] = (),
                       variants: Arms | None = None) -> dict[str, Any]:
    """Run and aggregate a comparison; see :func:`aggregate` for the document returned.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategies : sequence of str, optional
        Strategy names (default: proposed, lawnmower, random).
    seeds : sequence of int, optional
        Seeds (default: 0..19).
    workers : int, optional
        Worker processes.
    on_outcome : callable, optional
        Called with each outcome as it arrives (e.g. to advance a progress bar).
    methods : sequence of str, optional
        Reconstruction methods to cross with the strategies (default: the scenario's).
    plugins : sequence of str, optional
        Plugin modules the workers import (``--plugin``).
    error_targets : sequence of float, optional
        Normalised errors to report steps to besides ``ERROR_TARGETS`` (``--error-target``).
    variants : dict, optional
        The arms' scenarios (:func:`arm_scenarios`), when the caller built them already.

    Returns
    -------
    dict
        The ``comparison.json`` document. When runs failed, it is aggregated over the seeds
        that ran in every arm (the pairs stay paired), and holds ``"failed"`` (``arm``,
        ``seed``, ``error`` of each) and ``"seeds_requested"``.

    Raises
    ------
    ComparisonFailed
        When no seed ran in every arm.
    """
    outcomes: list[EpisodeOutcome] = []
    failures: list[FailedRun] = []
    for outcome in iterate_outcomes(scenario, strategies, seeds, workers, methods, plugins,
                                    variants, keep_going=True):
        if isinstance(outcome, FailedRun):
            failures.append(outcome)
        else:
            outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
    if not failures:
        return aggregate(scenario.name, seeds, strategies, outcomes, methods, error_targets)
    lost = {f.seed for f in failures}
    complete = [seed for seed in seeds if seed not in lost]
    if not complete:
        raise ComparisonFailed(failures, len(outcomes) + len(failures))
    kept = [o for o in outcomes if o.seed not in lost]
    doc = aggregate(scenario.name, complete, strategies, kept, methods, error_targets)
    doc["seeds_requested"] = list(seeds)
    doc["failed"] = [{"arm": f.arm, "seed": f.seed, "error": f.error} for f in failures]
    return doc


class ComparisonFailed(RuntimeError):
    """No seed ran in every arm: nothing to compare.

    Parameters
    ----------
    failures : sequence of FailedRun
        The runs that raised.
    runs : int
        Runs in the comparison.
    """

    def __init__(self, failures: Sequence[FailedRun], runs: int) -> None:
        self.failures = list(failures)
        super().__init__(f"{len(self.failures)} of {runs} runs failed, no seed ran in every "
                         f"arm: {failed_list(self.failures)}")


#: Failed runs named in a one-line message (the rest counted).
NAMED_FAILURES = 5


def failed_list(failures: Sequence[FailedRun], limit: int = NAMED_FAILURES) -> str:
    """The first ``limit`` failed runs as ``arm seed N: Error: message; ...`` (+ how many more).

    Parameters
    ----------
    failures : sequence of FailedRun
        The runs that raised.
    limit : int, optional
        How many to name.

    Returns
    -------
    str
        One line.
    """
    named = "; ".join(f.describe() for f in failures[:limit])
    more = len(failures) - limit
    return named + (f"; and {more} more" if more > 0 else "")
