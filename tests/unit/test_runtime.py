"""Code-path pins (impc/runtime.py): set before numpy/torch/numba load, the user's choice wins."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from impc import runtime

ROOT = Path(__file__).resolve().parents[2]

_PROBE = """
import json, os, sys
import impc
from impc import runtime
import numpy, torch
from numba.core import config
print(json.dumps({
    "late": runtime.late_imports(),
    "env": {k: os.environ.get(k) for k in runtime.PINS},
    "aten": torch.backends.cpu.get_cpu_capability(),
    "threads": torch.get_num_threads(),
    "numba": [config.CPU_NAME, config.CPU_FEATURES],
}))
"""


def _probe(**env: str) -> dict[str, object]:
    base = {k: v for k, v in os.environ.items() if k not in runtime.PINS}
    base.pop(runtime.OPT_OUT_VAR, None)
    env = {**base, "PYTHONPATH": str(ROOT), **env}
    res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, timeout=120, check=True)  # fmt: skip
    out: dict[str, object] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def test_import_impc_pins_every_library_before_it_loads() -> None:
    got = _probe()
    assert got["late"] == []
    assert got["env"] == runtime.PINS
    assert got["aten"] == "AVX2"
    assert got["threads"] == runtime.PINNED_THREADS
    assert got["numba"] == ["x86-64-v3", ""]  # no host features added to the name


def test_user_settings_win_and_the_opt_out_pins_nothing() -> None:
    got = _probe(ATEN_CPU_CAPABILITY="default", NUMBA_CPU_NAME="generic")
    assert got["aten"] == "DEFAULT"
    assert got["numba"] == ["generic", ""]
    env = got["env"]
    assert isinstance(env, dict)
    assert env["MKL_CBWR"] == runtime.PINS["MKL_CBWR"]
    off = _probe(**{runtime.OPT_OUT_VAR: "0"})
    assert off["env"] == dict.fromkeys(runtime.PINS)
    assert off["numba"][0] != "x86-64-v3"  # type: ignore[index]


def test_pin_code_paths_reports_only_what_it_wrote(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in runtime.PINS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    monkeypatch.delenv(runtime.OPT_OUT_VAR, raising=False)
    written = runtime.pin_code_paths()
    assert "OMP_NUM_THREADS" not in written
    assert os.environ["OMP_NUM_THREADS"] == "7"
    assert written == {k: v for k, v in runtime.PINS.items() if k != "OMP_NUM_THREADS"}
    assert runtime.pin_code_paths() == {}
