"""Atomic outputs: build under a temporary sibling name, rename into place when complete.

An interrupted run (exception, Ctrl-C, kill) leaves the previous output untouched and at
most a ``.<name>.tmp-*`` sibling, which the next run removes.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

_TMP_TAG = ".tmp-"


def _tmp_sibling(final: Path) -> Path:
    return final.with_name(f".{final.name}{_TMP_TAG}{os.getpid()}")


def _clean_stale(final: Path) -> None:
    for stale in final.parent.glob(f".{final.name}{_TMP_TAG}*"):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_dir(final: Path) -> Iterator[Path]:
    """Yield an empty temporary directory that replaces ``final`` if the block succeeds."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale(final)
    tmp = _tmp_sibling(final)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = final.with_name(f".{final.name}{_TMP_TAG}old-{os.getpid()}")
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_file(final: Path) -> Iterator[Path]:
    """Yield a temporary file path that replaces ``final`` (``os.replace``) on success."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale(final)
    tmp = _tmp_sibling(final)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, final)


__all__ = ["atomic_dir", "atomic_file"]
