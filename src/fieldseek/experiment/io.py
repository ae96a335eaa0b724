"""Atomic file writing: a result is either absent or whole, never half-written."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import stat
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


#: Largest text file read whole (a sweep manifest, a run record, a scenario or sweep file):
#: far above any real one (a manifest of the largest sweep is a few MiB).
MAX_TEXT_BYTES = 64 * 2**20


class FileSizeError(ValueError):
    """A named file is not a regular file, or larger than a reader accepts."""


def read_small_text(path: str | Path, limit: int = MAX_TEXT_BYTES) -> str:
    """The text of a regular file of at most ``limit`` bytes (UTF-8).

    A FIFO, a device (``/dev/zero``), a folder or a larger file is refused before its
    content is read: the file is opened without blocking and checked with ``fstat``, and at
    most ``limit + 1`` bytes are read (a file that grows meanwhile is refused too).

    Parameters
    ----------
    path : str or Path
        The file.
    limit : int, optional
        Largest size accepted, bytes.

    Returns
    -------
    str
        Its text.

    Raises
    ------
    FileNotFoundError, PermissionError, OSError
        When it cannot be opened.
    FileSizeError
        When it is not a regular file or is larger than ``limit``.
    UnicodeDecodeError
        When it is not UTF-8 text.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO opens without waiting
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise FileSizeError(f"{path}: not a regular file")
        if info.st_size > limit:
            raise FileSizeError(f"{path}: {info.st_size:,} bytes, more than the "
                                f"{limit:,} read")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise FileSizeError(f"{path}: more than the {limit:,} bytes read")
    return data.decode("utf-8")


class OutputFolderError(OSError):
    """An output folder cannot be created or written; the message says which and why."""


def _links_out(folder: Path) -> Path | None:
    """The first symbolic link under ``folder`` that points to a folder or nowhere, or None.

    Links are not followed; a link to a file is harmless (an atomic write replaces the link,
    it never writes through it), a link to a folder would receive what is written below it.
    """
    pending = [folder]
    while pending:
        with os.scandir(pending.pop()) as entries:
            for entry in entries:
                if entry.is_symlink():
                    if not entry.is_file():  # follows the link: a folder, or dangling
                        return Path(entry.path)
                elif entry.is_dir(follow_symlinks=False):
                    pending.append(Path(entry.path))
    return None


def check_writable_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) and check that files can be written in it.

    A probe file is created and removed. When the check fails, the folders this call created
    are removed again, so nothing is left behind. ``folder`` itself may be a link (it is the
    name the user gave); a link to a folder *inside* it is refused, so that nothing written
    under ``folder`` can land outside it.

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
        When the folder is named by an empty string, cannot be created, is not a folder, is
        not writable, or holds a link to a folder.
    """
    if str(folder) == "":
        raise OutputFolderError("'': an empty output folder name (give a folder, e.g. '.')")
    folder = Path(folder)
    created: list[Path] = []
    try:
        missing = [p for p in (folder, *folder.parents) if not p.exists()]  # may be too long
        for path in reversed(missing):
            path.mkdir()
            created.append(path)
        if not folder.is_dir():
            raise NotADirectoryError(20, "Not a directory")
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
        link = _links_out(folder)
    except OSError as err:
        for path in reversed(created):
            with contextlib.suppress(OSError):
                path.rmdir()
        reason = err.strerror or str(err) or type(err).__name__
        raise OutputFolderError(f"{folder}: cannot write there ({reason})") from None
    if link is not None:
        raise OutputFolderError(f"{link}: a link to {os.readlink(link)!r} inside the output "
                                "folder; nothing is written through it (remove the link)")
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
