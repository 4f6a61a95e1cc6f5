"""Tables laid out like the paper's, our mean ± std beside the paper's own numbers."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import polars as pl

from impc.io.atomic import atomic_file
from impc.report import paper

METRICS = (
    ("settling_time_s", "ST (s)", 1.0),
    ("rmse_deg", "RMSE (°)", 1.0),
    ("rmse_after_settle_deg", "RMSE from ST (°)", 1.0),
    ("sse_deg", "SSE (°)", 1.0),
    ("imu_rmse_rad", "IMU (1e-3 rad)", 1e3),
)


def aggregate(flights: pl.DataFrame) -> pl.DataFrame:
    """Mean and std over the seeds of each (variant, kind, level); lost flights are counted
    and left out of the means."""
    aggs: list[pl.Expr] = [pl.len().alias("flights"), pl.col("lost_control").sum().alias("lost")]
    for col, _, scale in METRICS:
        kept = pl.col(col).filter(~pl.col("lost_control")) * scale
        aggs += [kept.mean().alias(f"{col}_mean"), kept.std().alias(f"{col}_std")]
    if FALLBACK in flights.columns:  # over every flight: a lost one fell back or did not
        aggs.append(pl.col(FALLBACK).mean().alias(f"{FALLBACK}_mean"))
    return flights.group_by("variant", "kind", "level", maintain_order=True).agg(aggs)


FALLBACK = "fallback_rate"
FALLBACK_LABEL = "IMU fall-back (%)"


def fallback_percent(cell: dict[str, object] | None) -> str:
    """The learned IMU's mean fall-back rate in %, one decimal; "" without one (classic)."""
    v = None if cell is None else cell.get(f"{FALLBACK}_mean")
    if not isinstance(v, float) or math.isnan(v):
        return ""
    return f"{100 * v:.1f}"


def plus_minus(mean: float | None, std: float | None) -> str:
    """``mean ± std`` to three decimals; ``✗`` where there is no mean (no flight held)."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "✗"
    s = 0.0 if std is None or math.isnan(std) else std
    return f"{mean:.3f} ± {s:.3f}"


def _paper(v: float | None) -> str:
    return "✗" if v is None else f"{v:.3f}"


def _cell(agg: pl.DataFrame, variant: str, kind: str, level: float) -> dict[str, object] | None:
    rows = agg.filter(
        (pl.col("variant") == variant) & (pl.col("kind") == kind) & (pl.col("level") == level)
    ).to_dicts()
    return rows[0] if rows else None


def table1(agg: pl.DataFrame, variants: Sequence[str]) -> pl.DataFrame:
    """Table 1: initial attitude 10/15/20° — ST, RMSE, SSE, IMU per variant, ours vs paper."""
    out = []
    for v in variants:
        for deg in (10, 15, 20):
            c = _cell(agg, v, "initial", float(deg))
            ref = paper.TABLE1_INITIAL.get(v, {}).get(deg)
            row: dict[str, object] = {"method": paper.VARIANT_LABELS[v], "initial (°)": deg}
            row["lost"] = "" if c is None else f"{c['lost']}/{c['flights']}"
            for i, (col, label, _) in enumerate((METRICS[0], METRICS[2], METRICS[3], METRICS[4])):
                ours = "" if c is None else plus_minus(c[f"{col}_mean"], c[f"{col}_std"])  # type: ignore[arg-type]
                row[f"{label} ours"] = ours
                row[f"{label} paper"] = _paper(ref[i]) if ref else ""
            row["RMSE whole flight (°)"] = (
                "" if c is None else plus_minus(c["rmse_deg_mean"], c["rmse_deg_std"])  # type: ignore[arg-type]
            )
            row[FALLBACK_LABEL] = fallback_percent(c)
            out.append(row)
    return pl.DataFrame(out)


def table2(agg: pl.DataFrame, variants: Sequence[str], speeds: Sequence[int]) -> pl.DataFrame:
    """Table 2: impulse and step gusts at each speed, ours vs the paper (Customized rows)."""
    out = []
    for speed in speeds:
        for v in variants:
            row: dict[str, object] = {"wind (m/s)": speed, "method": paper.VARIANT_LABELS[v]}
            for kind in ("impulse", "step"):
                c = _cell(agg, v, kind, float(speed))
                ref = paper.TABLE2_WIND[kind].get(speed, {}).get(v, ())
                row[f"{kind} lost"] = "" if c is None else f"{c['lost']}/{c['flights']}"
                for i, (col, label, _) in enumerate(
                    (METRICS[0], METRICS[2], METRICS[3], METRICS[4])
                ):
                    ours = "" if c is None else plus_minus(c[f"{col}_mean"], c[f"{col}_std"])  # type: ignore[arg-type]
                    row[f"{kind} {label} ours"] = ours
                    row[f"{kind} {label} paper"] = (
                        "✗" if ref is None else (_paper(ref[i]) if ref else "")
                    )
                row[f"{kind} {FALLBACK_LABEL}"] = fallback_percent(c)
            out.append(row)
    return pl.DataFrame(out)


def claims(agg: pl.DataFrame, ours: str = "impc", base: str = "imu_mpc") -> pl.DataFrame:
    """The paper's claim, cell by cell: is ``ours`` no worse than ``base`` on SSE and ST?

    Returns one row per (kind, level) both variants flew: the two means of each metric and
    whether ``ours`` is no worse (a lost flight counts as worse than any kept one).
    """
    rows = []
    cells = (
        agg.filter(pl.col("variant") == base).select("kind", "level").unique(maintain_order=True)
    )
    for kind, level in cells.iter_rows():
        a, b = _cell(agg, ours, kind, level), _cell(agg, base, kind, level)
        if a is None or b is None or str(kind).startswith("sweep_"):
            continue
        row: dict[str, object] = {"cell": f"{kind} {level:g}"}
        for col, label in (("sse_deg", "SSE (°)"), ("settling_time_s", "ST (s)")):
            ma, mb = a[f"{col}_mean"], b[f"{col}_mean"]
            row[f"{label} {paper.VARIANT_LABELS[ours]}"] = plus_minus(ma, a[f"{col}_std"])  # type: ignore[arg-type]
            row[f"{label} {paper.VARIANT_LABELS[base]}"] = plus_minus(mb, b[f"{col}_std"])  # type: ignore[arg-type]
            lost = int(a["lost"]) > int(b["lost"])  # type: ignore[call-overload]
            ok = not lost and (ma is not None and mb is not None and ma <= mb)  # type: ignore[operator]
            row[f"{label} no worse"] = "yes" if ok else "NO"
        rows.append(row)
    return pl.DataFrame(rows)


def table3(learned: dict[str, dict[str, object]]) -> pl.DataFrame:
    """Table 3: learned mass and principal-inertia errors (%) of each parameter-learning
    variant (from its ``learned_params.json``), beside the paper's worst case over 0–20°
    (iMPC, 50 % initial offset: MOI ≤ 3.41 %, mass ≤ 1.69 %)."""
    worst_moi = max(v[0] for v in paper.TABLE3_LEARNED.values())
    worst_mass = max(v[1] for v in paper.TABLE3_LEARNED.values())
    rows = []
    for name, rep in learned.items():
        errs = rep.get("errors", {})
        assert isinstance(errs, dict)
        row: dict[str, object] = {"variant": name, "objective": rep.get("objective", "")}
        for key in ("mass_err", "Jxx_err", "Jyy_err", "Jzz_err"):
            v = errs.get(key)
            row[f"{key.removesuffix('_err')} error (%)"] = "" if v is None else f"{100 * v:+.2f}"
        row["paper mass / MOI (%)"] = f"≤ {worst_mass:.2f} / ≤ {worst_moi:.2f}"
        rows.append(row)
    return pl.DataFrame(rows)


def to_markdown(df: pl.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of ``df`` (values as strings)."""
    cols = df.columns
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in df.iter_rows():
        lines.append("| " + " | ".join("" if v is None else str(v) for v in row) + " |")
    return "\n".join(lines) + "\n"


def write_table(df: pl.DataFrame, stem: Path) -> None:
    """Write ``stem.csv`` and ``stem.md`` atomically."""
    with atomic_file(stem.with_suffix(".csv")) as tmp:
        df.write_csv(tmp)
    with atomic_file(stem.with_suffix(".md")) as tmp:
        tmp.write_text(to_markdown(df), encoding="utf-8")


__all__ = [
    "FALLBACK",
    "FALLBACK_LABEL",
    "METRICS",
    "aggregate",
    "claims",
    "fallback_percent",
    "plus_minus",
    "table1",
    "table2",
    "table3",
    "to_markdown",
    "write_table",
]
