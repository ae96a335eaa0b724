"""Scenario files: the built-ins by name, TOML files by path, and the ``base`` chain.

Built-in scenarios live in ``fieldseek/scenarios/*.toml`` and are loaded by name. A file may
build on another with a top-level ``base = "paper"``: its tables merge key by key over the
base's (:func:`load_scenario`).
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from fieldseek.errors import ScenarioError
from fieldseek.scenario.schema import Scenario, apply_overrides, scenario_from_dict

__all__ = ["MAX_BASE_DEPTH", "MAX_FILE_BYTES", "builtin_scenarios", "load_scenario",
           "scenario_summary", "scenario_template"]


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    folder = resources.files("fieldseek") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


#: Largest scenario file read, bytes (a scenario is a few kB of TOML).
MAX_FILE_BYTES = 10_000_000


def _read_text(path: Path) -> str:
    """The UTF-8 text of a scenario file; ScenarioError naming it when it cannot be read."""
    from fieldseek.experiment.io import FileSizeError, read_small_text

    try:
        return read_small_text(path, MAX_FILE_BYTES)
    except OSError as err:
        raise ScenarioError(f"scenario {str(path)!r}: unreadable ({err.strerror or err})") from None
    except FileSizeError as err:
        raise ScenarioError(f"scenario {err}; not a scenario file") from None
    except UnicodeDecodeError as err:
        raise ScenarioError(f"scenario {str(path)!r}: not a UTF-8 text file (byte "
                            f"{err.start}: {err.reason})") from None


#: Longest chain of ``base`` scenarios a file may build on (a longer one is taken as a cycle).
MAX_BASE_DEPTH = 8


def _merge_trees(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: tables merge key by key, anything else is replaced."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge_trees(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _read_tree(name_or_path: str | Path, depth: int = 0) -> tuple[dict[str, Any], Path | None]:
    """The key tree of a built-in name or a TOML file, with its ``base`` chain merged in."""
    text_name = str(name_or_path)
    if text_name in builtin_scenarios():
        resource = resources.files("fieldseek") / "scenarios" / f"{text_name}.toml"
        source, folder, label = resource.read_text(encoding="utf-8"), None, text_name
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                f"scenario {text_name!r}: no such file, and not a built-in scenario "
                f"(built-in: {', '.join(builtin_scenarios())})")
        source, folder, label = _read_text(path), path.resolve().parent, str(path)
    try:
        tree = tomllib.loads(source)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"scenario {label}: invalid TOML: {err}") from None
    if "base" not in tree:
        return tree, folder
    base = tree.pop("base")
    if not isinstance(base, str) or not base:
        raise ScenarioError(f"base = {base!r} in {label}: must be a built-in scenario name or "
                            "the path of a .toml file")
    if depth >= MAX_BASE_DEPTH:
        raise ScenarioError(f"base = {base!r} in {label}: more than {MAX_BASE_DEPTH} scenarios "
                            "build on each other (a cycle?)")
    ref: str | Path = base
    if base not in builtin_scenarios() and folder is not None and not Path(base).is_absolute():
        ref = folder / base
    parent, parent_folder = _read_tree(ref, depth + 1)
    initial = parent.get("field", {}).get("initial")
    if (isinstance(initial, str) and initial != "sources" and parent_folder is not None
            and not Path(initial).is_absolute()):
        parent["field"]["initial"] = str(parent_folder / initial)  # relative to its own file
    merged = _merge_trees(parent, tree)
    if "name" not in tree and folder is not None:
        merged["name"] = Path(name_or_path).stem  # not the base's name: outputs would clash
    return merged, folder


def load_scenario(name_or_path: str | Path,
                  overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path.

    A file may build on another scenario with a top-level ``base = "paper"`` (a built-in name,
    or a path relative to the file): its tables are merged key by key over the base's, any
    other value (a list such as ``[[field.sources]]``) replaces the base's; without a ``name``
    it is named after the file.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name (see :func:`builtin_scenarios`) or a path to a ``.toml`` file.
    overrides : mapping, optional
        Dotted keys to replace before the tree is checked (``{"run.seed": 3}``), as
        :meth:`Scenario.with_overrides` does, so the file is read and checked once.

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ScenarioError
        When the file is missing or unreadable, or a key or value is invalid.
    """
    tree, folder = _read_tree(name_or_path)
    if overrides:
        tree = apply_overrides(tree, overrides)
    return scenario_from_dict(tree, base_dir=folder)


def scenario_template(name: str) -> str:
    """The TOML text of a built-in scenario, to start a file from.

    Parameters
    ----------
    name : str
        A built-in name.

    Returns
    -------
    str
        The file, comments included.

    Raises
    ------
    ScenarioError
        For a name that is not built in.
    """
    if name not in builtin_scenarios():
        raise ScenarioError(f"scenario {name!r}: not a built-in scenario (built-in: "
                            f"{', '.join(builtin_scenarios())})")
    resource = resources.files("fieldseek") / "scenarios" / f"{name}.toml"
    return resource.read_text(encoding="utf-8")


def scenario_summary(name: str) -> str:
    """The first sentence of a built-in scenario's leading comment (what it is), or ``""``.

    The comment may run over several lines; the sentence ends at a full stop followed by a
    capital letter or at the comment's end (``v . grad z`` does not end it).

    Parameters
    ----------
    name : str
        A built-in scenario's name.

    Returns
    -------
    str
        The sentence, on one line.
    """
    words: list[str] = []
    for line in scenario_template(name).splitlines():
        if not line.startswith("#"):
            if words:
                break
            continue
        words.append(line.lstrip("#").strip())
    text = " ".join(w for w in words if w)
    end = re.search(r"\.\s+(?=[A-Z])", text)
    return text[: end.start() + 1] if end else text
