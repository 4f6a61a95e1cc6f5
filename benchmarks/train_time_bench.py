"""Training time: PPO (on the simulator) vs iMPC (offline from logs), same machine, same run.

The paper reports PPO needing 221 % more training time than iMPC. Here both are trained on
their pipeline defaults (``pipeline/params.yaml``: section ``train_ppo``, and section ``train``
with ``--variant impc`` on the flights in ``paths.sim_dir/train``, which must exist: run
``impc-pipeline generate`` first); printed: wall time, environment steps (PPO) or logged
steps (iMPC), the time each needed to reach its final performance, and the ratio.

Run: ``python benchmarks/train_time_bench.py [--params pipeline/params.yaml]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import tempfile
import time
from pathlib import Path

from impc.stages import train, train_ppo


def main() -> None:
    """Train both and print the comparison."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--params", type=Path, default=Path("pipeline/params.yaml"))
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; date {dt.date.today().isoformat()}")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        cfg, paths = train.load_config(args.params, [], "impc", None)
        paths = paths.model_copy(update={"models_dir": Path(tmp)})
        t0 = time.perf_counter()
        train.run(cfg, paths)
        impc_s = time.perf_counter() - t0
        pcfg, ppaths = train_ppo.load_config(args.params)
        ppaths = ppaths.model_copy(update={"models_dir": Path(tmp)})
        res = train_ppo.run(pcfg, ppaths, progress=False)
    print(f"iMPC  : {impc_s:8.1f} s ({cfg.trainer.iterations} iterations over the logged steps)")
    print(f"PPO   : {res.wall_s:8.1f} s, {res.env_steps} env steps; reached its final reward "
          f"after {res.wall_s_to_final:.1f} s / {res.steps_to_final} env steps")  # fmt: skip
    print(f"ratio PPO / iMPC (whole runs)        : {res.wall_s / impc_s:.2f}x")
    print(f"ratio PPO-to-final / iMPC (whole run): {res.wall_s_to_final / impc_s:.2f}x")
    print("paper: PPO needs 221 % more training time than iMPC (ratio 3.21x)")


if __name__ == "__main__":
    main()
