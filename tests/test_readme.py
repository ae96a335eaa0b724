"""The README's blocks that quote files equal the files, and its commands parse."""

import re
import shlex
from pathlib import Path

import click
import pytest

from fieldseek.cli.commands import cli
from fieldseek.readme import quoted_files, regenerate, with_quoted_files

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: A fenced bash block's body.
BASH_BLOCK = re.compile(r"^```bash\n(.*?)^```", re.DOTALL | re.MULTILINE)


def test_every_quoted_block_equals_its_file():
    text = README.read_text(encoding="utf-8")
    assert "examples/team-size.toml" in quoted_files(text)
    assert with_quoted_files(text, ROOT) == text, "run: python -m fieldseek.readme README.md"
    assert regenerate(README) == text, "run: python -m fieldseek.readme README.md"


def test_a_quoted_block_is_rewritten_from_its_file(tmp_path):
    (tmp_path / "a.toml").write_text('x = 1\n"estimation.method" = "paper"\n')
    doc = "intro\n<!-- file: a.toml -->\n```toml\nx = 1\n```\n\nafter\n```toml\nkept\n```\n"
    new = with_quoted_files(doc, tmp_path)
    assert new == ("intro\n<!-- file: a.toml -->\n```toml\nx = 1\n\"estimation.method\" = "
                   "\"paper\"\n```\n\nafter\n```toml\nkept\n```\n")
    assert with_quoted_files(new, tmp_path) == new


@pytest.mark.parametrize(("doc", "named"), [
    ("<!-- file: missing.toml -->\n```toml\nx\n```\n", "missing.toml"),
    ("<!-- file: a.toml -->\nno block\n", "not followed by a fenced block")])
def test_a_bad_marker_is_named(doc, named, tmp_path):
    (tmp_path / "a.toml").write_text("x = 1\n")
    with pytest.raises(ValueError, match=re.escape(named)):
        with_quoted_files(doc, tmp_path)


def readme_commands() -> list[list[str]]:
    """Every ``fieldseek ...`` line of the README's bash blocks, as argument lists."""
    found = []
    for block in BASH_BLOCK.findall(README.read_text(encoding="utf-8")):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            if words[:1] == ["fieldseek"]:
                found.append(words[1:])
    return found


def test_the_readme_shows_commands():
    assert {words[0] for words in readme_commands()} >= {"run", "compare", "simulate", "sweep",
                                                         "report"}


@pytest.mark.parametrize("args", readme_commands(), ids=" ".join)
def test_every_readme_command_parses(args):
    """Parsed as the command line would (option names, types and ranges), without running."""
    command = cli.get_command(click.Context(cli), args[0])
    assert command is not None, args[0]
    with command.make_context(args[0], list(args[1:])):
        pass
    with pytest.raises(click.exceptions.Exit):  # and its --help prints
        command.make_context(args[0], ["--help"])
