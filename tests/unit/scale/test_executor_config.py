"""The ``executor`` section: defaults to local, one-line errors, no Ray on the local path,
an unreachable head is a one-line error within the timeout."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from impc.errors import ConfigError, ImpcError
from impc.scale.config import ExecutorConfig
from impc.stages.sections import load_executor


def _params(tmp_path: Path, data: dict[str, object]) -> Path:
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_absent_section_is_local_and_a_ray_section_is_read(tmp_path: Path) -> None:
    assert load_executor(_params(tmp_path, {"paths": {}})).kind == "local"
    section = {"kind": "ray", "address": "ray://head:10001", "num_cpus": 2, "max_retries": 1}
    cfg = load_executor(_params(tmp_path, {"executor": section}))
    assert (cfg.kind, cfg.address, cfg.num_cpus) == ("ray", "ray://head:10001", 2.0)
    assert cfg.max_retries == 1
    assert load_executor(_params(tmp_path, {"executor": {"address": None}})).address is None


@pytest.mark.parametrize(
    ("section", "needle"),
    [
        ({"kind": "dask"}, "executor.kind"),
        ({"address": "head"}, "executor.address"),
        ({"num_cpus": 0}, "executor.num_cpus"),
        ({"nodes": 3}, "unknown config key 'executor.nodes'"),
        ({"kind": "processes", "workers": 0}, "executor.workers"),
    ],
)
def test_bad_executor_is_a_one_line_config_error(
    tmp_path: Path, section: dict[str, object], needle: str
) -> None:
    with pytest.raises(ConfigError) as err:
        load_executor(_params(tmp_path, {"executor": section}))
    assert needle in str(err.value)
    assert "params.yaml" in str(err.value)
    assert "\n" not in str(err.value)


def test_the_local_path_never_imports_ray(tmp_path: Path) -> None:
    code = (
        "import sys\n"
        "from impc.stages import generate, eval, eval_rotorpy, train_rounds\n"
        "from impc.scale.executor import open_executor\n"
        "from impc.scale.config import ExecutorConfig\n"
        "with open_executor(ExecutorConfig()) as ex:\n"
        "    assert list(ex.map(abs, [-1, 2])) == [1, 2]\n"
        "print('ray' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_an_unreachable_head_is_a_one_line_error_not_a_hang() -> None:
    pytest.importorskip("ray")
    from impc.scale.ray_executor import RayExecutor

    port = _closed_port()
    t0 = time.monotonic()
    with pytest.raises(ImpcError) as err:
        RayExecutor(ExecutorConfig(kind="ray", address=f"127.0.0.1:{port}", connect_timeout_s=2))
    assert time.monotonic() - t0 < 10
    msg = str(err.value)
    assert f"127.0.0.1:{port}: Ray head unreachable" in msg
    assert "\n" not in msg


def test_a_silent_head_times_out_within_connect_timeout() -> None:
    pytest.importorskip("ray")
    from impc.scale.ray_executor import probe

    # a listening socket that never accepts still completes the TCP handshake; a TEST-NET-1
    # address (RFC 5737, never routed) does not: the probe must give up after the timeout.
    t0 = time.monotonic()
    with pytest.raises(ImpcError, match=r"192\.0\.2\.1:6379: Ray head unreachable"):
        probe("192.0.2.1:6379", 1.0)
    assert time.monotonic() - t0 < 5
