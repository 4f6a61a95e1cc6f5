"""Where iMPC is worse than IMU+MPC, what the gap is made of (issue 19, goal 4).

Two generated tables, both from flights of the eval stage:

* :func:`gap_table`: per cell where iMPC is worse, its gap to IMU+MPC in ST and SSE split by
  the paper's 2 × 2 rows into the **model** part (IMU+MPC⁺ − IMU+MPC: only the believed
  mass and inertia differ), the **estimator** part (IMU⁺+MPC − IMU+MPC: only the IMU
  differs) and what is left (their interaction, iMPC − the two).
* :func:`belief_table`: the same cells flown by IMU+MPC believing ``factor × truth``
  (``impc.evaluation.belief``): ST and SSE against the believed factor, the gain effect of
  the model made visible.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import polars as pl

from impc.report import paper
from impc.report.tables import aggregate, plus_minus

_METRICS = (("settling_time_s", "ST (s)"), ("sse_deg", "SSE (°)"))
_ROWS = ("imu_mpc", "imu_mpc_plus", "imu_plus_mpc", "impc")


def _mean(agg: pl.DataFrame, variant: str, kind: str, level: float, col: str) -> float | None:
    hit = agg.filter(
        (pl.col("variant") == variant) & (pl.col("kind") == kind) & (pl.col("level") == level)
    ).to_dicts()
    if not hit or hit[0][f"{col}_mean"] is None:
        return None
    value: float = hit[0][f"{col}_mean"]
    return value


def gap_table(agg: pl.DataFrame, cells: Sequence[tuple[str, float]]) -> pl.DataFrame:
    """Per (kind, level): iMPC − IMU+MPC in ST and SSE and its model / estimator /
    interaction parts (means over the kept flights; blank where a row was not flown)."""
    rows = []
    for kind, level in cells:
        row: dict[str, object] = {"cell": f"{kind} {level:g}"}
        for col, label in _METRICS:
            m = {v: _mean(agg, v, kind, level, col) for v in _ROWS}
            if any(x is None for x in m.values()):
                for part in ("gap", "model", "estimator", "interaction"):
                    row[f"{label} {part}"] = ""
                continue
            base, model, imu, both = (float(m[v]) for v in _ROWS)  # type: ignore[arg-type]
            parts = {"gap": both - base, "model": model - base, "estimator": imu - base}
            parts["interaction"] = parts["gap"] - parts["model"] - parts["estimator"]
            for part, value in parts.items():
                row[f"{label} {part}"] = f"{value:+.3f}"
        rows.append(row)
    return pl.DataFrame(rows)


def _sweep_agg(sweep: pl.DataFrame) -> pl.DataFrame:
    tagged = sweep.with_columns(pl.format("imu_mpc@{}", pl.col("belief_factor")).alias("variant"))
    agg = aggregate(tagged).join(
        tagged.select("variant", "belief_factor").unique(), on="variant", how="left"
    )
    return agg.sort("kind", "level", "belief_factor", maintain_order=True)


def belief_table(sweep: pl.DataFrame) -> pl.DataFrame:
    """Per cell and believed factor: IMU+MPC's ST and SSE (mean ± std) and lost flights."""
    if sweep.is_empty():
        return pl.DataFrame()
    rows = []
    for r in _sweep_agg(sweep).to_dicts():
        row: dict[str, object] = {
            "cell": f"{r['kind']} {r['level']:g}",
            "believed mass & inertia (× truth)": f"{r['belief_factor']:g}",
            "lost": f"{r['lost']}/{r['flights']}",
        }
        for col, label in _METRICS:
            row[label] = plus_minus(r[f"{col}_mean"], r[f"{col}_std"])
        rows.append(row)
    return pl.DataFrame(rows)


def belief_text(sweep: pl.DataFrame) -> str:
    """Per cell and metric: how IMU+MPC's mean moves as the believed factor grows."""
    if sweep.is_empty():
        return ""
    lines = []
    for (kind, level), cell in _sweep_agg(sweep).group_by("kind", "level", maintain_order=True):
        factors = " → ".join(f"{f:g}" for f in cell["belief_factor"].to_list())
        for col, label in _METRICS:
            means = cell[f"{col}_mean"].to_list()
            if len(means) < 2 or any(m is None for m in means):
                continue
            steps = [b - a for a, b in itertools.pairwise(means)]
            trend = (
                "falls" if all(d < 0 for d in steps)
                else "rises" if all(d > 0 for d in steps) else "is not monotone"
            )  # fmt: skip
            values = " → ".join(f"{m:.3f}" for m in means)
            lines.append(
                f"{kind} {level:g}, IMU+MPC's {label} {trend} as the believed mass and inertia "
                f"grow ({factors} × truth: {values})."
            )
    return "\n" + "\n".join(f"- {line}" for line in lines) + "\n"


def gap_text(gaps: pl.DataFrame) -> str:
    """One generated sentence per cell: which part of the ST gap is the largest."""
    if gaps.is_empty():
        return "iMPC is no worse than IMU+MPC in any cell: no gap to explain.\n"
    lines = []
    labels = {"model": "the model (IMU+MPC⁺ − IMU+MPC)",
              "estimator": "the estimator (IMU⁺+MPC − IMU+MPC)",
              "interaction": "their interaction"}  # fmt: skip
    for r in gaps.to_dicts():
        for _, label in _METRICS:
            if r[f"{label} gap"] == "":
                continue
            gap = float(str(r[f"{label} gap"]))
            if gap <= 0:
                continue
            parts = {p: float(str(r[f"{label} {p}"])) for p in labels}
            top = max(parts, key=lambda p: parts[p])
            lines.append(
                f"{r['cell']}, {label}: iMPC {gap:+.3f} against IMU+MPC; the largest part is "
                f"{labels[top]}, {parts[top]:+.3f}."
            )
    lead = f"Rows: {', '.join(paper.VARIANT_LABELS[v] for v in _ROWS)}."
    return lead + "\n\n" + "\n".join(f"- {line}" for line in lines) + "\n"


__all__ = ["belief_table", "belief_text", "gap_table", "gap_text"]
