"""The never-worse gate of the twin's denoiser: the learned IMU correction or the classic IMU.

The denoisers are trained by stage ``train_real`` (``<models_dir>/effectiveness``, a DVC
dependency of ``train_twin``): per source, ``<source>.json`` holds the held-out attitude
RMSE (rad) before (raw gyro) and after (denoised gyro) on the last 20 % of the log, for the
supervised denoiser (``attitude``, trained on the ground truth) and for the self-supervised
replay denoiser evaluated against the same truth (``replay.attitude``). Both need ground
truth to be judged. The rule: the candidate with the lowest held-out RMSE *after* is taken
when it is strictly below *before*; otherwise, or where no candidate was judged against
ground truth, or where train_real wrote nothing for the source, ``denoiser: classic`` and
the reason. The report carries every candidate's numbers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

CANDIDATES = (
    ("attitude", ("attitude",), "supervised on the ground-truth attitude"),
    ("replay", ("replay", "attitude"), "self-supervised (replay residual)"),
)
"""(part, keys into train_real's report, how it was trained) per denoiser of a source."""


def _at(doc: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any] | None:
    node: Any = doc
    for k in keys:
        node = node.get(k) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def denoiser_gate(effectiveness_dir: Path, name: str) -> dict[str, Any]:
    """The twin's ``denoiser`` report for source ``name`` (module docstring)."""
    path = effectiveness_dir / f"{name}.json"
    if not path.is_file():
        return {"denoiser": "classic", "candidates": [],
                "why": f"train_real wrote no report for this source ({path} not found): no "
                       "denoiser to judge"}  # fmt: skip
    doc = json.loads(path.read_text(encoding="utf-8"))
    candidates = []
    trained = []
    for part, keys, how in CANDIDATES:
        model = effectiveness_dir / f"{name}.{part}.safetensors"
        rep = _at(doc, keys)
        if rep is None:
            if _at(doc, keys[:1]) is not None:
                trained.append(part)
            continue
        rmse = rep["heldout_rmse_rad"]
        candidates.append({
            "part": part, "trained": how, "model": str(model),
            "heldout_rmse_rad": {"before": rmse["before"], "after": rmse["after"]},
            "heldout_s": rep.get("heldout_s"), "heldout_samples": rep.get("heldout_samples"),
            "better": rmse["after"] < rmse["before"],
        })  # fmt: skip
    if not candidates:
        what = f"a {', '.join(trained)} denoiser was trained" if trained else "no denoiser"
        return {"denoiser": "classic", "candidates": [],
                "why": f"{what}, but the log has no ground truth to tell whether it makes the "
                       "held-out attitude worse: the twin keeps the classic IMU"}  # fmt: skip
    best = min(candidates, key=lambda c: c["heldout_rmse_rad"]["after"])
    if not best["better"]:
        b = best["heldout_rmse_rad"]
        return {"denoiser": "classic", "candidates": candidates,
                "why": f"every denoiser makes the held-out attitude worse (best, {best['part']}: "
                       f"{b['before']:.4g} -> {b['after']:.4g} rad): the twin keeps the "
                       "classic IMU"}  # fmt: skip
    return {"denoiser": best["model"], "candidates": candidates,
            "why": f"{best['part']} lowers the held-out attitude RMSE "
                   f"({best['heldout_rmse_rad']['before']:.4g} -> "
                   f"{best['heldout_rmse_rad']['after']:.4g} rad)"}  # fmt: skip


__all__ = ["CANDIDATES", "denoiser_gate"]
