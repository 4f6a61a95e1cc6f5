"""Fixtures shared by every test: the sample real logs in ``datasets/samples/``, corruption."""

from __future__ import annotations

# First of all: `import impc` sets the code-path pins (impc/runtime.py), which only take
# effect before numpy, torch and numba load. A sub-folder's conftest that imports numpy
# first would otherwise leave numpy unpinned for the whole session (a stage run in this
# process then differs in the last bits from the same stage run by the CLI).
import impc  # noqa: F401  isort: skip
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "datasets" / "samples"


@pytest.fixture(scope="session")
def samples_dir() -> Path:
    """The folder of the four public sample logs (tracked by git, never skipped)."""
    return SAMPLES


@pytest.fixture(scope="session")
def ingested_samples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every source of ``pipeline/sources.yaml`` ingested once per session; the real_dir."""
    from impc.ingest.sources import QualityConfig
    from impc.stages.ingest import ingest_all, load_sources

    out = tmp_path_factory.mktemp("real")
    sources = load_sources(REPO / "pipeline" / "sources.yaml").sources
    ingest_all(sources, REPO, out, QualityConfig())
    return out


CorruptIngest = Callable[[Path, str, st.DataObject, Path], None]


@pytest.fixture
def corrupt_ingest() -> CorruptIngest:
    """Flip 1-8 drawn bytes of a log, ingest it: it parses or fails cleanly, never half-written.

    Called as ``corrupt_ingest(log, kind, data, tmp_path)``. Clean failure means a
    :class:`~impc.errors.LogError` whose one-line message starts with the damaged file's path,
    and no output folder left behind; any other exception fails the test.
    """
    from impc.errors import ImpcError, LogError
    from impc.stages.ingest import ingest_file

    def check(log: Path, kind: str, data: st.DataObject, tmp_path: Path) -> None:
        raw = bytearray(log.read_bytes())
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
        bad = tmp_path / f"bad{log.suffix}"
        bad.write_bytes(bytes(raw))
        out = tmp_path / "out"
        shutil.rmtree(out, ignore_errors=True)
        err: ImpcError | None = None
        try:
            ingest_file(bad, kind, out)
        except ImpcError as caught:  # any other exception fails the test
            err = caught
        if err is not None:
            assert isinstance(err, LogError)
            assert str(err).startswith(str(bad))
            assert "\n" not in str(err)
            assert not out.exists()

    return check
