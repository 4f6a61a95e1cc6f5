"""impc-pipeline: Imperative MPC for UAV attitude control, learned offline from flight logs."""

import hashlib
import os
from pathlib import Path

from impc import runtime as _runtime

__version__ = "0.1.0"

# Modules whose kernels numba compiles with ``cache=True``.
_NUMBA_SOURCES = (
    "sim/rigid_body.py",
    "control/ilqr/numba_model.py",
    "control/ilqr/numba_riccati.py",
    "control/ilqr/numba_settings.py",
    "control/ilqr/numba_backend.py",
    "control/ilqr/numba_adjoint.py",
    "control/ilqr/numba_curvature.py",
    "estimation/strapdown_fast.py",
    "imperative/replay_numba.py",
)


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache by the compiled sources, before numba is imported.

    numba invalidates a cached kernel only when *its own* file changes: a kernel in
    ``ilqr/numba_backend.py`` that calls an edited ``ilqr/numba_riccati.py`` would load the
    stale machine code. One folder per fingerprint of every compiled module makes any edit a
    fresh compile. A ``NUMBA_CACHE_DIR`` set by the user wins.

    Inside that folder numba finds a kernel by its module's place in the package
    (:class:`impc.numba_cache.PackageCacheLocator`), so another clone of the same sources
    loads the kernels this one compiled instead of compiling them again.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    root = Path(__file__).parent
    h = hashlib.sha256()
    for rel in _NUMBA_SOURCES:
        h.update((root / rel).read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    os.environ["NUMBA_CACHE_DIR"] = str(base / "impc-numba" / h.hexdigest()[:16])
    # numba's default locators after ours: anything not in this package is found as before
    os.environ.setdefault(
        "NUMBA_CACHE_LOCATOR_CLASSES",
        "impc.numba_cache.PackageCacheLocator,UserProvidedCacheLocator,InTreeCacheLocator,"
        "UserWideCacheLocator,IPythonCacheLocator,ZipCacheLocator",
    )


_runtime.pin_code_paths()  # before anything imports numpy, torch or numba
_numba_cache_dir()
__all__ = ["__version__"]
