"""Attitude-estimation error cell by cell: the classic strapdown, the learned IMU, the AHRS filters.

Every estimator row of the eval flies the same MPC family; what this table compares is the
onboard estimate's attitude error (``imu_rmse_rad``, the mean over the seeds that kept
control, 1e-3 rad). Its sentences say where the learned IMU (IMU⁺ in IMU⁺+MPC and iMPC;
IMU⁺(start) on start-debiased gyro) stands against the classic integration, against the
start bias alone (IMU(start), no network) and against Madgwick, Mahony and Fusion
(docs/ESTIMATORS.md), computed from the same numbers, never written by hand.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import polars as pl

from impc.report import paper
from impc.report.tables import plus_minus

CLASSIC = "imu_mpc"
"""The classic strapdown integration of the raw IMU (IMU+MPC)."""

START = "imu_start_mpc"
"""The classic integration of the gyro less each flight's start bias (no learning)."""

LEARNED = ("imu_plus_mpc", "impc", "imu_plus_start_mpc")
"""The rows whose estimator is the learned IMU (IMU⁺; IMU⁺(start): on start-debiased gyro)."""

FILTERS = ("madgwick_mpc", "mahony_mpc", "fusion_mpc")
"""The AHRS filters people fly, with the nominal MPC."""

ATTITUDE_KIND = "initial"
"""The attitude cells (Table 1: an initial attitude, no wind)."""

_COL = "imu_rmse_rad"  # aggregate() holds its mean and std in 1e-3 rad (tables.METRICS)


def _means(agg: pl.DataFrame, variants: Sequence[str]) -> dict[tuple[str, float], dict[str, float]]:
    """{(kind, level): {variant: mean attitude error, 1e-3 rad}} for the cells the classic flew."""
    out: dict[tuple[str, float], dict[str, float]] = {}
    for r in agg.filter(pl.col("variant").is_in(list(variants))).to_dicts():
        mean = r[f"{_COL}_mean"]
        if mean is not None and mean == mean:
            out.setdefault((str(r["kind"]), float(r["level"])), {})[str(r["variant"])] = mean
    return {cell: m for cell, m in out.items() if CLASSIC in m}


def estimator_table(agg: pl.DataFrame, variants: Sequence[str]) -> pl.DataFrame:
    """One row per cell the classic row flew: each estimator's attitude error (1e-3 rad,
    mean ± std), the lowest one named, ``✗`` where a row kept no flight."""
    present = [v for v in (CLASSIC, START, *LEARNED, *FILTERS) if v in variants]
    rows = []
    cells = (
        agg.filter(pl.col("variant") == CLASSIC).select("kind", "level").unique(maintain_order=True)
    )
    means = _means(agg, present)
    for kind, level in cells.iter_rows():
        row: dict[str, object] = {"cell": f"{kind} {level:g}"}
        for v in present:
            hit = agg.filter(
                (pl.col("variant") == v) & (pl.col("kind") == kind) & (pl.col("level") == level)
            ).to_dicts()
            if not hit:
                row[paper.VARIANT_LABELS[v]] = ""
                continue
            mean, std = hit[0][f"{_COL}_mean"], hit[0][f"{_COL}_std"]
            row[paper.VARIANT_LABELS[v]] = plus_minus(mean, std)
        cell_means = means.get((str(kind), float(level)), {})
        best = min(cell_means, key=lambda v: cell_means[v]) if cell_means else None
        row["lowest"] = "" if best is None else paper.VARIANT_LABELS[best]
        rows.append(row)
    return pl.DataFrame(rows)


def estimator_verdict(agg: pl.DataFrame, variants: Sequence[str]) -> dict[str, dict[str, object]]:
    """Per learned row (and the start-bias row): the cells where it is above the classic IMU
    and where an AHRS filter is below it, out of the cells both flew; its attitude-cell error
    over the classic's and, where the start-bias row flew, over that one's (JSON-safe, for
    ``metrics.json``)."""
    present = [v for v in (CLASSIC, START, *LEARNED, *FILTERS) if v in variants]
    means = _means(agg, present)
    out: dict[str, dict[str, object]] = {}
    for learned in (v for v in (*LEARNED, START) if v in present):
        cells = {c: m for c, m in means.items() if learned in m}
        above_classic = [c for c, m in cells.items() if m[learned] > m[CLASSIC]]
        beaten = {
            f"{k} {lvl:g}": [
                paper.VARIANT_LABELS[f] for f in FILTERS if m.get(f, math.inf) < m[learned]
            ]
            for (k, lvl), m in cells.items()
        }
        out[learned] = {
            "cells": len(cells),
            "above_classic_in": [f"{k} {lvl:g}" for k, lvl in above_classic],
            "a_filter_lower_in": {c: f for c, f in beaten.items() if f},
            "attitude_cells_of_classic": {
                f"{k} {lvl:g}": m[learned] / m[CLASSIC]
                for (k, lvl), m in cells.items() if k == ATTITUDE_KIND
            },
        }  # fmt: skip
        if learned != START and START in present:
            out[learned]["attitude_cells_of_start"] = {
                f"{k} {lvl:g}": m[learned] / m[START]
                for (k, lvl), m in cells.items() if k == ATTITUDE_KIND and START in m
            }  # fmt: skip
    return out


def verdict_text(verdict: dict[str, dict[str, object]], filters_flown: bool) -> str:
    """The verdict as sentences for the report."""
    lines = []
    for learned, v in verdict.items():
        label, n = paper.VARIANT_LABELS[learned], v["cells"]
        above = v["above_classic_in"]
        assert isinstance(above, list)
        lines.append(
            f"{label}: attitude error no higher than the classic IMU's in all {n} cells."
            if not above
            else f"{label}: attitude error **above** the classic IMU's in {len(above)} of {n} "
            f"cells: {', '.join(above)}."
        )
        ratios = v.get("attitude_cells_of_classic", {})
        assert isinstance(ratios, dict)
        if ratios:
            lines.append(
                f"{label}: attitude-cell error / the classic IMU's: "
                + ", ".join(f"{c} {r:.3f}" for c, r in ratios.items()) + "."
            )  # fmt: skip
        of_start = v.get("attitude_cells_of_start", {})
        assert isinstance(of_start, dict)
        if of_start:
            lines.append(
                f"{label}: attitude-cell error / {paper.VARIANT_LABELS[START]}'s (the start "
                "bias alone, no network): "
                + ", ".join(f"{c} {r:.3f}" for c, r in of_start.items()) + "."
            )  # fmt: skip
        lower = v["a_filter_lower_in"]
        assert isinstance(lower, dict)
        if filters_flown:
            lines.append(
                f"{label}: below every AHRS filter in all {n} cells."
                if not lower
                else f"{label}: an AHRS filter is lower in {len(lower)} of {n} cells: "
                + "; ".join(f"{c} ({', '.join(f)})" for c, f in lower.items())
                + "."
            )
    if not filters_flown:
        lines.append("No AHRS filter row was evaluated (`eval.variants`).")
    return "\n".join(f"- {line}" for line in lines) + "\n"


__all__ = [
    "ATTITUDE_KIND",
    "CLASSIC",
    "FILTERS",
    "LEARNED",
    "START",
    "estimator_table",
    "estimator_verdict",
    "verdict_text",
]
