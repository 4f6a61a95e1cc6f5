"""Wind-speed sweep: the speed at which each variant loses control (paper Fig. 3)."""

from __future__ import annotations

import math

import polars as pl

from impc.evaluation.grid import Cell, with_speed
from impc.sim.scenario import Scenario


def sweep_cells(kind: str, template: Scenario, speeds_m_s: list[float]) -> list[Cell]:
    """Cells ``sweep_<kind>`` at each speed, from the template scenario."""
    return [Cell(f"sweep_{kind}", v, with_speed(template, v)) for v in speeds_m_s]


def breaking_speeds(flights: pl.DataFrame, lost_fraction: float = 0.5) -> pl.DataFrame:
    """Per variant and sweep kind: the lowest speed at which ≥ ``lost_fraction`` of the seeds
    lost control, and the highest speed at which none did.

    Args:
        flights: rows of :func:`~impc.evaluation.grid.fly_cells` for ``sweep_*`` kinds.
        lost_fraction: share of lost flights that counts as "loses control".

    Returns:
        Columns variant, kind, breaking_speed_m_s (NaN: never within the sweep),
        max_safe_speed_m_s (NaN: lost already at the lowest speed), lost_by_speed.
    """
    per = (
        flights.filter(pl.col("kind").str.starts_with("sweep_"))
        .group_by("variant", "kind", "level", maintain_order=True)
        .agg(pl.col("lost_control").mean().alias("lost"), pl.len().alias("n"))
        .sort("variant", "kind", "level")
    )
    rows = []
    for (variant, kind), g in per.group_by("variant", "kind", maintain_order=True):
        levels = g["level"].to_list()
        lost = g["lost"].to_list()
        breaking = next((v for v, f in zip(levels, lost, strict=True) if f >= lost_fraction),
                        math.nan)  # fmt: skip
        safe = [v for v, f in zip(levels, lost, strict=True) if f == 0.0]
        first_loss = next((v for v, f in zip(levels, lost, strict=True) if f > 0), math.inf)
        max_safe = max((v for v in safe if v < first_loss), default=math.nan)
        rows.append({
            "variant": variant, "kind": str(kind).removeprefix("sweep_"),
            "breaking_speed_m_s": float(breaking), "max_safe_speed_m_s": float(max_safe),
            "lost_by_speed": " ".join(f"{v:g}:{f:.1f}" for v, f in zip(levels, lost, strict=True)),
        })  # fmt: skip
    return pl.DataFrame(rows)


__all__ = ["breaking_speeds", "sweep_cells"]
