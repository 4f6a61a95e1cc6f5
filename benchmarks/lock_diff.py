"""Compare the output hashes of two studies' ``dvc.lock`` files, output path by output path.

A refactor that must not change behaviour (issue 17) is checked by running ``dvc repro -f``
before and after it and comparing the outputs, not the dependencies (whose hashes move with
every edited file). Outputs are matched by path, so renamed stages compare like with like::

    python benchmarks/lock_diff.py before/dvc.lock after/dvc.lock

Exit code 0 when every output path of the first lock has the same hash in the second.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml


def outputs(lock: Path, only: list[str] | None = None) -> dict[str, str]:
    """Output path → md5 (``.dir`` for folders) over every stage of ``lock`` (or ``only``)."""
    stages = yaml.safe_load(lock.read_text(encoding="utf-8"))["stages"]
    return {
        out["path"]: out["md5"]
        for name, stage in stages.items()
        if not only or name in only
        for out in stage.get("outs", [])
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--stages", nargs="*", default=[], help="compare only these stages' outputs")
    args = ap.parse_args()
    before, after = outputs(args.before, args.stages), outputs(args.after, args.stages)
    differ = 0
    for path, md5 in sorted(before.items()):
        now = after.get(path)
        same = now == md5
        differ += not same
        print(f"{'same' if same else 'DIFFERS':8s} {path}  {md5}  {now or '(missing)'}")
    for path in sorted(set(after) - set(before)):
        print(f"{'new':8s} {path}  {after[path]}")
    print(f"{len(before) - differ} of {len(before)} outputs identical")
    return 0 if differ == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
