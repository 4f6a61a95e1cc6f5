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


def test_kernels_are_filed_by_their_place_in_the_package(tmp_path: Path) -> None:
    from impc.numba_cache import PackageCacheLocator

    sub = PackageCacheLocator.get_suitable_cache_subpath
    assert sub(str(ROOT / "control" / "ilqr" / "numba_model.py")) == "impc_control_ilqr"
    assert sub(str(ROOT / "sim" / "rigid_body.py")) == "impc_sim"
    outside = tmp_path / "k.py"
    outside.write_text("def f():\n    return 1\n", encoding="utf-8")
    assert PackageCacheLocator.from_function(lambda: 1, str(outside)) is None


_PROBE = (
    "import impc, os; from impc.control.ilqr import numba_riccati as r; r.nanmax(1.0, 2.0); "
    "s = r.nanmax.stats; print(impc.__file__, sum(s.cache_hits.values()), "
    "sum(s.cache_misses.values()), os.environ['NUMBA_CACHE_DIR'])"
)


def test_a_second_clone_of_the_same_sources_loads_the_compiled_kernels(tmp_path: Path) -> None:
    """Two copies of the package at different paths, one cache home: the second compiles
    nothing; a copy with an edited kernel module gets a folder of its own."""
    import shutil
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    runs = []
    for name in ("a", "b", "edited"):
        clone = tmp_path / name
        shutil.copytree(ROOT, clone / "impc", ignore=shutil.ignore_patterns("__pycache__"))
        if name == "edited":
            with (clone / "impc" / "control" / "ilqr" / "numba_riccati.py").open("a") as f:
                f.write("\n# an edit\n")
        out = subprocess.run(
            [sys.executable, "-c", _PROBE], cwd=clone, env=env | {"PYTHONPATH": str(clone)},
            capture_output=True, text=True, check=True, timeout=300,
        ).stdout.split()  # fmt: skip
        assert Path(out[0]).is_relative_to(clone), out  # the copy ran, not the installed one
        runs.append((int(out[1]), int(out[2]), out[3]))
    (hits_a, misses_a, dir_a), (hits_b, misses_b, dir_b), (hits_e, misses_e, dir_e) = runs
    assert (hits_a, misses_a) == (0, 1)  # compiled and saved
    assert (hits_b, misses_b, dir_b) == (1, 0, dir_a)  # loaded what a compiled
    assert (hits_e, misses_e) == (0, 1)
    assert dir_e != dir_a


def test_numba_s_own_locators_follow_ours_unchanged(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """The locator list names numba's defaults after ours: a numba that changed them would
    otherwise lose one silently."""
    from numba.core.caching import CacheImpl

    for var in ("NUMBA_CACHE_DIR", "NUMBA_CACHE_LOCATOR_CLASSES"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    impc._numba_cache_dir()
    names = os.environ["NUMBA_CACHE_LOCATOR_CLASSES"].split(",")
    assert names[0] == "impc.numba_cache.PackageCacheLocator"
    assert names[1:] == [k.__name__ for k in CacheImpl._locator_classes]
