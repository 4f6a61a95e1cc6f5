"""Wall time of the whole study (``dvc repro``), stage by stage, on a bare clone.

Run: ``python benchmarks/study_bench.py [--params pipeline/params.yaml] [--force]``.
Clones the committed tree into a temporary folder with nothing beside it (no ``shared/``),
copies the chosen params file over ``pipeline/params.yaml`` there, runs ``dvc repro`` and
stamps each ``Running stage`` line as it arrives: a stage's time is from its line to the
next one (or to the end), DVC's own hashing included. Prints a markdown table, headed by
the share of CPU time the hypervisor stole for other guests meanwhile (a VM's ``st``: the
figures of a run with much of it are not comparable with another's);
``--keep DIR`` keeps the whole clone (its ``dvc.lock`` holds the output hashes);
``--stages A B`` runs only those stages and what they depend on.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAGE_LINE = re.compile(r"Running stage '([^']+)'")


def _fmt(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def _cpu_times() -> tuple[int, int]:
    """(steal, total) jiffies of all CPUs from /proc/stat (0, 0 where it is absent)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def _steal(start: tuple[int, int], stop: tuple[int, int]) -> str:
    """The share of CPU time the hypervisor gave to other guests in between (``st`` of top)."""
    total = stop[1] - start[1]
    return f"{100.0 * (stop[0] - start[0]) / total:.0f} %" if total > 0 else "n/a"


def main() -> None:
    """Clone, run the study, print the per-stage table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=Path("pipeline/params.yaml"))
    ap.add_argument("--force", action="store_true", help="dvc repro -f")
    ap.add_argument("--keep", type=Path, default=None, help="keep the clone here")
    ap.add_argument("--stages", nargs="*", default=[], help="only these stages (and upstream)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="impc-study-"))
    repo = tmp / "impc-pipeline"
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(REPO), str(repo)], check=True)
    shutil.copy(REPO / args.params, repo / "pipeline" / "params.yaml")
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PYTHONPATH": str(repo), "MPLBACKEND": "Agg"}
    cmd = ["dvc", "repro", *(["-f"] if args.force else []), *args.stages]
    load0 = os.getloadavg()
    marks: list[tuple[str, float]] = []
    cpu0 = _cpu_times()
    t0 = time.perf_counter()
    with subprocess.Popen(cmd, cwd=repo, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True) as proc:  # fmt: skip
        assert proc.stdout is not None
        for line in proc.stdout:
            if m := STAGE_LINE.search(line):
                marks.append((m.group(1), time.perf_counter() - t0))
                print(f"[{_fmt(marks[-1][1])}] {line.rstrip()}", file=sys.stderr)
        rc = proc.wait()
    total = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"dvc repro failed with exit code {rc} (clone kept in {repo})")
    print(
        f"# study_bench {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
        f"{platform.machine()} {os.cpu_count()} cpus, load before {load0[0]:.2f}, "
        f"after {os.getloadavg()[0]:.2f}, CPU steal {_steal(cpu0, _cpu_times())}; "
        f"params {args.params}; {' '.join(cmd)} on a bare clone"
    )
    print("| stage | wall |")
    print("|---|---|")
    if marks:
        print(f"| (dvc start-up, before the first stage) | {_fmt(marks[0][1])} |")
    for i, (stage, start) in enumerate(marks):
        end = marks[i + 1][1] if i + 1 < len(marks) else total
        print(f"| {stage} | {_fmt(end - start)} |")
    print(f"| **whole study** | **{_fmt(total)}** |")
    if args.keep is not None:
        shutil.move(str(repo), str(args.keep))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
