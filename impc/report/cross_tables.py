"""Cross-simulator tables: RotorPy rows beside ours (as the paper puts Gazebo beside its own).

Every table cell is ``mean ± std`` over the seeds that kept control (lost flights counted in
``lost``), per variant and cell, one row per simulator: ``ours`` (stage ``eval``), ``RotorPy
(Iris)`` (our vehicle mapped to RotorPy) and ``RotorPy (Hummingbird)`` (RotorPy's own
airframe, not retrained on: see :mod:`impc.rotorpy.grid`).
"""

from __future__ import annotations

from typing import Any

import polars as pl

from impc.report import paper
from impc.report.tables import METRICS, aggregate, plus_minus, to_markdown

SIM_LABELS = {"ours": "ours", "iris": "RotorPy (Iris)", "hummingbird": "RotorPy (Hummingbird)"}
_COLS = (METRICS[0], METRICS[2], METRICS[3], METRICS[4], METRICS[1])  # ST, RMSE@ST, SSE, IMU, RMSE


def _agg(ours: pl.DataFrame, rp: pl.DataFrame) -> pl.DataFrame:
    """Aggregates with a ``sim`` column: ours, then each RotorPy airframe."""
    frames = [
        aggregate(ours.filter(~pl.col("kind").str.starts_with("sweep_"))).with_columns(
            pl.lit("ours").alias("sim"),
            pl.lit(None, pl.Float64).alias("force"),
            pl.lit(None, pl.Float64).alias("wind"),
        )
    ]
    for (af,), g in rp.group_by("airframe", maintain_order=True):
        extra = g.group_by("variant", "kind", "level", maintain_order=True).agg(
            pl.col("peak_aero_force_n").mean().alias("force"),
            pl.col("wind_rms_m_s").mean().alias("wind"),
        )
        a = aggregate(g.drop("airframe")).join(extra, on=["variant", "kind", "level"])
        frames.append(a.with_columns(pl.lit(str(af)).alias("sim")))
    return pl.concat(frames, how="diagonal_relaxed")


def _row(r: dict[str, Any], head: dict[str, object]) -> dict[str, object]:
    row = dict(head)
    row["simulator"] = SIM_LABELS.get(str(r["sim"]), str(r["sim"]))
    row["lost"] = f"{r['lost']}/{r['flights']}"
    for col, label, _ in _COLS:
        row[label] = plus_minus(r[f"{col}_mean"], r[f"{col}_std"])
    return row


def _ordered(agg: pl.DataFrame, kinds: tuple[str, ...]) -> list[dict[str, Any]]:
    order = {s: i for i, s in enumerate(SIM_LABELS)}
    variants = {v: i for i, v in enumerate(paper.VARIANT_LABELS)}
    rows = agg.filter(pl.col("kind").is_in(list(kinds))).to_dicts()
    return sorted(
        rows,
        key=lambda r: (
            kinds.index(r["kind"]),
            r["level"],
            variants.get(r["variant"], 99),
            order.get(r["sim"], 9),
        ),
    )


def cross_tables(
    ours: pl.DataFrame, rp: pl.DataFrame
) -> tuple[pl.DataFrame, pl.DataFrame, pl.DataFrame]:
    """(Table 1 cross: initial attitude; Table 2 cross: impulse and step gusts, with the mean
    peak aerodynamic force RotorPy applied; Dryden: RotorPy only, with the RMS wind)."""
    agg = _agg(ours, rp)
    label = paper.VARIANT_LABELS
    t1 = [
        _row(r, {"initial (°)": int(r["level"]), "method": label.get(r["variant"], r["variant"])})
        for r in _ordered(agg, ("initial",))
    ]
    t2 = []
    for r in _ordered(agg, ("impulse", "step")):
        row = _row(
            r,
            {
                "gust": r["kind"],
                "wind (m/s)": int(r["level"]),
                "method": label.get(r["variant"], r["variant"]),
            },
        )
        row["peak aero force (N)"] = "" if r["force"] is None else f"{r['force']:.2f}"
        t2.append(row)
    td = []
    for r in _ordered(agg, ("dryden",)):
        row = _row(
            r,
            {
                "Dryden σ (RotorPy)": f"{r['level']:g}",
                "RMS wind (m/s)": f"{r['wind']:.2f}",
                "method": label.get(r["variant"], r["variant"]),
            },
        )
        row["peak aero force (N)"] = f"{r['force']:.2f}"
        td.append(row)
    return pl.DataFrame(t1), pl.DataFrame(t2), pl.DataFrame(td)


def cross_metrics(ours: pl.DataFrame, rp: pl.DataFrame) -> dict[str, Any]:
    """Per airframe, variant and cell: RotorPy's mean minus ours (ST s, SSE °, RMSE °, IMU
    1e-3 rad) and its lost count, for the cells both flew."""
    agg = _agg(ours, rp)
    base = {
        (r["variant"], r["kind"], r["level"]): r
        for r in agg.filter(pl.col("sim") == "ours").to_dicts()
    }
    out: dict[str, Any] = {}
    for r in agg.filter(pl.col("sim") != "ours").to_dicts():
        b = base.get((r["variant"], r["kind"], r["level"]))
        if b is None:
            continue
        cell: dict[str, Any] = {"lost": r["lost"], "lost_ours": b["lost"]}
        for col, *_ in _COLS:
            m, mb = r[f"{col}_mean"], b[f"{col}_mean"]
            cell[f"delta_{col}"] = None if m is None or mb is None else m - mb
        key = f"{r['kind']}_{r['level']:g}"
        out.setdefault(str(r["sim"]), {}).setdefault(r["variant"], {})[key] = cell
    return out


def cross_report(t1: pl.DataFrame, t2: pl.DataFrame, td: pl.DataFrame, rp: pl.DataFrame) -> str:
    """``report.md`` of the cross-simulator comparison."""
    seeds = int(rp.group_by("airframe", "variant", "kind", "level").len()["len"].max())  # type: ignore[arg-type]
    parts = [
        "# Cross-simulator validation: RotorPy beside ours\n",
        f"The variants of stage `eval`, flown unchanged in RotorPy 3.0.0 ({seeds} seeds per "
        "cell, mean ± std over the flights that kept control). RotorPy steps its own dynamics "
        "at 1 kHz (motor lag, rotor drag, body drag), our 50 Hz MPC commands collective "
        "thrust and body moments (`cmd_ctbm`), the IMU samples at 200 Hz. What is mapped "
        "how and why the numbers differ: `docs/ROTORPY.md`.\n",
        "## Table 1 (cross): initial attitude on all three axes\n",
        to_markdown(t1),
        "## Table 2 (cross): impulse and step gusts (a RotorPy wind object)\n",
        "The peak aerodynamic force is what RotorPy's drag terms applied (ours: "
        "½ C_d ρ A V² = 0.049 V², 19.6 N at 20 m/s).\n",
        to_markdown(t2),
        "## Dryden turbulence (RotorPy's `DrydenGust`; no counterpart in ours)\n",
        to_markdown(td) if not td.is_empty() else "Not flown.\n",
    ]
    return "\n".join(parts)


__all__ = ["SIM_LABELS", "cross_metrics", "cross_report", "cross_tables"]
