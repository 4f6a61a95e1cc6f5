"""Wall time of the command line as a user runs it, beside the import of its readers (floors).

Run: ``python benchmarks/cli_bench.py [--repeats N]``. Each command is a fresh process
(interpreter start included), timed ``N`` times; the median is printed beside the floor
measured in the same run: ``python -c "import pyulog"`` for ``inspect`` / ``ingest`` of a
ULog, ``python -c "import rosbags.rosbag2"`` for the container, ``python -c "import typer"``
for ``--help``. Goals (issue "Runs anywhere", 2 idle cores): ``--help`` <= 0.5 s,
``inspect`` of the SITL ULog <= 1.5 s, single-file ``ingest`` of the 3.9 MB ULog <= 2 s.

The console script is the one next to this interpreter (``<prefix>/bin/impc-pipeline``),
not a shell shim in front of it (pyenv's adds about 0.1 s of bash to every call).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "datasets" / "samples"
SITL = SAMPLES / "px4_sitl_mission_groundtruth.ulg"
REAL = SAMPLES / "px4_real_flight_stabilized.ulg"
GOALS_S = {"--help": 0.5, "inspect SITL ULog": 1.5, "ingest 3.9 MB ULog": 2.0}


def _cli() -> list[str]:
    script = Path(sys.executable).parent / "impc-pipeline"
    if script.is_file():
        return [str(script)]
    found = shutil.which("impc-pipeline")
    if found is None:
        raise SystemExit("impc-pipeline is not installed (pip install -e .)")
    return [found]


def _median_s(cmd: list[str], repeats: int, cwd: Path) -> float:
    times = []
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)  # fmt: skip
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    """Time every command and its floor in one run; print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    cli, py = _cli(), sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "flight"
        rows = [
            ("--help", [*cli, "--help"], [py, "-c", "import typer"]),
            ("train --help", [*cli, "train", "--help"], [py, "-c", "import typer"]),
            ("version", [*cli, "version"], [py, "-c", "import typer"]),
            ("inspect SITL ULog", [*cli, "inspect", str(SITL)], [py, "-c", "import pyulog"]),
            ("ingest 3.9 MB ULog",
             [*cli, "ingest", str(REAL), "--kind", "ulog", "--out", str(out), "--select", "in_air"],
             [py, "-c", "import pyulog, rosbags.rosbag2"]),
        ]  # fmt: skip
        measured = [(name, _median_s(c, args.repeats, REPO), _median_s(f, args.repeats, REPO))
                    for name, c, f in rows]  # fmt: skip
    load = os.getloadavg()[0]
    print(f"# cli_bench {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.machine()}, {os.cpu_count()} cpus, load {load:.2f}, python "
          f"{platform.python_version()}, median of {args.repeats} fresh processes")  # fmt: skip
    print("| command | wall s | floor s | floor | ratio | goal s |")
    print("|---|---|---|---|---|---|")
    floors = {r[0]: " ".join(r[2][1:]) for r in rows}
    for name, ours, floor in measured:
        goal = GOALS_S.get(name)
        mark = "" if goal is None else f"{goal:.1f} ({'met' if ours <= goal else 'MISSED'})"
        print(f"| `{name}` | {ours:.3f} | {floor:.3f} | `{floors[name]}` | "
              f"{ours / floor:.1f}x | {mark} |")  # fmt: skip


if __name__ == "__main__":
    main()
