"""The package layering of docs/ARCHITECTURE.md, checked on the source (issue 17).

* the library (``impc`` but ``impc.stages`` and ``impc.cli``) never imports a stage or the CLI;
* a stage module (one that defines ``run``) never imports another stage module;
* the module-level import graph of ``impc`` has no cycle;
* optional dependencies are imported only inside the sub-package that owns them;
* no private name (``_x``) is imported from another module, and no file exceeds 400 lines.

Imports are read with :mod:`ast`; an import inside a function counts for the owner rules (it
still loads the dependency) but not for cycles (it runs after both modules exist), and an
import under ``if TYPE_CHECKING:`` counts for neither.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "impc"
MAX_LINES = 400

OWNERS = {  # optional dependency -> the only sub-package that may import it
    "rotorpy": "impc.rotorpy",
    "gymnasium": "impc.baselines",
    "stable_baselines3": "impc.baselines",
    "ray": "impc.scale.ray_executor",
    "cloudpickle": "impc.scale.processes",
}


@dataclass(frozen=True)
class Import:
    target: str  # the imported module (``from a.b import c`` → ``a.b``)
    names: tuple[str, ...]  # names taken from it (empty for ``import a.b``)
    top_level: bool  # at module level (not inside a function or class body)


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(path: Path) -> list[Import]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[Import] = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                continue
            if isinstance(child, ast.Import):
                found.extend(Import(a.name, (), top) for a in child.names)
            elif isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                found.append(Import(child.module, tuple(a.name for a in child.names), top))
            else:
                nested = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                visit(child, top and not nested)

    visit(tree, True)
    return found


def defines_run(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return any(isinstance(n, ast.FunctionDef) and n.name == "run" for n in tree.body)


SOURCES = sorted(PACKAGE.rglob("*.py"))
MODULES = {module_name(p): p for p in SOURCES}
IMPORTS = {name: imports_of(path) for name, path in MODULES.items()}
STAGES = {n for n, p in MODULES.items() if n.startswith("impc.stages.") and defines_run(p)}


def resolve(imp: Import) -> set[str]:
    """The ``impc`` modules an import loads (``from pkg import mod`` loads ``pkg.mod``)."""
    hit = {imp.target} & MODULES.keys()
    hit |= {f"{imp.target}.{n}" for n in imp.names} & MODULES.keys()
    return hit


def is_library(name: str) -> bool:
    return not (name == "impc.cli" or name.startswith("impc.stages"))


def test_the_rules_see_the_tree() -> None:
    # Control: the walk finds the stages and real edges, so the rules below are not vacuous.
    assert {"impc.stages.generate", "impc.stages.ingest", "impc.stages.train"} <= STAGES
    edges = {t for imps in IMPORTS.values() for i in imps for t in resolve(i)}
    assert "impc.config" in edges
    assert "impc.errors" in edges


def test_library_never_imports_stages_or_cli() -> None:
    bad = sorted(
        f"{name} imports {target}"
        for name, imps in IMPORTS.items()
        if is_library(name)
        for imp in imps
        for target in resolve(imp) | {imp.target}
        if target == "impc.cli" or target.startswith("impc.stages")
    )
    assert bad == []


def test_stages_do_not_import_stages() -> None:
    bad = sorted(
        f"{name} imports {target}"
        for name in STAGES
        for imp in IMPORTS[name]
        for target in resolve(imp)
        if target in STAGES and target != name
    )
    assert bad == []


def test_no_import_cycle() -> None:
    graph = {
        name: sorted(t for imp in imps if imp.top_level for t in resolve(imp) if t != name)
        for name, imps in IMPORTS.items()
    }
    # Tarjan's strongly connected components: a component of more than one module is a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in graph[node]:
            if nxt not in index:
                connect(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for name in sorted(graph):
        if name not in index:
            connect(name)
    assert cycles == []


@pytest.mark.parametrize("dependency", sorted(OWNERS))
def test_optional_dependency_has_one_owner(dependency: str) -> None:
    owner = OWNERS[dependency]
    users = sorted(
        name
        for name, imps in IMPORTS.items()
        if any(i.target.split(".")[0] == dependency for i in imps)
    )
    assert users, f"nothing imports {dependency}: the owner rule would be vacuous"
    assert [u for u in users if u != owner and not u.startswith(owner + ".")] == []


def test_no_private_name_crosses_modules() -> None:
    bad = sorted(
        f"{name}: from {imp.target} import {n}"
        for name, imps in IMPORTS.items()
        for imp in imps
        if imp.target.startswith("impc")
        for n in imp.names
        if n.startswith("_") and not n.startswith("__")
    )
    assert bad == []


def test_no_file_over_the_limit() -> None:
    long = {
        str(p.relative_to(ROOT)): n
        for p in SOURCES
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}
