"""The flying stages under ``executor.kind: local`` and ``processes``, timed in one run.

Run: ``python benchmarks/executor_bench.py --study DIR [--stages eval_rotorpy eval ...]``
where DIR is a clone whose study has run (``study_bench.py --keep DIR``: its trained
models are the inputs). For each stage, the stage's command runs twice back to back, once
per executor, with its outputs in a scratch folder (``paths`` pointed there; the inputs are
the study's); prints wall time, the ratio processes / local, and whether every output file
is the same bytes under both. Headed by the CPU steal meanwhile (see ``study_bench.py``).
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

COMMANDS = {  # stage: (CLI command, the paths key its outputs go under)
    "generate": (["generate"], "sim_dir"),
    "eval": (["eval"], "reports_dir"),
    "eval_rotorpy": (["eval-rotorpy"], "rotorpy_dir"),
    "train_rounds": (["train-rounds"], "models_dir"),
    "eval_twin": (["eval-twin", "--twin", "{models}/twin/px4_real_flight_stabilized"], "twin_dir"),
}


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _steal_jiffies() -> tuple[int, int]:
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    return fields[7], sum(fields[:8])


def _run(study: Path, scratch: Path, stage: str, kind: str) -> tuple[float, Path]:
    params = yaml.safe_load((study / "pipeline" / "params.yaml").read_text())
    cmd, out_key = COMMANDS[stage]
    models = str((study / params["paths"]["models_dir"]).resolve())
    out = scratch / f"{stage}_{kind}"
    for key, rel in params["paths"].items():
        params["paths"][key] = str((study / rel).resolve())
    params["paths"][out_key] = str(out)
    if out_key == "models_dir":  # train_rounds reads no model: only its output lands there
        out.mkdir(parents=True)
    params["executor"] |= {"kind": kind, "workers": 2}
    p = scratch / f"params_{stage}_{kind}.yaml"
    p.write_text(yaml.safe_dump(params, sort_keys=False))
    argv = [sys.executable, "-m", "impc.cli", *(c.format(models=models) for c in cmd)]
    env = {**os.environ, "PYTHONPATH": str(study)}
    t0 = time.perf_counter()
    subprocess.run([*argv, "--params", str(p)], cwd=study, env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - t0, out


def main() -> None:
    """Time each stage under both executors; print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, required=True, help="a clone whose study has run")
    ap.add_argument("--stages", nargs="*", default=list(COMMANDS), choices=list(COMMANDS))
    args = ap.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="impc-executor-"))
    s0 = _steal_jiffies()
    rows = []
    for stage in args.stages:
        t_local, out_local = _run(args.study, scratch, stage, "local")
        t_procs, out_procs = _run(args.study, scratch, stage, "processes")
        same = _hashes(out_local) == _hashes(out_procs)
        rows.append(f"| {stage} | {t_local:.1f} s | {t_procs:.1f} s | "
                    f"{t_procs / t_local:.2f} | {'yes' if same else '**no**'} |")  # fmt: skip
    s1 = _steal_jiffies()
    steal = 100.0 * (s1[0] - s0[0]) / max(1, s1[1] - s0[1])
    print(f"# executor_bench: {platform.machine()}, {os.cpu_count()} CPUs, "
          f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"CPU steal {steal:.0f} %\n")  # fmt: skip
    print("| stage | local | processes (2 workers) | ratio | same bytes |")
    print("|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
