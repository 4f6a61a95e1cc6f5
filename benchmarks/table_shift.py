"""How far a change moved the evaluation's figures, against their seed-to-seed spread (issue 18).

Compares two per-flight tables of the same grid (``datasets/reports/flights.csv`` of two
studies, or RotorPy's ``datasets/rotorpy/runs/flights.csv``): flights are matched on their
keys (variant, kind, level, seed, and airframe where present). For every cell and metric
it prints the shift of the cell's mean, in units of the cell's standard deviation over its
seeds in the *before* table, and the largest per variant. A change that moves only the last
bits of a learned parameter should shift no mean by more than a small fraction of that spread.

Run: ``python benchmarks/table_shift.py BEFORE.csv AFTER.csv``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import polars as pl

METRICS = ("settling_time_s", "rmse_deg", "rmse_after_settle_deg", "sse_deg", "imu_rmse_rad")


def main() -> None:
    """Print the per-variant table of mean shifts / seed spread."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    args = ap.parse_args()
    before, after = pl.read_csv(args.before), pl.read_csv(args.after)
    cell = [c for c in ("airframe", "variant", "kind", "level") if c in before.columns]
    key = [*cell, "seed"]
    joined = before.join(after, on=key, suffix="_after", how="inner")
    if joined.height != before.height or after.height != before.height:
        raise SystemExit(f"the tables do not hold the same flights ({before.height}, "
                         f"{after.height}, {joined.height} matched)")  # fmt: skip
    metrics = [m for m in METRICS if m in before.columns]
    changed = joined.filter(
        pl.any_horizontal(
            [~(pl.col(m).eq_missing(pl.col(f"{m}_after"))) for m in metrics]
            + [pl.col("lost_control") != pl.col("lost_control_after")]
        )
    )
    flipped = joined.filter(pl.col("lost_control") != pl.col("lost_control_after")).height
    print(f"{joined.height} flights, {changed.height} with any metric changed; "
          f"lost-control flags changed: {flipped}")  # fmt: skip
    cells = joined.group_by(cell).agg(
        [pl.col(m).mean().alias(f"{m}_mean") for m in metrics]
        + [pl.col(f"{m}_after").mean().alias(f"{m}_mean_after") for m in metrics]
        + [pl.col(m).std().alias(f"{m}_std") for m in metrics]
    )
    ratio = [
        ((pl.col(f"{m}_mean_after") - pl.col(f"{m}_mean")).abs() / pl.col(f"{m}_std")).alias(m)
        for m in metrics
    ]
    per_cell = cells.select([*cell, *ratio])
    worst = per_cell.group_by("variant").agg([pl.col(m).max() for m in metrics]).sort("variant")
    print("| variant | " + " | ".join(metrics) + " |")
    print("|---" * (len(metrics) + 1) + "|")
    for row in worst.iter_rows(named=True):
        vals = [row[m] for m in metrics]
        txt = ["–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3f}"
               for v in vals]  # fmt: skip
        print(f"| {row['variant']} | " + " | ".join(txt) + " |")
    print("(largest |Δ mean| / seed std over the variant's cells; 0.000: the same figures)")


if __name__ == "__main__":
    main()
