"""``--help``, ``<cmd> --help`` and ``version`` start without torch, numba or the simulator."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("torch", "numba", "impc.sim.simulator", "impc.control.mpc", "rotorpy")
PROBE = """
import sys
from typer.testing import CliRunner
from impc.cli import app
res = CliRunner().invoke(app, sys.argv[1:])
assert res.exit_code == 0, res.output
print(repr(res.output[:80]))
print(",".join(sorted(m for m in {heavy} if m in sys.modules)))
"""


@pytest.mark.parametrize(
    "args",
    [["--help"], ["version"], ["train", "--help"], ["eval", "--help"], ["generate", "--help"],
     ["ingest", "--help"], ["simulate", "--help"], ["inspect", "--help"],
     ["train-rounds", "--help"], ["train-real", "--help"], ["train-ppo", "--help"],
     ["eval-rotorpy", "--help"], ["report-rotorpy", "--help"]],
)  # fmt: skip
def test_help_imports_nothing_heavy(args: list[str]) -> None:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY), *args],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout.splitlines()  # fmt: skip
    assert out[-1] == "", f"{args} imported {out[-1]}"


@pytest.mark.parametrize(
    ("command", "section", "key"),
    [("train", "train", "trainer.lr_params (default 0.05)"),
     ("train-rounds", "train_rounds", "rounds.rounds (required)"),
     ("train-real", "train_real", "replay.iterations (default 150)"),
     ("train-ppo", "train_ppo", "total_timesteps"),
     ("eval", "eval", "seeds_per_cell (default 10)"),
     ("eval-rotorpy", "eval_rotorpy", "dryden.altitude_m (default 10.0)"),
     ("generate", "generate", "noise.control_noise_std (default 0.0001)"),
     ("ingest", "ingest", "quality.gap_factor")],
)  # fmt: skip
def test_command_help_lists_its_config_keys(command: str, section: str, key: str) -> None:
    """Command, params section and stage share one name: each help lists its own section."""
    from typer.testing import CliRunner

    from impc.cli import app

    out = CliRunner().invoke(app, [command, "--help"]).output
    assert f"section {section!r} of --params" in out
    assert key in out
    assert out.count("Config keys (section") == 1


@pytest.mark.parametrize(
    ("args", "command"),
    [(["train", "--variant", "ppo"], "train-ppo"),
     (["train", "--variant", "effectiveness"], "train-real"),
     (["train", "--rounds"], "train-rounds"),
     (["eval", "--plant", "rotorpy"], "eval-rotorpy"),
     (["eval", "--compare"], "report-rotorpy")],
)  # fmt: skip
def test_a_removed_flag_names_the_command_that_replaced_it(args: list[str], command: str) -> None:
    from typer.testing import CliRunner

    from impc.cli import app

    res = CliRunner().invoke(app, [*args, "--params", "does-not-exist.yaml"])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    assert f"impc-pipeline {command}" in lines[0]


def test_a_command_that_runs_still_imports_its_stage() -> None:
    """The probe above would pass vacuously if no command could import torch at all."""
    code = "import sys; import impc.stages.train; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()  # fmt: skip
    assert out == "True"
