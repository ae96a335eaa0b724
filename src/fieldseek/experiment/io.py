"""Atomic file writing: a result is either absent or whole, never half-written."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def _default_file_mode() -> int:
    """Permissions an ordinary new file gets under the current umask (mkstemp uses 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    Parameters
    ----------
    target : str or Path
        The final file path. Its folder is created when missing.

    Yields
    ------
    Path
        A temporary path in the same folder (so the rename is atomic). On an exception the
        temporary file is removed and ``target`` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}",
                               dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _default_file_mode())
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_atomic(target: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp_path)`` and move the result onto ``target`` atomically."""
    with atomic_path(target) as tmp:
        write(tmp)
    return Path(target)


def json_ready(data: Any) -> Any:
    """``data`` with NaN and infinities as None, numpy scalars and arrays as plain values.

    Parameters
    ----------
    data : object
        Dicts, lists, tuples, strings, numbers, booleans, None, numpy scalars and arrays.

    Returns
    -------
    object
        The same structure in plain JSON types (tuples become lists); every non-finite float
        becomes None (JSON has no NaN: ``null`` is what a reader can parse).
    """
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: json_ready(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [json_ready(v) for v in data]
    if hasattr(data, "tolist") and not isinstance(data, str | bytes):  # numpy scalar or array
        return json_ready(data.tolist())
    return data


def dumps_json(data: Any) -> str:
    """Indented JSON text of ``data`` after :func:`json_ready` (never a bare ``NaN``)."""
    return json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n"


def write_json(target: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically; NaN and infinities are written as null."""
    text = dumps_json(data)
    return write_atomic(target, lambda p: p.write_text(text, encoding="utf-8"))


class OutputFolderError(OSError):
    """An output folder cannot be created or written; the message says which and why."""


def check_writable_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) and check that files can be written in it.

    A probe file is created and removed. When the check fails, the folders this call created
    are removed again, so nothing is left behind.

    Parameters
    ----------
    folder : str or Path
        The output folder.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    OutputFolderError
        When the folder cannot be created, is not a folder, or is not writable.
    """
    folder = Path(folder)
    created: list[Path] = []
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        for path in reversed(missing):
            path.mkdir()
            created.append(path)
        if not folder.is_dir():
            raise NotADirectoryError(20, "Not a directory")
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        for path in reversed(created):
            with contextlib.suppress(OSError):
                path.rmdir()
        reason = err.strerror or str(err) or type(err).__name__
        raise OutputFolderError(f"{folder}: cannot write there ({reason})") from None
    return folder


#: Characters kept in a file name made from a name in a file (others become "-").
_UNSAFE = re.compile(r"[^A-Za-z0-9._+=-]+")


def safe_file_name(name: str, key: str = "name") -> str:
    """A file name made from a name given in a file, for a default output path.

    Parameters
    ----------
    name : str
        E.g. a scenario's or a sweep's ``name``.
    key : str, optional
        The key it came from, named in the error.

    Returns
    -------
    str
        One path component: separators and other unsafe characters become ``-``, leading
        dots are removed.

    Raises
    ------
    ValueError
        When ``name`` is an absolute path, climbs out of the current folder with ``..``, or
        leaves nothing usable.
    """
    parts = [p for p in re.split(r"[\\/]+", name)]
    if name.startswith(("/", "\\", "~")) or re.match(r"^[A-Za-z]:", name):
        raise ValueError(f"{key} = {name!r}: an absolute path cannot name an output folder "
                         "(give a plain name, or --out)")
    depth = 0
    for part in parts:
        if part == "..":
            depth -= 1
            if depth < 0:
                raise ValueError(f"{key} = {name!r}: climbs out of the current folder "
                                 "(give a plain name, or --out)")
        elif part not in ("", "."):
            depth += 1
    safe = _UNSAFE.sub("-", name).lstrip(".-").rstrip("-")
    if not safe or safe.strip(".") == "":
        raise ValueError(f"{key} = {name!r}: not usable as a folder name (give --out)")
    return safe[:200]
