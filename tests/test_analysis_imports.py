"""No module of hydraulic_hop/analysis imports one that imports it back, not even from inside a
function (a lazy import hides a circle until the function runs)."""

from __future__ import annotations

import ast
from pathlib import Path

import hydraulic_hop

PACKAGE = "hydraulic_hop.analysis"
ANALYSIS = Path(hydraulic_hop.__file__).parent / "analysis"


def _module_name(path: Path, package: str) -> str:
    return package if path.stem == "__init__" else f"{package}.{path.stem}"


def _imported(node: ast.Import | ast.ImportFrom, here: str, package: str) -> list[str]:
    """The full names an import statement can load: the module and, for ``from X import y``,
    ``X.y`` as well (y may be a submodule)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:  # relative: from . import x, from .x import y
        parts = (here if here == package else here.rsplit(".", 1)[0]).split(".")
        base = ".".join(parts[:len(parts) - node.level + 1])
        module = f"{base}.{node.module}" if node.module else base
    else:
        module = node.module or ""
    return [module] + [f"{module}.{alias.name}" for alias in node.names]


def _with_parents(name: str) -> set[str]:
    """``a.b.c`` -> {a, a.b, a.b.c}: importing a module first imports each package above it."""
    parts = name.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts) + 1)}


def import_graph(directory: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package (its ``__init__`` included) it imports,
    anywhere in its body."""
    paths = sorted(directory.glob("*.py"))
    modules = {_module_name(p, package) for p in paths}
    graph: dict[str, set[str]] = {}
    for path in paths:
        here = _module_name(path, package)
        graph[here] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                loaded = set().union(*map(_with_parents, _imported(node, here, package)))
                graph[here] |= {name for name in loaded if name in modules and name != here}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle (its modules, the first repeated at the end), or None."""
    state: dict[str, str] = {}  # "open" while on the path, "done" after
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = "open"
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == "open":
                return path[path.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        path.pop()
        state[module] = "done"
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            return cycle
    return None


def test_the_analysis_modules_import_each_other_without_a_circle():
    graph = import_graph(ANALYSIS, PACKAGE)
    assert f"{PACKAGE}.report" in graph and f"{PACKAGE}.plotting" in graph
    # the figures' shared helpers import nothing of the package, so that any figure can use them
    assert graph[f"{PACKAGE}.plotting"] == set()
    assert f"{PACKAGE}.plotting" in graph[f"{PACKAGE}.leg_report"]  # read inside a function
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_a_circle_through_a_lazy_or_relative_import_is_found(tmp_path):
    (tmp_path / "__init__.py").write_text("")
    (tmp_path / "a.py").write_text("from pkg import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from .c import g\n")
    (tmp_path / "c.py").write_text("import os\n\n\ndef g():\n    import pkg.a\n")
    graph = import_graph(tmp_path, "pkg")
    assert graph == {"pkg": set(), "pkg.a": {"pkg", "pkg.b"}, "pkg.b": {"pkg", "pkg.c"},
                     "pkg.c": {"pkg", "pkg.a"}}
    assert find_cycle(graph) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]
    (tmp_path / "c.py").write_text("def g():\n    pass\n")
    assert find_cycle(import_graph(tmp_path, "pkg")) is None
