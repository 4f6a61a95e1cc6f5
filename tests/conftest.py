"""Fixtures shared by every test: the sample real logs tracked in ``datasets/samples/``."""

from __future__ import annotations

from pathlib import Path

import pytest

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
