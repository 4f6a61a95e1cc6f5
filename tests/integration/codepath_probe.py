"""Small but real stage work, run in a child process under the code-path settings of its
environment (tests/integration/test_code_paths.py): a closed-loop simulation (numba's
rigid-body and strapdown kernels, a PD controller), and unless ``--sim-only`` a short
``generate`` (the iLQR MPC in the loop), a 3-iteration ``train`` and the PPO policy
network's forward pass.

Usage: ``python codepath_probe.py WORKDIR OUT.json [--sim-only]`` (WORKDIR holds
``params.yaml`` and the scenario folder it names). Writes digests and values to OUT.json.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import impc  # first: the pins (unless the environment opts out or overrides them)


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(folder).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def simulate() -> dict[str, object]:
    """Three 1 s flights from a 20° tilt under PD control: state digest and final states."""
    import numpy as np

    from impc.control.pd import PDAttitudeController
    from impc.dynamics.vehicle import VehicleParams
    from impc.sim.config import FlightSpec
    from impc.sim.scenario import Scenario
    from impc.sim.simulator import fly

    scenario = Scenario(name="tilt", duration_s=1.0, initial_euler_deg=(20, 20, 20))
    vehicle = VehicleParams()
    res = fly([FlightSpec(scenario, s) for s in range(3)], PDAttitudeController(vehicle), vehicle)
    states = np.ascontiguousarray(res.gt_state)
    h = hashlib.sha256(states.tobytes() + np.ascontiguousarray(res.estimate).tobytes())
    return {"sim": h.hexdigest(), "sim_final": states[:, -1].ravel().tolist()}


def main(work: Path, out: Path, sim_only: bool) -> None:
    import os

    import numpy as np
    import torch

    from impc.baselines.ppo import PPOTrainConfig
    from impc.baselines.ppo_env import OBS_SIZE
    from impc.baselines.ppo_store import build_policy
    from impc.stages import generate, train

    os.chdir(work)
    result: dict[str, object] = {
        "numba_cpu": [os.environ.get("NUMBA_CPU_NAME"), os.environ.get("NUMBA_CPU_FEATURES")],
        "aten": torch.backends.cpu.get_cpu_capability(),
        **simulate(),
    }
    if sim_only:
        out.write_text(json.dumps(result), encoding="utf-8")
        return
    params = work / "params.yaml"
    gcfg, gpaths = generate.load_config(params)
    generate.run(gcfg, gpaths)
    tcfg, tpaths = train.load_config(params)
    model = train.run(tcfg, tpaths)
    learned = json.loads((model / "learned_params.json").read_text())
    torch.manual_seed(0)
    ppo = PPOTrainConfig()
    policy = build_policy(ppo.env, ppo.net_arch, ppo.log_std_init)
    obs = np.random.default_rng(1).uniform(-3.0, 3.0, (512, OBS_SIZE)).astype(np.float32)
    with torch.no_grad():
        mean = policy.get_distribution(torch.from_numpy(obs)).distribution.mean.numpy()
    result |= {
        "generate": _digest(gpaths.sim_dir),
        "train_weights": hashlib.sha256((model / "weights.safetensors").read_bytes()).hexdigest(),
        "train_mass_kg": learned["mass_kg"],
        "train_inertia_kgm2": learned["inertia_kgm2"],
        "ppo_forward": hashlib.sha256(mean.tobytes()).hexdigest(),
        "ppo_actions": mean.astype(np.float64).ravel().tolist(),
    }
    out.write_text(json.dumps(result), encoding="utf-8")
    assert impc.__version__


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve(), "--sim-only" in sys.argv)
