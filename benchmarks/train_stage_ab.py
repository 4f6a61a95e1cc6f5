"""One ``train`` stage, this tree against a baseline tree, interleaved in one run (issue 18).

Each repetition runs ``impc-pipeline train --variant V --params P`` once from the baseline
checkout and once from this one (``PYTHONPATH`` picks the tree, models written to
``<out>/<who>/``), and prints wall and CPU seconds (user + sys of the child) with the load
average before each run, then the ratios of the medians. With ``--reference DIR`` it also
compares every file of each output folder (sha256) with ``DIR`` (e.g. a kept study's
``datasets/models/impc``); ``checkpoint.pt`` is left out (pickled optimiser state).

The machine is shared: compare the two trees only within one run.

Run: ``python benchmarks/train_stage_ab.py --baseline /work/main --params /tmp/p.yaml
--out /tmp/ab [--variant impc] [--repeats 2] [--reference DIR]`` (``params.paths.models_dir``
is replaced per tree).
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parents[1]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run(tree: Path, params: Path, variant: str) -> tuple[float, float]:
    """(wall s, child CPU s) of one stage run from ``tree``."""
    env = os.environ | {"PYTHONPATH": str(tree), "OMP_WAIT_POLICY": "PASSIVE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "impc.cli", "train", "--variant", variant, "--params", str(params)]
    subprocess.run(cmd, env=env, check=True, capture_output=True, cwd=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="the other checkout")
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--variant", default="impc")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--reference", type=Path, default=None)
    a = ap.parse_args()
    base = yaml.safe_load(a.params.read_text(encoding="utf-8"))
    trees = {"baseline": a.baseline.resolve(), "ours": HERE}
    files = {}
    for who in trees:
        p = base | {"paths": base["paths"] | {"models_dir": str(a.out / who)}}
        files[who] = a.out / f"params_{who}.yaml"
        a.out.mkdir(parents=True, exist_ok=True)
        files[who].write_text(yaml.safe_dump(p, sort_keys=False), encoding="utf-8")
    print(f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC, {platform.platform()}, "
          f"{os.cpu_count()} CPUs, train@{a.variant}")  # fmt: skip
    times: dict[str, list[tuple[float, float]]] = {who: [] for who in trees}
    for r in range(a.repeats):
        for who, tree in trees.items():
            load = os.getloadavg()[0]
            wall, cpu = _run(tree, files[who], a.variant)
            times[who].append((wall, cpu))
            print(f"  {r + 1} {who:8s} wall {wall:6.1f} s  cpu {cpu:6.1f} s  load {load:.2f}")
    med = {w: [statistics.median(t[i] for t in ts) for i in (0, 1)] for w, ts in times.items()}
    print(f"median ours / baseline: wall {med['ours'][0] / med['baseline'][0]:.3f}, "
          f"cpu {med['ours'][1] / med['baseline'][1]:.3f}")  # fmt: skip
    if a.reference is not None:
        for who in trees:
            out = a.out / who / a.variant
            names = sorted(f.name for f in a.reference.iterdir() if f.name != "checkpoint.pt")
            diff = [n for n in names if not (out / n).is_file() or _sha(out / n) != _sha(
                a.reference / n)]  # fmt: skip
            print(
                f"{who}: {len(names) - len(diff)}/{len(names)} files same sha256 as "
                f"{a.reference}" + (f"; differ: {', '.join(diff)}" if diff else "")
            )
    sys.exit(0)


if __name__ == "__main__":
    main()
