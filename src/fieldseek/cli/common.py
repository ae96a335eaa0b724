"""What every ``fieldseek`` command shares: exit statuses, output folders, plugins, notes.

Bad input (an argument, option, key or value; an output folder that cannot be written) is one
line and exit status :data:`EXIT_BAD_INPUT`; a failure while working (an episode that raised,
a lost worker) is one line and :data:`EXIT_FAILURE` (:class:`RunFailure`).

Output folders never mix two runs: a default folder is named after what makes a run differ
(:func:`default_output`, :func:`overrides_tag`), a non-empty folder is refused unless
``--force`` (:func:`force_option`), and a command writes into :func:`staged_output`, which
replaces the folder's files by the new ones only when the command succeeded.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from fieldseek.errors import ScenarioError

if TYPE_CHECKING:  # the scenario package loads every method (~2 s): with the first command
    from fieldseek.scenario import Scenario

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILURE",
    "RunFailure",
    "default_output",
    "force_option",
    "overrides_tag",
    "refuse_used_folder",
    "staged_output",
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
        file name (:func:`fieldseek.experiment.io.safe_file_name`); an empty value is left
        out (e.g. an :func:`overrides_tag` of no overrides).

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
        name = "-".join(safe_file_name(value, key) for value, key in parts if value)
    except ValueError as err:
        raise ScenarioError(str(err)) from None
    return Path("runs") / name


#: Characters of the hex digest in a default folder's overrides tag (``set3f2a1b``).
TAG_DIGITS = 6
#: A file naming the command that wrote an output folder (``--force`` replaces only those).
OUTPUT_MARKER = ".fieldseek-output.json"
#: Files that mark a folder written by a fieldseek command (before the marker existed too).
KNOWN_OUTPUTS = (OUTPUT_MARKER, "summary.json", "result.nc", "comparison.json", "field.nc",
                 "sweep.json", "reconstruction.nc")
#: Every entry a fieldseek command writes in its folder: ``--force`` replaces a folder that
#: holds nothing else (a file of the user's beside them refuses it, so it is never removed).
COMMAND_ENTRIES = frozenset({*KNOWN_OUTPUTS, "figures", "runs", "table.csv", "table.md",
                             ".sweep.lock"})
#: Prefix of the folder inside an output folder a command writes into before it succeeds.
STAGE_PREFIX = ".fieldseek-new-"
#: Prefix of the folder the files of an earlier run are moved to while they are replaced.
OLD_PREFIX = ".fieldseek-old-"


def overrides_tag(overrides: tuple[str, ...], flags: Mapping[str, Any] | None = None,
                  named: tuple[str, ...] = ()) -> str:
    """``""``, or ``set`` and a short stable hash of the overrides a folder's name does not show.

    Parameters
    ----------
    overrides : tuple of str
        The ``--set KEY=VALUE`` arguments.
    flags : mapping, optional
        Dotted key → value of flags that set scenario keys (None: not given).
    named : tuple of str, optional
        Dotted keys the folder name shows already (``planner.strategy``, ...): left out.

    Returns
    -------
    str
        E.g. ``"set3f2a1b"``: the first :data:`TAG_DIGITS` hex digits of the SHA-256 of the
        keys and values in effect (a later ``--set`` of a key wins, as in the scenario), so the
        same overrides in any order give the same tag; ``""`` when there are none.
    """
    pairs = dict(parse_override(text) for text in overrides)
    pairs.update({k: v for k, v in (flags or {}).items() if v is not None})
    pairs = {k: v for k, v in pairs.items() if k not in named}
    if not pairs:
        return ""
    text = json.dumps(pairs, sort_keys=True, separators=(",", ":"), default=str)
    return "set" + hashlib.sha256(text.encode()).hexdigest()[:TAG_DIGITS]


def force_option(fn: F) -> F:
    """The ``--force`` flag (replace a folder that holds an earlier run), as a decorator."""
    return click.option(
        "--force", is_flag=True,
        help="Replace the files of an earlier run in the output folder (refused without "
             "it); the old files go only once the new run has succeeded.")(fn)


def _leftover(entry: Path) -> bool:
    """A staging or old folder a killed command left behind."""
    return entry.name.startswith((STAGE_PREFIX, OLD_PREFIX))


def refuse_used_folder(out: Path, force: bool, option: str = "--out") -> None:
    """Refuse an output folder that holds files, unless ``force`` and fieldseek wrote them.

    Parameters
    ----------
    out : Path
        The output folder (need not exist).
    force : bool
        The ``--force`` flag.
    option : str, optional
        The option named in the error.

    Raises
    ------
    click.ClickException
        One line naming the folder and ``--force`` (exit status 2): without ``force`` when
        the folder holds anything; with it when the folder holds no fieldseek output, or an
        entry no fieldseek command writes (:data:`COMMAND_ENTRIES`): ``--force`` replaces
        only a folder of fieldseek output, never a file of the user's.
    """
    try:
        is_dir = out.is_dir()
    except OSError as err:  # a name too long, a component not searchable: one line, exit 2
        raise click.BadParameter(f"{out}: {err.strerror or err}", param_hint=option) from None
    if not is_dir:
        return
    prepare_output(out, option)  # a link inside it, a folder not writable: named first
    entries = [e for e in out.iterdir() if not _leftover(e)]
    if not entries:
        return
    if not force:
        raise click.ClickException(f"{option} {out}: the folder holds an earlier run's files "
                                   "(give --force to replace them, or another folder)")
    if not any((out / name).exists() for name in KNOWN_OUTPUTS):
        raise click.ClickException(f"{option} {out}: the folder is not empty and holds no "
                                   "fieldseek output; --force replaces only those, so give "
                                   "an empty or new folder")
    foreign = sorted(e.name for e in entries if e.name not in COMMAND_ENTRIES)
    if foreign:
        raise click.ClickException(f"{option} {out}: the folder also holds {foreign[0]!r}, "
                                   "which no fieldseek command writes; --force replaces only "
                                   "a folder of fieldseek output, so move it or give another "
                                   "folder")


def _move_entries(source: Path, target: Path, keep: tuple[Path, ...] = ()) -> None:
    """Move every entry of ``source`` (but ``keep``) into ``target`` (same file system)."""
    for entry in list(source.iterdir()):
        if entry not in keep:
            os.replace(entry, target / entry.name)


@contextlib.contextmanager
def staged_output(out: Path, force: bool, command: str, option: str = "--out") -> Iterator[Path]:
    """A folder to write a command's files into; they replace ``out``'s when the block succeeds.

    The shared route of every command that writes an output folder (``run``, ``compare``,
    ``simulate``; the coming ``reconstruct``): the folder is checked (:func:`prepare_output`,
    :func:`refuse_used_folder`) before the block, the block writes into a staging folder
    inside ``out``, and on success the files of an earlier run (only with ``force``) are moved
    aside and removed and the new ones take their place, so ``out`` never holds files of two
    runs. When the block raises, the staging folder is removed and ``out`` is as it was.

    Parameters
    ----------
    out : Path
        The output folder.
    force : bool
        The ``--force`` flag.
    command : str
        The command's name, recorded in the folder's :data:`OUTPUT_MARKER`.
    option : str, optional
        The option named in errors.

    Yields
    ------
    Path
        The staging folder (write there; name files by their final path in ``out``).

    Raises
    ------
    click.ClickException
        When the folder is refused (exit status 2), before the block runs.
    """
    from fieldseek._version import __version__

    refuse_used_folder(out, force, option)
    existed = out.exists()
    prepare_output(out, option)
    for entry in out.iterdir():
        if _leftover(entry):
            shutil.rmtree(entry, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
    try:
        yield stage
        (stage / OUTPUT_MARKER).write_text(json.dumps(
            {"command": command, "fieldseek_version": __version__}) + "\n", encoding="utf-8")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        if not existed:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    old = Path(tempfile.mkdtemp(prefix=OLD_PREFIX, dir=out))
    _move_entries(out, old, keep=(stage, old))
    _move_entries(stage, out)
    stage.rmdir()
    shutil.rmtree(old, ignore_errors=True)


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
    from fieldseek.scenario import load_scenario

    return load_scenario(name, pairs)
