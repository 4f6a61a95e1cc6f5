"""Stage ``report_rotorpy``: RotorPy's flights tabulated beside ours (no flying).

Reads ``<rotorpy_dir>/runs/flights.csv`` (stage ``eval_rotorpy``) and our own
``<reports_dir>/flights.csv`` (stage ``eval``); writes ``<rotorpy_dir>/report/``:
``table1_cross``, ``table2_cross``, ``table_dryden`` (.md, .csv), ``metrics.json`` and
``report.md``, built in a temporary folder and renamed. It has no params section of its own:
only ``paths``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import polars as pl

from impc.errors import ImpcError
from impc.io.atomic import atomic_dir
from impc.report.cross_tables import cross_metrics, cross_report, cross_tables
from impc.report.tables import write_table
from impc.stages.sections import Paths, load_paths


def load_config(params: Path) -> Paths:
    """:class:`Paths` (the stage has no section of its own)."""
    return load_paths(params)


def run(paths: Paths) -> dict[str, Any]:
    """Tables of RotorPy beside ours; write ``report/``; return its metrics."""
    ours_path = paths.reports_dir / "flights.csv"
    rp_path = paths.rotorpy_runs_dir / "flights.csv"
    for p, cmd in (
        (ours_path, "impc-pipeline eval"),
        (rp_path, "impc-pipeline eval-rotorpy"),
    ):
        if not p.is_file():
            raise ImpcError(f"missing flights (run: {cmd})", p)
    try:
        ours, rp = pl.read_csv(ours_path), pl.read_csv(rp_path)
    except (pl.exceptions.PolarsError, OSError) as exc:
        raise ImpcError(f"unreadable flights ({type(exc).__name__})", rp_path) from None
    for p, df in ((ours_path, ours), (rp_path, rp)):
        missing = {"variant", "kind", "level", "lost_control"} - set(df.columns)
        if missing:
            raise ImpcError(f"flights.csv lacks columns {sorted(missing)}", p)
    if "airframe" not in rp.columns:
        raise ImpcError("flights.csv lacks column 'airframe'", rp_path)
    t1, t2, td = cross_tables(ours, rp)
    metrics = cross_metrics(ours, rp)
    with atomic_dir(paths.rotorpy_report_dir) as out:
        write_table(t1, out / "table1_cross")
        write_table(t2, out / "table2_cross")
        write_table(td, out / "table_dryden")
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
        (out / "report.md").write_text(cross_report(t1, t2, td, rp), encoding="utf-8")
    return metrics


__all__ = ["load_config", "run"]
