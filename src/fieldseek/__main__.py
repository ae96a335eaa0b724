"""``python -m fieldseek``: the command line."""

import sys

try:
    from fieldseek.cli.commands import entry_point
except KeyboardInterrupt:  # Ctrl-C while the libraries load: one line, as later
    sys.stderr.write("fieldseek: interrupted\n")
    sys.exit(130)

entry_point()
