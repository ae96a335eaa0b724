"""The README's generated parts: the scenario key table and the blocks that quote files.

A fenced block preceded by a line ``<!-- file: PATH -->`` (PATH relative to the README's
folder) quotes that file whole; :func:`with_quoted_files` rewrites each such block from its
file, and ``python -m fieldseek.readme README.md`` regenerates the quoted files and the key
table (:func:`fieldseek.scenario.keys.with_table`) in place. A test checks that the README is
what this gives, so a snippet cannot drift from its file.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["QUOTE_MARKER", "quoted_files", "regenerate", "with_quoted_files"]

#: The comment line that marks the fenced block after it as a copy of a file.
QUOTE_MARKER = re.compile(r"^<!-- file: (?P<path>[^ ]+) -->\n", re.MULTILINE)
#: A fenced block right after the marker: its opening fence (with its language), then its body.
_FENCE = re.compile(r"(?P<open>```[^\n]*\n)(?P<body>.*?)(?P<close>^```[ \t]*$)",
                    re.DOTALL | re.MULTILINE)


def quoted_files(text: str) -> list[str]:
    """The paths the marked blocks of ``text`` quote, in order.

    Parameters
    ----------
    text : str
        A Markdown document.

    Returns
    -------
    list of str
        Each marker's path, as written.
    """
    return [m.group("path") for m in QUOTE_MARKER.finditer(text)]


def with_quoted_files(text: str, root: Path) -> str:
    """``text`` with every marked block replaced by the file it quotes.

    Parameters
    ----------
    text : str
        A Markdown document.
    root : Path
        The folder the markers' paths are relative to (the document's).

    Returns
    -------
    str
        The document, each marked block's body the file's text (ending in a newline).

    Raises
    ------
    ValueError
        When a marker is not followed by a fenced block, or its file cannot be read (naming
        the marker's path).
    """
    parts: list[str] = []
    at = 0
    for marker in QUOTE_MARKER.finditer(text):
        path = marker.group("path")
        fence = _FENCE.match(text, marker.end())
        if fence is None:
            raise ValueError(f"<!-- file: {path} -->: not followed by a fenced block")
        try:
            body = (root / path).read_text(encoding="utf-8")
        except OSError as err:
            raise ValueError(f"<!-- file: {path} -->: cannot read it ({err.strerror})") from None
        if not body.endswith("\n"):
            body += "\n"
        parts += [text[at:fence.start("body")], body]
        at = fence.start("close")
    return "".join(parts) + text[at:]


def regenerate(readme: Path) -> str:
    """The README at ``readme`` with its quoted files and key table regenerated.

    Parameters
    ----------
    readme : Path
        The README file.

    Returns
    -------
    str
        Its regenerated text (not written).
    """
    from fieldseek.scenario.keys import with_table

    text = readme.read_text(encoding="utf-8")
    return with_table(with_quoted_files(text, readme.resolve().parent))


if __name__ == "__main__":  # python -m fieldseek.readme README.md
    import sys

    target = Path(sys.argv[1])
    target.write_text(regenerate(target), encoding="utf-8")
