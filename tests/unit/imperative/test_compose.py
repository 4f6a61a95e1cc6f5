"""When iMPC's run is the union of mpc_plus's and imu_plus's (impc.imperative.compose)."""

from __future__ import annotations

from pathlib import Path

import pytest

from impc.imperative.compose import assemble, half_config, not_separable
from impc.imperative.config import TrainerConfig


def test_only_the_decoupled_objective_without_consistency_is_separable() -> None:
    base = TrainerConfig(variant="impc")
    assert not_separable(base) is None
    cases = {
        "impc_coupling": ("joint", "impc_coupling joint"),
        "consistency_weight": (0.1, "consistency_weight > 0"),
        "steps_per_batch": (512, "steps_per_batch > 0"),
        "supervised_weight": (0.5, "supervised_weight != 1"),
    }
    for key, (value, reason) in cases.items():
        why = not_separable(base.model_copy(update={key: value}))
        assert why is not None, key
        assert why.startswith(reason), (key, why)
    assert not_separable(TrainerConfig(variant="mpc_plus")) is not None


def test_half_config_changes_the_variant_alone() -> None:
    cfg = TrainerConfig(variant="impc", lr_network=0.003, iterations=7)
    half = half_config(cfg, "imu_plus")
    assert half.variant == "imu_plus"
    assert {**half.model_dump(), "variant": "impc"} == cfg.model_dump()


def test_missing_or_foreign_halves_are_refused_with_a_reason(tmp_path: Path) -> None:
    cfg = TrainerConfig(variant="impc")
    halves = {"mpc_plus": tmp_path / "m", "imu_plus": tmp_path / "i"}
    keys = {"mpc_plus": "a", "imu_plus": "b"}
    state, why = assemble(cfg, halves, keys)
    assert state is None
    assert why.startswith("no readable mpc_plus checkpoint")
    halves["mpc_plus"].mkdir()
    (halves["mpc_plus"] / "checkpoint.pt").write_bytes(b"not a checkpoint")
    state, why = assemble(cfg, halves, keys)
    assert state is None
    assert "no readable mpc_plus" in why
    state, why = assemble(cfg.model_copy(update={"consistency_weight": 1.0}), halves, keys)
    assert state is None
    assert why.startswith("consistency_weight")


@pytest.mark.parametrize("variant", ["mpc_plus", "imu_plus"])
def test_a_half_is_never_assembled(variant: str, tmp_path: Path) -> None:
    state, why = assemble(TrainerConfig(variant=variant), {}, {})
    assert state is None
    assert why == f"variant {variant} is not impc"
