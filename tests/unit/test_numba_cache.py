"""numba's cache folder is keyed by every module it compiles (impc/__init__.py)."""

from __future__ import annotations

import ast
import hashlib
import os
from pathlib import Path

import pytest

import impc

ROOT = Path(impc.__file__).parent


def _imported_modules(path: Path) -> set[str]:
    """Dotted ``impc`` modules a file imports (``from pkg import mod`` counts ``pkg.mod``)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_every_cached_kernel_module_is_in_the_fingerprint() -> None:
    cached = {
        p.relative_to(ROOT).as_posix()
        for p in ROOT.rglob("*.py")
        if "@njit(cache=True" in p.read_text(encoding="utf-8")
    }
    fingerprint = set(impc._NUMBA_SOURCES)
    assert cached <= fingerprint
    # A module without a cached kernel belongs there only when a kernel module imports it:
    # numba freezes the globals a kernel reads (numba_settings' field indices) into its code.
    imported = set().union(*(_imported_modules(ROOT / c) for c in cached))
    for extra in sorted(fingerprint - cached):
        assert "impc." + extra.removesuffix(".py").replace("/", ".") in imported, extra


def test_cache_dir_is_keyed_by_the_sources(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    impc._numba_cache_dir()
    h = hashlib.sha256()
    for rel in impc._NUMBA_SOURCES:
        h.update((ROOT / rel).read_bytes())
    assert Path(os.environ["NUMBA_CACHE_DIR"]) == tmp_path / "impc-numba" / h.hexdigest()[:16]
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")  # the user's choice wins
    impc._numba_cache_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == "/elsewhere"
