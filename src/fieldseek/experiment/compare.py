"""Strategies × seeds on one scenario: the paper's Fig. 5 with statistics.

``compare_strategies`` runs every (strategy, seed) pair, in parallel worker processes when
asked, and aggregates the final mapping errors (mean, std, 95% t-interval), the mean mapping
error curve with a 95% band per step, and paired tests of every strategy against the first.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from fieldseek.experiment.backends import worker_setup
from fieldseek.experiment.runner import run_episode
from fieldseek.experiment.stats import paired_comparison, summarize
from fieldseek.plugins import load_plugins
from fieldseek.scenario import Scenario

#: The strategies ``fieldseek compare`` runs by default (the paper's Fig. 5).
DEFAULT_STRATEGIES = ("proposed", "lawnmower", "random")
#: Summary keys aggregated per strategy besides the final mapping error.
AGGREGATED_KEYS = ("final_normalized_error", "coverage", "sources_found", "path_length",
                   "steps_per_second")


@dataclass(frozen=True)
class EpisodeOutcome:
    """What a comparison keeps of one episode: its summary and its mapping-error curve."""

    strategy: str
    seed: int
    summary: dict[str, Any]
    mapping_error: list[float]


def run_one(scenario: Scenario, strategy: str, seed: int,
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
    plugins : sequence of str, optional
        Plugin modules to import first (they register strategies; once per process).

    Returns
    -------
    EpisodeOutcome
        Its summary and mapping-error curve.
    """
    if plugins:
        load_plugins(plugins)
    res = run_episode(scenario, strategy=strategy, seed=seed)
    return EpisodeOutcome(strategy, seed, res.summary(), res.mapping_error.tolist())


def iterate_outcomes(scenario: Scenario, strategies: Sequence[str], seeds: Sequence[int],
                     workers: int = 1, plugins: Sequence[str] = ()) -> Iterator[EpisodeOutcome]:
    """Yield the outcome of every (strategy, seed) pair as it completes.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    strategies : sequence of str
        Registered strategy names.
    seeds : sequence of int
        Seeds; every strategy runs every seed (paired comparisons).
    workers : int, optional
        Worker processes (1: in this process; never more than the pairs). They exit when
        this process dies and ignore Ctrl-C (:func:`~fieldseek.experiment.backends.worker_setup`).
    plugins : sequence of str, optional
        Plugin modules every worker imports before its episodes.

    Yields
    ------
    EpisodeOutcome
        In completion order.
    """
    pairs = [(s, seed) for s in strategies for seed in seeds]
    plugins = tuple(plugins)
    workers = min(workers, len(pairs))
    if workers <= 1:
        for s, seed in pairs:
            yield run_one(scenario, s, seed, plugins)
        return
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context,
                             initializer=worker_setup, initargs=(plugins, os.getpid())) as pool:
        futures = [pool.submit(run_one, scenario, s, seed, plugins) for s, seed in pairs]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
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
              outcomes: Sequence[EpisodeOutcome]) -> dict[str, Any]:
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
        One per (strategy, seed), any order.

    Returns
    -------
    dict
        ``{"scenario", "seeds", "strategies": {name: {"final_mapping_error": {"mean", "std",
        "ci95", "values"}, "mean_curve", "band95", <other keys>}}, "paired": {...}}``.
    """
    by_key = {(o.strategy, o.seed): o for o in outcomes}
    doc: dict[str, Any] = {"scenario": scenario_name, "seeds": list(seeds), "strategies": {}}
    finals: dict[str, list[float]] = {}
    for name in strategies:
        runs = [by_key[(name, seed)] for seed in seeds]
        finals[name] = [float(o.summary["final_mapping_error"]) for o in runs]
        mean_curve, lo, hi = _curve_stats([o.mapping_error for o in runs])
        entry: dict[str, Any] = {
            "final_mapping_error": {**summarize(finals[name]).as_dict(),
                                    "values": finals[name]},
            "mean_curve": mean_curve,
            "band95": [lo, hi],
        }
        for key in AGGREGATED_KEYS:
            entry[key] = summarize([float(o.summary[key]) for o in runs]).as_dict()
        doc["strategies"][name] = entry
    first = strategies[0]
    doc["paired"] = {}
    for other in strategies[1:]:
        pc = paired_comparison(finals[first], finals[other])
        doc["paired"][f"{first} - {other}"] = {
            "n": pc.n, "mean_difference": pc.mean_difference, "ci95": list(pc.ci95),
            "t_pvalue": pc.t_pvalue, "wilcoxon_pvalue": pc.wilcoxon_pvalue,
            f"{first}_better": pc.a_better}
    return doc


def compare_strategies(scenario: Scenario, strategies: Sequence[str] = DEFAULT_STRATEGIES,
                       seeds: Sequence[int] = tuple(range(20)), workers: int = 1,
                       on_outcome: Callable[[EpisodeOutcome], None] | None = None,
                       plugins: Sequence[str] = ()) -> dict[str, Any]:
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
    plugins : sequence of str, optional
        Plugin modules the workers import (``--plugin``).

    Returns
    -------
    dict
        The ``comparison.json`` document.
    """
    outcomes = []
    for outcome in iterate_outcomes(scenario, strategies, seeds, workers, plugins):
        outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
    return aggregate(scenario.name, seeds, strategies, outcomes)
