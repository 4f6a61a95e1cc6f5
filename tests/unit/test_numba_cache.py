"""numba's cache folder is keyed by every module it compiles (impc/__init__.py)."""

from __future__ import annotations

import os
from pathlib import Path

import impc

ROOT = Path(impc.__file__).parent


def test_every_cached_kernel_module_is_in_the_fingerprint() -> None:
    cached = {
        p.relative_to(ROOT).as_posix()
        for p in ROOT.rglob("*.py")
        if "@njit(cache=True" in p.read_text(encoding="utf-8")
    }
    assert cached == set(impc._NUMBA_SOURCES)


def test_cache_dir_is_set_per_fingerprint() -> None:
    # set at import unless the user chose one; the folder name is the sources' hash
    folder = Path(os.environ["NUMBA_CACHE_DIR"])
    if folder.parent.name == "impc-numba":
        assert len(folder.name) == 16
        int(folder.name, 16)
