"""numba's cache folder is keyed by every module it compiles (impc/__init__.py)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

import impc

ROOT = Path(impc.__file__).parent


def test_every_cached_kernel_module_is_in_the_fingerprint() -> None:
    cached = {
        p.relative_to(ROOT).as_posix()
        for p in ROOT.rglob("*.py")
        if "@njit(cache=True" in p.read_text(encoding="utf-8")
    }
    assert cached == set(impc._NUMBA_SOURCES)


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
