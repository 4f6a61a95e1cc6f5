"""Stage ``ingest``: real logs listed in ``sources.yaml`` -> ``<real_dir>/<source>/`` flights.

Reads section ``ingest`` (:class:`IngestConfig`) and section ``paths`` (:class:`Paths`) of
``pipeline/params.yaml``.
Every selected source is read and checked before anything is written, so a bad source
leaves no output at all; each flight folder is then written atomically by
:func:`impc.io.writer.write_flight`.
"""

from __future__ import annotations

from pathlib import Path

from impc.config import read_yaml, validate
from impc.errors import ConfigError
from impc.ingest.convert import ingest_source
from impc.ingest.sources import QualityConfig, Selection, SourceConfig, SourcesFile
from impc.io.flight import FlightLog
from impc.io.writer import write_flight
from impc.stages.sections import IngestConfig, Paths, load_stage

SECTION = "ingest"


def load_config(
    params_path: Path, overrides: list[str] | None = None
) -> tuple[IngestConfig, Paths]:
    """Load sections ``ingest`` (with ``--set`` overrides) and ``paths``."""
    return load_stage(IngestConfig, params_path, SECTION, overrides)


def load_sources(path: Path) -> SourcesFile:
    """Read and validate ``sources.yaml`` (one-line :class:`ConfigError` on any problem)."""
    return validate(SourcesFile, read_yaml(path), path)


def _resolve(root: Path, p: Path) -> Path:
    return p if p.is_absolute() else root / p


def ingest_all(
    sources: list[SourceConfig], root: Path, out_root: Path, quality: QualityConfig
) -> list[Path]:
    """Ingest ``sources`` (files relative to ``root``) into ``out_root/<name>/``.

    Returns:
        The written flight folders, in source order.

    Raises:
        LogError: A source cannot be read or checked; nothing is written then.
    """
    flights: list[tuple[Path, FlightLog]] = [
        (out_root / s.name, ingest_source(s, _resolve(root, s.file), quality)) for s in sources
    ]
    for out, flight in flights:
        write_flight(out, flight)
    return [out for out, _ in flights]


def run(config: IngestConfig, paths: Paths, root: Path) -> list[Path]:
    """Run the stage: every source of ``paths.sources_file`` (or ``config.only``).

    Args:
        config: Section ``ingest``.
        paths: Section ``paths``.
        root: The repo root that relative paths start from (the CLI passes the cwd).

    Returns:
        The written flight folders.

    Raises:
        ConfigError: Bad ``sources.yaml``, or ``only`` names an unknown source.
        LogError: A source that cannot be ingested (nothing written).
    """
    sources_path = _resolve(root, paths.sources_file)
    listed = load_sources(sources_path).sources
    names = [s.name for s in listed]
    if unknown := sorted(set(config.only) - set(names)):
        raise ConfigError(
            f"ingest.only names unknown sources {unknown}; known: {names}", sources_path
        )
    chosen = [s for s in listed if not config.only or s.name in config.only]
    if config.strict:
        chosen = [s.model_copy(update={"strict": True}) for s in chosen]
    return ingest_all(chosen, root, _resolve(root, paths.real_dir), config.quality)


def ingest_file(
    file: Path,
    kind: str,
    out: Path,
    topics: dict[str, str] | None = None,
    select: Selection = "all",
    quality: QualityConfig | None = None,
    strict: bool = False,
) -> Path:
    """Ingest one file outside ``sources.yaml`` (``impc-pipeline ingest FILE --kind K``).

    Args:
        file: The log.
        kind: ``ros1``, ``ros2`` or ``ulog``.
        out: The flight folder to write.
        topics: Source topic -> schema topic; None: the kind's defaults.
        select: Segment selection.
        quality: Thresholds; None: defaults.
        strict: Refuse a damaged log instead of keeping what validates.

    Returns:
        ``out``.
    """
    name = out.name if out.name else "flight"
    data = {
        "name": name,
        "file": file,
        "kind": kind,
        "topics": topics,
        "segment": {"select": select},
        "strict": strict,
    }
    src = validate(SourceConfig, data, file)
    flight = ingest_source(src, file, quality or QualityConfig())
    write_flight(out, flight)
    return out


__all__ = [
    "SECTION",
    "IngestConfig",
    "ingest_all",
    "ingest_file",
    "load_config",
    "load_sources",
    "run",
]
