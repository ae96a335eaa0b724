"""Dependencies run one way: field/ knows no scenario; figures and commands sit above
experiment/ (DESIGN.md's data flow, issue 12 item 20)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "src" / "fieldseek"

#: A layer may import nothing from the modules named here (module prefixes).
FORBIDDEN = {
    "field": ("fieldseek.scenario", "fieldseek.truth", "fieldseek.experiment",
              "fieldseek.plotting", "fieldseek.cli", "fieldseek.planning", "fieldseek.robots",
              "fieldseek.estimation"),
    "experiment": ("fieldseek.plotting", "fieldseek.cli", "fieldseek.cli_common",
                   "fieldseek.cli_sweep", "fieldseek.envs"),
    "estimation": ("fieldseek.experiment", "fieldseek.plotting", "fieldseek.cli"),
    "planning": ("fieldseek.experiment", "fieldseek.plotting", "fieldseek.cli"),
    "robots": ("fieldseek.experiment", "fieldseek.plotting", "fieldseek.cli",
               "fieldseek.planning"),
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
    bad = {f"{path.name}: {name}" for path in (PACKAGE / layer).glob("*.py")
           for name in imported(path) if name.startswith(FORBIDDEN[layer])}
    assert not bad, sorted(bad)
