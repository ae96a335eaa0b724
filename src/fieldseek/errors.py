"""The errors of fieldseek: bad input (:class:`ScenarioError`) and a run that cannot go on."""

from __future__ import annotations

__all__ = ["DataFileError", "EpisodeError", "ScenarioError"]


class ScenarioError(ValueError):
    """A scenario key or value is invalid; the message names it.

    The command line reports it in one line with exit status 2.
    """


class EpisodeError(RuntimeError):
    """An episode cannot go on (a non-finite field, a planner that breaks its protocol).

    The command line reports it in one line with exit status 1: the input was valid, the run
    failed.
    """


class DataFileError(ScenarioError):
    """A data file (a result, a readings table) cannot be used; the message says why.

    It names the file and the column, row, variable or value at fault. Bad input like a bad
    key: one line, exit status 2.
    """
