"""Corruption harness: damaged copies of real and synthetic inputs through the CLI's readers.

Every input runs in a worker subprocess under ``RLIMIT_AS`` (2 GiB address space) and a
per-input timeout, calling the functions the CLI calls:

========== ==================================================================================
reader     calls
========== ==================================================================================
ulog       ``ingest_file(kind="ulog")`` (pre-scan, pyulog, adapter, writer) + ``inspect_log``
ros1       ``ingest_file(kind="ros1")`` (rosbags) + ``inspect_log``
ros2_db3   ``ingest_file(kind="ros2")`` on a rosbag2 sqlite3 folder + ``inspect_log``
ros2_mcap  ``ingest_file(kind="ros2")`` on a rosbag2 MCAP folder + ``inspect_log``
flight     ``read_flight`` + ``read_flight_data`` + ``inspect_log`` on one of our flights
params     ``load_config`` of stages ``ingest`` and ``train_real`` on a ``params.yaml``
sources    ``load_sources`` on a ``sources.yaml``
========== ==================================================================================

Outcome of an input: ``parsed``, ``error`` (one-line :class:`~impc.errors.ImpcError`),
``traceback`` (any other exception, or a multi-line error: a bug), ``hang`` (past the
timeout: a bug), ``memory`` (``MemoryError`` under the cap: a bug) or ``crash`` (the worker
died: a bug). Corruption kinds: ``truncate``, ``flip`` (1-8 bytes), ``zero`` / ``duplicate``
/ ``delete`` (a block of 1-4096 bytes), ``length`` (a length field of the format set to a
random or extreme value) and, for YAML, ``hostile`` (alias bombs, deep nesting).

Run: ``PYTHONPATH=$PWD python tests/reliability/harness.py --per-base 300`` prints the
counts per reader and per kind (the table in ``docs/RELIABILITY.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path
from typing import Any

try:  # imported by the tests (package-relative) or run as a script (its folder on sys.path)
    from .inputs import build_bases, corrupt
except ImportError:
    from inputs import build_bases, corrupt  # type: ignore[no-redef]

REPO = Path(__file__).resolve().parents[2]
MEMORY_CAP_BYTES = 2 << 30
KINDS = ("truncate", "flip", "zero", "duplicate", "delete", "length")
BUGS = ("traceback", "hang", "memory", "crash")
#: Stages whose ``load_config`` reads the damaged ``params.yaml`` (same ``load_section`` /
#: ``read_yaml`` / ``validate`` path as every stage; the others import numba/torch kernels
#: that take 15-30 s to load).
PARAMS_STAGES = ("ingest", "train_real")


# --- worker ---------------------------------------------------------------------------------


def _calls(reader: str, path: Path, scratch: Path) -> None:
    from impc.ingest.inspect import inspect_log
    from impc.io.reader import read_flight, read_flight_data

    if reader in ("ulog", "ros1", "ros2_db3", "ros2_mcap"):
        from impc.stages.ingest import ingest_file

        kind = "ros2" if reader.startswith("ros2") else reader
        out = scratch / "out"
        shutil.rmtree(out, ignore_errors=True)
        first: BaseException | None = None
        try:
            ingest_file(path, kind, out)
        except Exception as exc:
            first = exc
        shutil.rmtree(out, ignore_errors=True)
        inspect_log(path)
        if first is not None:
            raise first
    elif reader == "flight":
        read_flight(path)
        read_flight_data(path)
        inspect_log(path)
    elif reader == "params":
        import importlib

        for stage in PARAMS_STAGES:
            importlib.import_module(f"impc.stages.{stage}").load_config(path)
    else:
        from impc.stages.ingest import load_sources

        load_sources(path)


def _classify(exc: BaseException) -> tuple[str, str]:
    from impc.errors import ImpcError

    text = str(exc)
    if isinstance(exc, MemoryError) or "MemoryError" in text:
        return "memory", f"{type(exc).__name__}: {text}"[:300]
    if isinstance(exc, ImpcError):
        return ("error" if "\n" not in text else "traceback"), text[:300]
    frame = traceback.extract_tb(exc.__traceback__)[-1]
    where = f"{Path(frame.filename).name}:{frame.lineno}"
    return "traceback", f"{type(exc).__name__}: {text[:200]} at {where}"


def worker() -> None:
    """Read ``{"reader", "path"}`` lines on stdin, answer ``{"outcome", "detail"}`` lines."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP_BYTES, MEMORY_CAP_BYTES))
    channel = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # anything the readers print goes to stderr, not into the protocol
    # under the pool's directory, which the pool removes (a killed worker cannot clean up)
    scratch = Path(tempfile.mkdtemp(prefix="worker-", dir=os.environ["IMPC_HARNESS_SCRATCH"]))
    for line in sys.stdin:
        task = json.loads(line)
        try:
            _calls(task["reader"], Path(task["path"]), scratch)
            outcome, detail = "parsed", ""
        except BaseException as exc:
            outcome, detail = _classify(exc)
        channel.write(json.dumps({"outcome": outcome, "detail": detail}) + "\n")


class Pool:
    """One worker subprocess, restarted after a hang or a crash."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.proc: subprocess.Popen[str] | None = None
        # the workers' scratch; removed when the pool is collected or at exit at the latest
        self._scratch = tempfile.TemporaryDirectory(prefix="impc-worker-")

    def _start(self) -> subprocess.Popen[str]:
        env = dict(os.environ, PYTHONPATH=str(REPO), IMPC_HARNESS_SCRATCH=self._scratch.name)
        return subprocess.Popen(
            [sys.executable, __file__, "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
        )

    def run(self, reader: str, path: Path) -> tuple[str, str]:
        """Outcome and detail of one input."""
        import selectors

        if self.proc is None or self.proc.poll() is not None:
            self.proc = self._start()
        proc = self.proc
        assert proc.stdin is not None
        assert proc.stdout is not None
        proc.stdin.write(json.dumps({"reader": reader, "path": str(path)}) + "\n")
        proc.stdin.flush()
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        ready = sel.select(self.timeout_s)
        sel.close()
        if not ready:
            self.close()
            return "hang", f"no answer in {self.timeout_s} s"
        line = proc.stdout.readline()
        if not line:
            code = proc.wait()
            self.proc = None
            return "crash", f"worker exited with {code}"
        answer = json.loads(line)
        return answer["outcome"], answer["detail"]

    def close(self) -> None:
        """Stop the worker (by its own pid)."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


# --- driver ---------------------------------------------------------------------------------


def _data_file(reader: str, path: Path, rng: random.Random) -> Path:
    """The file of a (copied) input to damage: the data file mostly, metadata.yaml sometimes."""
    if path.is_file():
        return path
    files = sorted(p for p in path.iterdir() if p.is_file())
    meta = [p for p in files if p.name == "metadata.yaml"]
    data = [p for p in files if p.name != "metadata.yaml"]
    return meta[0] if meta and rng.random() < 0.2 else data[0]


def run(per_base: int, seed: int = 0, timeout_s: float = 30.0) -> dict[str, Any]:
    """Corrupt every base input ``per_base`` times (kinds in turn) and tally the outcomes."""
    rng = random.Random(seed)
    tally: Counter[tuple[str, str, str]] = Counter()
    bugs: list[dict[str, str]] = []
    pool = Pool(timeout_s)
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="impc-harness-") as tmp:
        root = Path(tmp)
        (root / "base").mkdir()
        bases = build_bases(root / "base")
        for reader, name, base in bases:
            sound = pool.run(reader, base)[0]
            tally[(reader, "none", sound)] += 1
            kinds = KINDS + (("hostile",) if reader in ("params", "sources") else ())
            for i in range(per_base):
                kind = kinds[i % len(kinds)]
                case = root / "case"
                shutil.rmtree(case, ignore_errors=True)
                case.mkdir()
                target = case / base.name
                if base.is_dir():
                    shutil.copytree(base, target)
                else:
                    shutil.copy(base, target)
                victim = _data_file(reader, target, rng)
                victim.write_bytes(corrupt(reader, victim.read_bytes(), kind, rng))
                outcome, detail = pool.run(reader, target)
                tally[(reader, kind, outcome)] += 1
                if outcome in BUGS:
                    keep = root.parent / f"impc-bug-{reader}-{kind}-{i}"
                    shutil.rmtree(keep, ignore_errors=True)
                    shutil.copytree(case, keep)
                    bugs.append(
                        {"reader": reader, "base": name, "kind": kind, "i": str(i),
                         "outcome": outcome, "detail": detail, "kept": str(keep)}
                    )  # fmt: skip
    pool.close()
    return {"tally": tally, "bugs": bugs, "wall_s": time.perf_counter() - t_start}


def table(tally: Counter[tuple[str, str, str]]) -> str:
    """Markdown table of corrupted inputs: rows reader x kind, columns outcome."""
    cols = ("parsed", "error", *BUGS)
    rows = sorted({(r, k) for r, k, _ in tally if k != "none"})
    head = "| reader | kind | inputs | " + " | ".join(cols) + " |"
    lines = [head, "|---" * (3 + len(cols)) + "|"]
    total: Counter[str] = Counter()
    for r, k in rows:
        counts = [tally[(r, k, c)] for c in cols]
        total.update(dict(zip(cols, counts, strict=True)))
        lines.append(f"| {r} | {k} | {sum(counts)} | " + " | ".join(map(str, counts)) + " |")
    lines.append(
        f"| **all** | | **{sum(total.values())}** | "
        + " | ".join(f"**{total[c]}**" for c in cols)
        + " |"
    )
    return "\n".join(lines)


def main() -> None:
    """CLI: ``--per-base N`` (inputs per base), ``--seed``, ``--timeout-s``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--per-base", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout-s", type=float, default=30.0)
    args = ap.parse_args()
    if args.worker:
        worker()
        return
    res = run(args.per_base, args.seed, args.timeout_s)
    print(table(res["tally"]))
    sound = {r: o for r, k, o in res["tally"] if k == "none"}
    print(f"\nsound bases: {sound}")
    print(f"wall {res['wall_s']:.1f} s; load {os.getloadavg()}")
    for b in res["bugs"]:
        print(json.dumps(b))
    sys.exit(1 if res["bugs"] else 0)


if __name__ == "__main__":
    main()
