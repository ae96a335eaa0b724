"""``python -m fieldseek``: the command line."""

from fieldseek.cli import entry_point

entry_point()
