"""Dependencies run one way: field/ knows no scenario; figures and commands sit above
experiment/ (DESIGN.md's data flow, issue 12 item 20)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "src" / "fieldseek"

#: A layer may import nothing from the modules named here (module prefixes).
_ABOVE_METHODS = ("fieldseek.experiment", "fieldseek.studies", "fieldseek.plotting",
                  "fieldseek.cli", "fieldseek.agent", "fieldseek.envs")
FORBIDDEN = {
    "field": ("fieldseek.scenario", "fieldseek.truth", "fieldseek.planning", "fieldseek.robots",
              "fieldseek.estimation", *_ABOVE_METHODS),
    "robots": ("fieldseek.planning", *_ABOVE_METHODS),
    "estimation": _ABOVE_METHODS,
    "planning": _ABOVE_METHODS,
    "experiment": ("fieldseek.studies", "fieldseek.plotting", "fieldseek.cli", "fieldseek.envs",
                   "fieldseek.agent"),
    "agent": ("fieldseek.studies", "fieldseek.plotting", "fieldseek.cli", "fieldseek.envs"),
    "studies": ("fieldseek.plotting", "fieldseek.cli", "fieldseek.envs"),
}


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    bad = {f"{path.relative_to(PACKAGE)}: {name}" for path in (PACKAGE / layer).rglob("*.py")
           for name in imported(path) if name.startswith(FORBIDDEN[layer])}
    assert not bad, sorted(bad)
