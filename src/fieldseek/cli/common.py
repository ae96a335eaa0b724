"""What every ``fieldseek`` command shares: exit statuses, output folders, plugins, notes.

Bad input (an argument, option, key or value; an output folder that cannot be written) is one
line and exit status :data:`EXIT_BAD_INPUT`; a failure while working (an episode that raised,
a lost worker) is one line and :data:`EXIT_FAILURE` (:class:`RunFailure`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import click

from fieldseek.scenario import Scenario, ScenarioError, load_scenario

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILURE",
    "RunFailure",
    "default_output",
    "load_cli_plugins",
    "note",
    "one_line",
    "override_option",
    "plugin_option",
    "OUT_FOLDER",
    "prepare_output",
    "cli_scenario",
]

#: Exit status for bad input (as argparse and click use).
EXIT_BAD_INPUT = 2
#: Exit status for a failure while working.
EXIT_FAILURE = 1

F = TypeVar("F", bound=Callable[..., Any])


class RunFailure(click.ClickException):
    """The work failed (not the input): one line, exit status 1."""

    exit_code = EXIT_FAILURE


def one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line (whitespace runs collapsed), cut to ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def failure(what: str, err: BaseException) -> RunFailure:
    """A :class:`RunFailure` saying ``what`` failed and why, on one line."""
    reason = one_line(str(err))
    return RunFailure(f"{what} failed: {type(err).__name__}" + (f": {reason}" if reason else ""))


def note(text: str) -> None:
    """Print a one-line note on stderr."""
    click.echo(one_line(text, 1000), err=True)


def default_output(out: Path | None, *parts: tuple[str, str]) -> Path:
    """``out``, or ``runs/<part>-<part>...`` made of names given in files.

    Parameters
    ----------
    out : Path or None
        The ``--out`` option.
    *parts : tuple of (str, str)
        ``(value, key)`` pairs, e.g. ``(scenario.name, "name")``; each value becomes a safe
        file name (:func:`fieldseek.experiment.io.safe_file_name`).

    Returns
    -------
    Path
        The output folder.

    Raises
    ------
    ScenarioError
        When a name is an absolute path or climbs out of the current folder (naming its key).
    """
    from fieldseek.experiment.io import safe_file_name

    if out is not None:
        return out
    try:
        name = "-".join(safe_file_name(value, key) for value, key in parts)
    except ValueError as err:
        raise ScenarioError(str(err)) from None
    return Path("runs") / name


class OutFolder(click.Path):
    """``--out``'s type: a folder path, never the empty string (which would mean ``.``)."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        """The path, after refusing ``''`` (``--out .`` names the working folder).

        Parameters
        ----------
        value : object
            The option's text (or a path already).
        param : click.Parameter or None
            The option.
        ctx : click.Context or None
            The command's context.

        Returns
        -------
        Path
            The folder's path.
        """
        if isinstance(value, str) and not value.strip():
            self.fail(f"{value!r}: an empty folder name (give a folder, e.g. '.')", param, ctx)
        return super().convert(value, param, ctx)


#: The type of every ``--out`` option.
OUT_FOLDER = OutFolder(file_okay=False, path_type=Path)


def prepare_output(out: Path, option: str = "--out") -> Path:
    """Create the output folder and check it can be written, before any work starts.

    Parameters
    ----------
    out : Path
        The output folder.
    option : str, optional
        The option named in the error.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    click.BadParameter
        When the folder cannot be created or written (one line naming ``option``).
    """
    from fieldseek.experiment.io import OutputFolderError, check_writable_folder

    try:
        return check_writable_folder(out)
    except OutputFolderError as err:
        raise click.BadParameter(str(err), param_hint=option) from None


def plugin_option(fn: F) -> F:
    """The ``--plugin MODULE`` option (repeatable), as a decorator."""
    return click.option(
        "--plugin", "plugins", multiple=True, metavar="MODULE",
        help="Import MODULE first (repeatable); it registers strategies with "
             "fieldseek.register_strategy. Worker processes import it too.")(fn)


def load_cli_plugins(plugins: tuple[str, ...]) -> tuple[str, ...]:
    """Import the ``--plugin`` modules in the driver; return their names for the workers.

    The working folder is searched too (after the rest of ``sys.path``), as ``python -m``
    does, so that ``--plugin my_planners`` finds ``./my_planners.py`` from the console script;
    worker processes inherit ``sys.path``.

    Parameters
    ----------
    plugins : tuple of str
        Module names.

    Returns
    -------
    tuple of str
        The same names.

    Raises
    ------
    click.BadParameter
        When a module cannot be imported (one line naming ``--plugin`` and the module).
    """
    from fieldseek.plugins import PluginError, load_plugins

    if not plugins:
        return ()
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    try:
        load_plugins(plugins)
    except PluginError as err:
        raise click.BadParameter(str(err).removeprefix("--plugin "),
                                 param_hint="--plugin") from None
    return tuple(plugins)


def override_option(fn: F) -> F:
    """The ``--set KEY=VALUE`` option (repeatable), as a decorator."""
    return click.option(
        "--set", "overrides", multiple=True, metavar="KEY=VALUE",
        help="Override a scenario key (repeatable), e.g. --set run.steps=100 --set "
             "'estimation.identify=[\"diffusion\"]'; VALUE is read as TOML, else as a "
             "string.")(fn)


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as ``(key, value)``, the value read as a TOML value.

    Parameters
    ----------
    text : str
        One ``--set`` argument, e.g. ``"robots.count=6"`` or ``'estimation.method="enkf"'``.

    Returns
    -------
    tuple of (str, object)
        The dotted key and its value: a TOML number, boolean, array, inline table or quoted
        string, and otherwise the bare text as a string (``--set planner.strategy=random``).

    Raises
    ------
    click.BadParameter
        When there is no ``=`` or the key is empty (naming ``--set`` and the argument).
    """
    import tomllib

    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise click.BadParameter(f"expected KEY=VALUE with a dotted key, got {text!r}",
                                 param_hint="--set")
    raw = raw.strip()
    if "\n" in raw or "\r" in raw:
        raise click.BadParameter(f"{key}: a value is one line (got {raw!r})", param_hint="--set")
    try:
        document = tomllib.loads(f"value = {raw}")
    except tomllib.TOMLDecodeError:
        return key, raw
    if set(document) != {"value"}:  # e.g. a comment-free second key after a ';'-less value
        raise click.BadParameter(f"{key}: one value per --set (got {raw!r})", param_hint="--set")
    return key, document["value"]


def cli_scenario(name: str, overrides: tuple[str, ...],
                 flags: Mapping[str, Any] | None = None) -> Scenario:
    """The scenario ``name`` with the ``--set`` overrides and the flags, read and checked once.

    Every flag that sets a scenario key (``--strategy`` → ``planner.strategy``, ``--method``
    → ``estimation.method``, ``--seed`` → ``run.seed``, ``--steps`` → ``run.steps``) is an
    override like ``--set``, so one value is checked in one place whichever route it took.

    Parameters
    ----------
    name : str
        A built-in name or a scenario file's path.
    overrides : tuple of str
        The ``--set`` arguments, applied in order (a later one wins).
    flags : mapping, optional
        Dotted key → value of the flags given (None: the flag was not given); applied after
        ``--set``, so a flag wins over ``--set`` of the same key.

    Returns
    -------
    Scenario
        The validated scenario, its planner and mapper built.

    Raises
    ------
    click.BadParameter
        A malformed ``--set`` argument.
    ScenarioError
        A key the scenario does not have or a value it refuses (naming the key).
    """
    pairs = dict(parse_override(text) for text in overrides)
    pairs.update({key: value for key, value in (flags or {}).items() if value is not None})
    return load_scenario(name, pairs)
