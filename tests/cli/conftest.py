"""Shared helpers of the CLI tests: a scenario file whose episodes take a few milliseconds."""

from __future__ import annotations

import textwrap

_TINY = textwrap.dedent("""
    name = "{name}"
    [domain]
    size = [30, 30]
    [[field.sources]]
    position = [12.0, 20.0]
    [robots]
    start = [6.0, 6.0]
    [run]
    steps = 5
""")


def tiny_scenario(name: str = "tiny") -> str:
    """The text of a 30² scenario file of 5 steps named ``name``."""
    return _TINY.format(name=name)


def lines(text: str) -> list[str]:
    """The non-blank lines of a command's output."""
    return [line for line in text.splitlines() if line.strip()]
