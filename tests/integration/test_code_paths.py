"""Stage work forced onto other code paths than the pinned one (impc/runtime.py).

The pins make every machine of the project's class (x86-64 with AVX2/FMA) take the same
code paths; this test forces this machine onto *other* paths and shows, on small but real
stage work (tests/integration/codepath_probe.py: a closed-loop simulation, a short
generate, a 3-iteration train, the PPO policy's forward pass), which outputs do not depend
on the path at all and which do (and so need the pin), and that those agree far below
their printed precision. The numba-target case flies the simulation only: compiling the
iLQR MPC for a second target costs minutes.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from impc import runtime

ROOT = Path(__file__).resolve().parents[2]
PROBE = Path(__file__).with_name("codepath_probe.py")
pytestmark = pytest.mark.slow

SIM_ONLY = {"numba_generic"}
FORCED = {
    "pinned": {},
    "numba_generic": {"NUMBA_CPU_NAME": "generic"},  # SSE2 only: no AVX, no FMA
    "aten_default": {"ATEN_CPU_CAPABILITY": "default"},  # ATen's scalar kernels
    "numpy_baseline": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"},
}


def _bench() -> ModuleType:
    """benchmarks/pin_bench.py (its ``smoke_workdir`` writes the same small study)."""
    spec = importlib.util.spec_from_file_location("pin_bench", ROOT / "benchmarks" / "pin_bench.py")
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, object]]:
    base = tmp_path_factory.mktemp("paths")
    clean = {k: v for k, v in os.environ.items() if k not in runtime.PINS}
    clean.pop(runtime.OPT_OUT_VAR, None)
    smoke_workdir = _bench().smoke_workdir
    procs = {}
    for name, env in FORCED.items():  # all at once: each waits mostly on its imports
        work = smoke_workdir(base / name, {"iterations": 3})
        procs[name] = subprocess.Popen(
            [sys.executable, str(PROBE), str(work), str(work / "out.json")]
            + (["--sim-only"] if name in SIM_ONLY else []),
            env={**clean, "PYTHONPATH": str(ROOT), **env},
            stderr=subprocess.PIPE,
            text=True,
        )
    out = {}
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err[-2000:]
        out[name] = json.loads((base / name / "out.json").read_text())
    return out


def test_the_forced_paths_were_taken(runs: dict[str, dict[str, object]]) -> None:
    assert runs["pinned"]["numba_cpu"] == ["x86-64-v3", ""]
    assert runs["pinned"]["aten"] == "AVX2"
    assert runs["numba_generic"]["numba_cpu"] == ["generic", ""]
    assert runs["aten_default"]["aten"] == "DEFAULT"


def test_what_stays_bitwise_equal_and_what_needs_the_pin(
    runs: dict[str, dict[str, object]],
) -> None:
    pinned = runs["pinned"]
    # numba's kernels: the same bits whatever numba compiles for (no fastmath anywhere,
    # so no contraction or reordering), and numpy's SIMD dispatch does not matter either.
    for name in ("numba_generic", "numpy_baseline"):
        assert runs[name]["sim"] == pinned["sim"], name
    # generate (numba iLQR MPC, numpy, torch set-up): not changed by ATen or numpy paths.
    for name in ("aten_default", "numpy_baseline"):
        assert runs[name]["generate"] == pinned["generate"], name
    # train and the PPO network (torch): numpy's path does not matter ...
    assert runs["numpy_baseline"]["train_weights"] == pinned["train_weights"]
    assert runs["numpy_baseline"]["ppo_forward"] == pinned["ppo_forward"]
    # ... ATen's kernel set does for the PPO network: its vectorised and scalar kernels round
    # differently, so ATEN_CPU_CAPABILITY is pinned (AVX2, which every machine of the class
    # has). torch.optim.Adam's update is such a kernel too (three steps on random 3-vectors:
    # 30 of 200 runs differ between the two kernel sets, by at most 1 ulp), so the trained
    # weights may differ by rounding between them (this probe's do since the replay step runs
    # on numba: its gradients round differently from torch's RK4); the pin holds them fixed.
    aten = runs["aten_default"]
    assert aten["ppo_forward"] != pinned["ppo_forward"]
    # The differences are rounding, far below what the tables print (3 decimals).
    a, b = np.asarray(aten["ppo_actions"]), np.asarray(pinned["ppo_actions"])
    assert 0.0 < np.abs(a - b).max() < 1e-6
    for key in ("train_mass_kg", "train_inertia_kgm2"):
        x, y = np.asarray(aten[key]), np.asarray(pinned[key])
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=0.0)
