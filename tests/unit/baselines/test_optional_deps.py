"""gymnasium and stable-baselines3 are the baselines' alone: the other learning packages and
the evaluation import without them."""

from __future__ import annotations

import subprocess
import sys

OPTIONAL = ("gymnasium", "stable_baselines3")
PROBE = """
import importlib
import pkgutil
import sys
for pkg in ("impc.imperative", "impc.reallog", "impc.evaluation"):
    for mod in pkgutil.iter_modules(importlib.import_module(pkg).__path__, pkg + "."):
        importlib.import_module(mod.name)
print(",".join(sorted(m for m in {optional} if m in sys.modules)))
"""


def test_learning_and_evaluation_import_without_the_baselines_deps() -> None:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(optional=OPTIONAL)],
        capture_output=True, text=True, timeout=300, check=True,
    ).stdout.splitlines()  # fmt: skip
    assert out[-1] == "", f"imported {out[-1]}"


def test_the_baselines_do_import_them() -> None:
    """The probe can see them: importing the PPO module loads both."""
    probe = "import sys, impc.baselines.ppo; print(all(m in sys.modules for m in {optional}))"
    out = subprocess.run(
        [sys.executable, "-c", probe.format(optional=OPTIONAL)],
        capture_output=True, text=True, timeout=300, check=True,
    ).stdout.splitlines()  # fmt: skip
    assert out[-1] == "True"
