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
     ["ingest", "--help"], ["simulate", "--help"], ["inspect", "--help"]],
)  # fmt: skip
def test_help_imports_nothing_heavy(args: list[str]) -> None:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY), *args],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout.splitlines()  # fmt: skip
    assert out[-1] == "", f"{args} imported {out[-1]}"


def test_command_help_lists_its_config_keys() -> None:
    from typer.testing import CliRunner

    from impc.cli import app

    out = CliRunner().invoke(app, ["train", "--help"]).output
    assert "section 'train' of --params" in out
    assert "trainer.lr_params (default 0.05)" in out
    assert "section 'train_rounds'" in out
    assert "section 'eval'" not in out


def test_a_command_that_runs_still_imports_its_stage() -> None:
    """The probe above would pass vacuously if no command could import torch at all."""
    code = "import sys; import impc.stages.train; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()  # fmt: skip
    assert out == "True"
