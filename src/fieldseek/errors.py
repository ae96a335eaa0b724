"""Errors that end a run, beside :class:`fieldseek.scenario.ScenarioError` for bad input."""

from __future__ import annotations

__all__ = ["EpisodeError"]


class EpisodeError(RuntimeError):
    """An episode cannot go on (a non-finite field, a planner that breaks its protocol).

    The command line reports it in one line with exit status 1: the input was valid, the run
    failed.
    """
