"""The transcribed paper numbers appear in the paper's own LaTeX tables."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from impc.report import paper

# The paper's LaTeX source is not redistributed with the project: point IMPC_PAPER_TEX at a
# copy (e.g. the arXiv source) to check the transcription against it.
TEX = Path(os.environ.get("IMPC_PAPER_TEX", "imperative_mpc_l4dc2025.tex"))


def _numbers(text: str) -> list[float]:
    return [float(m) for m in re.findall(r"\$\\?\\?(?:mathbf\{)?(\d+\.\d+)", text)]


@pytest.mark.skipif(not TEX.is_file(), reason="IMPC_PAPER_TEX names no LaTeX source")
def test_tables_match_the_latex_source() -> None:
    tex = TEX.read_text(encoding="utf-8")
    t1 = tex[
        tex.index(r"\label{tab:impc:init}") : tex.index(r"\end{table}", tex.index("tab:impc:init"))
    ]
    rows = {}
    for line in t1.splitlines():
        for key in ("ST", "RMSE", "SSE", "IMU &"):
            if line.strip().startswith(("\\textit{" + key.strip(" &") + "}", key)):
                rows[key.strip(" &")] = _numbers(line)
    for j, v in enumerate(paper.VARIANTS):
        for i, deg in enumerate((10, 15, 20)):
            expected = paper.TABLE1_INITIAL[v][deg]
            col = 3 * j + i
            assert (
                rows["ST"][col],
                rows["RMSE"][col],
                rows["SSE"][col],
                rows["IMU"][col],
            ) == expected
    wind = tex[tex.index(r"\label{tab:combined-wind}") : tex.index("Gazebo}")]
    labels = {"imu_mpc": "IMU+MPC &", "imu_plus_mpc": "IMU$^+$+MPC", "imu_mpc_plus": "IMU+MPC$^+$",
              "ppo": "RL (PPO)", "impc": "iMPC (ours)"}  # fmt: skip
    blocks = wind.split(r"\multirow{4}{*}{\centering ")[1:]
    for block, speed in zip(blocks, (10, 15, 20), strict=True):
        for v, label in labels.items():
            line = next(ln for ln in block.splitlines() if label in ln)
            nums = _numbers(line.split(label, 1)[1])
            imp, stp = paper.TABLE2_WIND["impulse"][speed][v], paper.TABLE2_WIND["step"][speed][v]
            flat = [x for row in (imp, stp) if row is not None for x in row if x is not None]
            assert nums == flat, (speed, v)
    t3 = tex[tex.index(r"\label{tab:learned_params}") :]
    moi = next(ln for ln in t3.splitlines() if ln.strip().startswith("MOI"))
    mass = next(ln for ln in t3.splitlines() if ln.strip().startswith("Mass"))
    moi_err = [float(x) for x in re.findall(r"(\d+\.\d+)\s*\\%", moi)]
    mass_err = [float(x) for x in re.findall(r"(\d+\.\d+)\s*\\%", mass)]
    assert moi_err == [paper.TABLE3_LEARNED[d][0] for d in (0, 10, 15, 20)]
    assert mass_err == [paper.TABLE3_LEARNED[d][1] for d in (0, 10, 15, 20)]
