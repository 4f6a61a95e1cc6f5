"""numba's on-disk cache, found by each module's place in the package, not its absolute path.

numba files a cached kernel under a folder named by a hash of its source file's absolute
directory, so a second clone of the same sources (another checkout, a CI workspace, a bare
clone of the study) compiles every kernel again: about 35 s of the MPC and the simulator on
two cores. :func:`impc._numba_cache_dir` already keys the whole cache by the bytes of every
compiled module, and numba's own freshness stamp of a file is the hash of its content, so
the absolute path adds nothing but the recompile. :class:`PackageCacheLocator` files
``impc/control/ilqr/numba_model.py``'s kernels under ``impc_control_ilqr`` whatever the
clone's path.

It is used only together with that content-keyed folder (``impc/__init__.py`` names it in
``NUMBA_CACHE_LOCATOR_CLASSES``): under a cache folder of the user's choosing, two clones
with different sources could share a kernel that inlined a module that differs.
"""

from __future__ import annotations

import os
from types import FunctionType
from typing import Self

from numba.core.caching import UserProvidedCacheLocator

_ROOT = os.path.dirname(os.path.abspath(__file__))


class PackageCacheLocator(UserProvidedCacheLocator):
    """numba's ``UserProvidedCacheLocator`` with a package-relative folder for ``impc``'s
    modules (others are left to the next locator)."""

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        """``impc_<subpackage>`` for a module of this package (``impc_control_ilqr``)."""
        rel = os.path.relpath(os.path.dirname(os.path.abspath(py_file)), _ROOT)
        return "impc" if rel == "." else "impc_" + rel.replace(os.sep, "_")

    @classmethod
    def from_function(cls, py_func: FunctionType, py_file: str) -> Self | None:
        """The locator of a kernel of this package; None for any other file."""
        if not os.path.abspath(py_file).startswith(_ROOT + os.sep):
            return None
        found: Self | None = super().from_function(py_func, py_file)  # type: ignore[no-untyped-call]
        return found


__all__ = ["PackageCacheLocator"]
