"""The ``fieldseek`` command: one module per group of commands.

``main`` holds the group and ``run``, ``compare``, ``simulate``, ``scenarios``; ``sweep``
holds ``sweep`` and ``report``; ``common`` what they share (exit statuses, output folders,
``--plugin``, and the overrides every flag becomes).
"""

from fieldseek.cli.commands import (
    EXIT_BAD_INPUT,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    cli,
    entry_point,
    main,
)

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILURE", "EXIT_INTERRUPTED", "cli", "entry_point", "main"]
