"""Every benchmark that runs the package's code runs it under the code-path pins.

The pins of :mod:`impc.runtime` take effect only when ``import impc`` comes before numpy,
torch and numba load (numba reads its CPU target and cache folder at import). A benchmark
that imported numba first timed kernels compiled for the host CPU (AVX-512 on a Zen 4 or 5)
and cached them in the source tree, not the x86-64-v3 kernels the pipeline runs: so in every
script that uses ``impc``, ``import impc`` comes before any of those libraries (and before
anything that loads them, such as matplotlib or scipy); the standard library may come first.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))
PINNED = {"numpy", "torch", "numba", "scipy", "polars", "matplotlib", "pandas", "pypose"}


def _top(name: str) -> str:
    return name.split(".")[0]


def top_level_imports(tree: ast.Module) -> list[str]:
    """The top-level package of each module-level import, in order (``__future__`` left out)."""
    found: list[str] = []
    for node in tree.body:
        if isinstance(node, ast.Import):
            found += [_top(a.name) for a in node.names]
        elif (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module != "__future__"
        ):
            found.append(_top(node.module))
    return found


def uses_impc(tree: ast.Module) -> bool:
    """Whether the script imports ``impc`` anywhere (module level or inside a function)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(_top(a.name) == "impc" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and node.module and _top(node.module) == "impc":
            return True
    return False


def pin_violation(source: str) -> str | None:
    """Why a script's imports run ``impc`` unpinned, or None where they do not."""
    tree = ast.parse(source)
    if not uses_impc(tree):
        return None
    order = top_level_imports(tree)
    impc_at = order.index("impc") if "impc" in order else len(order)
    early = [n for n in order[:impc_at] if n in PINNED]
    if early:
        return f"imports {early[0]} before impc"
    return None


def test_the_rule_flags_a_late_impc() -> None:
    late = "from __future__ import annotations\n\nimport numba\n\nfrom impc.control import MPC\n"
    assert pin_violation(late) == "imports numba before impc"
    early = "import os\nimport impc  # noqa: F401\nimport numba\nfrom impc.control import MPC\n"
    assert pin_violation(early) is None  # the standard library may come first
    inside = "import torch\n\ndef f():\n    from impc.sim import fly\n"
    assert pin_violation(inside) == "imports torch before impc"
    no_impc = "import numpy as np\n"  # a script that never runs the package is not bound
    assert pin_violation(no_impc) is None


@pytest.mark.parametrize("path", BENCHMARKS, ids=[p.name for p in BENCHMARKS])
def test_benchmark_imports_impc_first(path: Path) -> None:
    assert pin_violation(path.read_text(encoding="utf-8")) is None, path.name
