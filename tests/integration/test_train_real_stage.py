"""Stage train_real on the ingested SITL log: files, deterministic bytes, RMSE, errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from impc.errors import LogError
from impc.stages.sections import Paths
from impc.stages.train_real import TrainRealConfig, run

SITL = "px4_sitl_mission_groundtruth"
SMALL = {"encoder_width": 8, "decoder_width": 8}


def _cfg(sources: list[str]) -> TrainRealConfig:
    return TrainRealConfig.model_validate({
        "sources": sources, "attitude_sources": sources,
        "replay": {"iterations": 2, "pairs_per_batch": 32, "denoiser": SMALL},
        "attitude": {"iterations": 2, "denoiser": SMALL},
    })  # fmt: skip


def _quiet(_description: str, _total: int):  # type: ignore[no-untyped-def]
    return lambda *_: None


def test_sitl_report_and_bytes(ingested_samples: Path, tmp_path: Path) -> None:
    outs = []
    for k in range(2):
        paths = Paths(real_dir=ingested_samples, models_dir=tmp_path / str(k))
        reps = run(_cfg([SITL]), paths, _quiet)
        outs.append(paths.models_dir / "effectiveness")
    rep = reps[SITL]
    att = rep["attitude"]
    assert isinstance(att, dict)
    # 8.7 s airborne: the last 20 % (1.74 s) held out; classic strapdown from the true
    # attitude drifts to 0.76e-3 rad RMS (measured)
    assert att["heldout_s"] == pytest.approx(1.74, abs=0.02)
    assert att["heldout_rmse_rad"]["before"] == pytest.approx(7.58e-4, rel=0.01)
    # the AHRS filters (library-default gains) from the same attitude, same raw samples
    measured = {"madgwick": 1.850e-3, "mahony": 1.034e-3, "fusion": 8.97e-4}
    assert att["heldout_ahrs_rmse_rad"] == pytest.approx(measured, rel=0.01)
    summary = rep["heldout_summary"]
    assert isinstance(summary, dict)
    assert set(summary) == {"initial_guess", "gains", "gains_denoiser_vs_raw_imu",
                            "gains_denoiser_vs_denoised_imu"}  # fmt: skip
    assert summary["gains"]["omega_rmse_rad_s"] < summary["initial_guess"]["omega_rmse_rad_s"]
    names = sorted(p.name for p in outs[0].iterdir())
    parts = ("json", "replay.safetensors", "replay.csv", "attitude.safetensors", "attitude.csv")
    assert names == sorted(f"{SITL}.{s}" for s in parts)
    for n in names:
        assert (outs[0] / n).read_bytes() == (outs[1] / n).read_bytes(), n


def test_attitude_source_without_ground_truth(ingested_samples: Path, tmp_path: Path) -> None:
    real = "px4_real_flight_stabilized"
    cfg = _cfg([real]).model_copy(update={"replay": _cfg([]).replay.model_copy(
        update={"enabled": False})})  # fmt: skip
    with pytest.raises(LogError, match=f"^{real}: no ground truth for the attitude RMSE"):
        run(cfg, Paths(real_dir=ingested_samples, models_dir=tmp_path), _quiet)
    assert not (tmp_path / "effectiveness").exists()


def test_attitude_sources_must_be_sources() -> None:
    with pytest.raises(ValueError, match="not in sources"):
        TrainRealConfig.model_validate({"sources": ["a"], "attitude_sources": ["b"]})
