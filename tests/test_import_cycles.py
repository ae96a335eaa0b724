"""No method package imports itself in a circle (issue 20 item 5).

The import graph of ``src/fieldseek`` is read with :mod:`ast`: every ``import`` and
``from ... import`` anywhere in a module counts — at module level, inside a function, under
``if TYPE_CHECKING:`` — since a cycle hidden in a function or a type-checking block is still
a cycle of the design. ``from pkg import name`` is an edge to the submodule ``pkg.name`` when
there is one, else to ``pkg``; relative imports are resolved. A package's ``__init__`` is the
node named after the package. Importing a submodule also runs its parents' ``__init__``; that
implicit import is not an edge (every submodule would otherwise sit on a cycle with the
``__init__`` that re-exports it).
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "src" / "fieldseek"

#: The method packages whose modules must import one another without a cycle.
METHOD_PACKAGES = ("fieldseek.estimation.plume", "fieldseek.estimation.enkf",
                   "fieldseek.estimation.paper")


def module_name(path: Path) -> str:
    parts = ("fieldseek", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _base(name: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` names (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for _ in range(node.level - 1):
        package = package.rpartition(".")[0]
    return f"{package}.{node.module}" if node.module else package


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ``known`` that module ``name`` (at ``path``) imports anywhere."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _base(name, path, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.add(sub if sub in known else base)
    return {m for m in out if m in known and m != name}


def import_graph() -> dict[str, set[str]]:
    """Module → the package's modules it imports."""
    found = modules()
    known = set(found)
    return {name: imports(name, path, known) for name, path in found.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None (depth-first, iterative)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for root in sorted(graph):
        if state.get(root):
            continue
        path, stack = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return [*path[path.index(nxt):], nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def within(graph: dict[str, set[str]], package: str) -> dict[str, set[str]]:
    """The subgraph of ``package``'s own modules."""
    def inside(m: str) -> bool:
        return m == package or m.startswith(package + ".")
    return {m: {d for d in deps if inside(d)} for m, deps in graph.items() if inside(m)}


def test_the_graph_sees_every_kind_of_import():
    graph = import_graph()
    # A module-level import, the submodule a ``from package import module`` names.
    assert "fieldseek.estimation.plume.model" in graph["fieldseek.estimation.plume.fit"]
    assert "fieldseek.estimation.plume.mapper" in graph["fieldseek.estimation.plume"]
    for package in METHOD_PACKAGES:
        assert len(within(graph, package)) >= 3, package


def test_a_cycle_is_found_wherever_its_imports_hide(tmp_path):
    # Under TYPE_CHECKING, in a function, relative: all edges.
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\n"
                              "if TYPE_CHECKING:\n    from pkg.b import B\n")
    (pkg / "b.py").write_text("def f():\n    from . import c\n")
    (pkg / "c.py").write_text("import pkg.a\n")
    known = {"pkg", "pkg.a", "pkg.b", "pkg.c"}
    graph = {name: imports(name, pkg / f"{name.split('.')[-1]}.py", known)
             for name in ("pkg.a", "pkg.b", "pkg.c")}
    assert graph == {"pkg.a": {"pkg.b"}, "pkg.b": {"pkg.c"}, "pkg.c": {"pkg.a"}}
    assert find_cycle(graph) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    graph["pkg.c"] = set()
    assert find_cycle(graph) is None


@pytest.mark.parametrize("package", METHOD_PACKAGES)
def test_a_method_package_has_no_import_cycle(package):
    cycle = find_cycle(within(import_graph(), package))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_whole_package_has_no_import_cycle():
    # Registries sit above the methods they list (estimation/registry.py,
    # planning/registry.py) and the scenario's sections below the scenario that reads them,
    # so not even a function-level import closes a circle.
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])
