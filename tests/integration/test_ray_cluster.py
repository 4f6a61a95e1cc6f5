"""A real two-node Ray cluster on this machine: the smoke generate and eval flown on it by
address give the local bytes; a worker killed mid-run is retried to the same bytes, or with
no retries left the run fails in one line and leaves the previous outputs intact.

The cluster (a head and a second node, one CPU each, separate ``ray start`` processes with
their own temp dirs under the test's tmp path) is shared by the module and stopped by the
pids it started: nothing else on the machine is touched. Scenarios are the pipeline's with
their 5 s cut to 1 s (the smoke graph on a budget these two cores can fly three times).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil
import pytest
import yaml

import impc
from impc.errors import ImpcError
from impc.stages import generate

pytest.importorskip("ray")
pytestmark = pytest.mark.slow

ROOT = Path(impc.__file__).resolve().parent.parent
# A loopback-only cluster: no token (Ray 2.60 would otherwise share ~/.ray/auth_token with
# whatever else on the machine made one).
RAY_ENV = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
ENV = {**os.environ, "PYTHONPATH": str(ROOT), **RAY_ENV}


@dataclass
class Cluster:
    """The head's address and the ``ray start --block`` processes of both nodes."""

    address: str
    nodes: list[subprocess.Popen[bytes]]
    temp_dirs: list[Path]

    def processes(self) -> list[psutil.Process]:
        """Every process the two nodes started (GCS, raylets, workers, agents)."""
        out: list[psutil.Process] = []
        for p in self.nodes:
            with contextlib.suppress(psutil.NoSuchProcess):
                out += psutil.Process(p.pid).children(recursive=True)
        return out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as fh:
        return subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=ENV)


def _wait_started(p: subprocess.Popen[bytes], log: Path, timeout_s: float = 180.0) -> None:
    t0 = time.monotonic()
    while "Ray runtime started" not in log.read_text(errors="replace"):
        if p.poll() is not None or time.monotonic() - t0 > timeout_s:
            raise RuntimeError(f"ray start failed: {log.read_text(errors='replace')[-2000:]}")
        time.sleep(0.5)


def _stop(cluster: Cluster) -> None:
    for p in reversed(cluster.nodes):  # the second node first, then the head
        kids = psutil.Process(p.pid).children(recursive=True) if p.poll() is None else []
        p.send_signal(signal.SIGTERM)  # `ray start --block` stops what it started
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        _, alive = psutil.wait_procs(kids, timeout=20)
        for k in alive:  # by pid: only processes this node started
            k.kill()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    with pytest.MonkeyPatch.context() as mp:  # the in-process driver of the fault tests
        for k, v in RAY_ENV.items():
            mp.setenv(k, v)
        yield from _cluster(tmp_path_factory)


def _cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    base = tmp_path_factory.mktemp("ray")
    port = _free_port()
    common = ["--num-cpus", "1", "--disable-usage-stats", "--object-store-memory",
              str(100 * 2**20), "--node-ip-address", "127.0.0.1", "--block"]  # fmt: skip
    head_dir, node_dir = base / "head", base / "node"
    c = Cluster(f"127.0.0.1:{port}", [], [head_dir, node_dir])
    try:
        head = _start(["ray", "start", "--head", "--port", str(port), "--temp-dir",
                       str(head_dir), "--include-dashboard", "false", *common],
                      base / "head.log")  # fmt: skip
        c.nodes.append(head)
        _wait_started(head, base / "head.log")
        node = _start(["ray", "start", "--address", c.address, "--temp-dir", str(node_dir),
                       *common], base / "node.log")  # fmt: skip
        c.nodes.append(node)
        _wait_started(node, base / "node.log")
        yield c
    finally:
        _stop(c)
    assert not [p for p in c.processes() if p.is_running()]


def _short_scenarios(dst: Path) -> None:
    dst.mkdir()
    for f in sorted((ROOT / "pipeline" / "scenarios").glob("*.yaml")):
        text = re.sub(r"^duration_s: 5\.0$", "duration_s: 1.0", f.read_text(), flags=re.M)
        (dst / f.name).write_text(text)


def _params(work: Path, tag: str, executor: dict[str, Any]) -> Path:
    data = yaml.safe_load((ROOT / "pipeline" / "params-smoke.yaml").read_text())
    data["paths"] |= {"scenarios_dir": "scenarios", "sim_dir": f"sim_{tag}",
                      "models_dir": "models", "reports_dir": f"reports_{tag}"}  # fmt: skip
    data["paths"]["vehicle_file"] = str(ROOT / data["paths"]["vehicle_file"])  # run from work/
    data["generate"]["batch_size"] = 2  # 5 flights: 3 shards
    data["eval"] |= {"variants": ["imu_mpc"], "seeds_per_cell": 1, "batch_size": 3}  # 3 shards
    data["executor"] = executor
    p = work / f"params_{tag}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _cli(work: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "impc.cli", *args]
    return subprocess.run(cmd, cwd=work, env=ENV, capture_output=True, text=True, timeout=400)


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A scratch copy with the local (default executor) smoke generate and eval run in it."""
    w = tmp_path_factory.mktemp("work")
    _short_scenarios(w / "scenarios")
    local = _params(w, "local", {"kind": "local"})
    for stage in ("generate", "eval"):
        done = _cli(w, stage, "--params", str(local))
        assert done.returncode == 0, done.stderr[-2000:]
    return w


def test_smoke_generate_and_eval_on_the_cluster_are_the_local_bytes(
    cluster: Cluster, work: Path
) -> None:
    ray_params = _params(work, "ray", {"kind": "ray", "address": cluster.address})
    for stage in ("generate", "eval"):
        done = _cli(work, stage, "--params", str(ray_params))
        assert done.returncode == 0, done.stderr[-2000:]
    sim_local, sim_ray = _hashes(work / "sim_local"), _hashes(work / "sim_ray")
    assert len(sim_local) == 5 * 2 + 1  # 5 flights (MCAP + metadata) and the index
    assert sim_ray == sim_local
    rep_local, rep_ray = _hashes(work / "reports_local"), _hashes(work / "reports_ray")
    assert "flights.csv" in rep_local
    assert rep_ray == rep_local
    # both nodes ran shards: each node's own session logs hold worker output
    for d in cluster.temp_dirs:
        assert list(d.glob("session_*/logs/worker-*")), f"no worker ran on {d.name}"


def _kill_one_worker(cluster: Cluster, killed: list[int], stop: threading.Event) -> None:
    while not stop.is_set():
        for p in cluster.processes():
            try:
                cmd = p.cmdline()
            except psutil.Error:
                continue
            if cmd and cmd[0].startswith("ray::_call"):  # a worker running a shard
                os.kill(p.pid, signal.SIGKILL)
                killed.append(p.pid)
                return
        time.sleep(0.05)


def _generate_with_a_kill(
    cluster: Cluster, work: Path, tag: str, retries: int
) -> tuple[list[int], ImpcError | None]:
    params = _params(work, tag, {"kind": "ray", "address": cluster.address,
                                 "max_retries": retries})  # fmt: skip
    cfg, paths = generate.load_config(params)
    paths = paths.model_copy(update={"sim_dir": work / paths.sim_dir,
                                     "scenarios_dir": work / paths.scenarios_dir})  # fmt: skip
    killed: list[int] = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_one_worker, args=(cluster, killed, stop))
    killer.start()
    err = None
    try:
        generate.run(cfg, paths)
    except ImpcError as exc:
        err = exc
    finally:
        stop.set()
        killer.join()
    return killed, err


def test_a_worker_killed_mid_run_is_retried_to_the_same_bytes(cluster: Cluster, work: Path) -> None:
    killed, err = _generate_with_a_kill(cluster, work, "retry", retries=3)
    assert len(killed) == 1
    assert err is None
    assert _hashes(work / "sim_retry") == _hashes(work / "sim_local")


def test_a_worker_killed_without_retries_fails_in_one_line_and_keeps_the_outputs(
    cluster: Cluster, work: Path
) -> None:
    shutil.copytree(work / "sim_local", work / "sim_noretry")
    before = _hashes(work / "sim_noretry")
    killed, err = _generate_with_a_kill(cluster, work, "noretry", retries=0)
    assert len(killed) == 1
    assert err is not None
    assert "lost after 0 retries" in str(err)
    assert "\n" not in str(err)
    assert _hashes(work / "sim_noretry") == before  # the previous outputs, untouched
    assert not list(work.glob(".sim_noretry.tmp-*"))  # and no half-written sibling


def test_an_unreachable_head_is_a_one_line_cli_error(tmp_path: Path) -> None:
    _short_scenarios(tmp_path / "scenarios")
    port = _free_port()  # nothing listens there
    params = _params(tmp_path, "dead", {"kind": "ray", "address": f"127.0.0.1:{port}",
                                        "connect_timeout_s": 3})  # fmt: skip
    t0 = time.monotonic()
    done = _cli(tmp_path, "generate", "--params", str(params))
    assert time.monotonic() - t0 < 60
    assert done.returncode == 1
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1
    assert f"127.0.0.1:{port}: Ray head unreachable" in lines[0]
    assert not (tmp_path / "sim_dead").exists()
