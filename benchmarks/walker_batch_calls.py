"""Benchmark: what single Pinocchio and NumPy calls cost on a replicated walker model (the floor a batched walker
control step is built from; issue 27 item 6, docs/performance.md).

    PYTHONPATH=. python benchmarks/walker_batch_calls.py [--copies 10] [--config configs/biped_hip_only.yaml]

Prints, for one call on ``copies`` copies of the walker side by side (fel.walker.pinned_batch.replicate_model), in us
per call: forwardKinematics, computeJointJacobians, getFrameJacobian and the frame's classical acceleration (one
accessor call per copy), crba, rnea, aba; forwardDynamics on the walker's own model once per copy; and NumPy's
batched solve of ``copies`` (nv + 2)-square systems (a contact's KKT). Prints numbers; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fel.config.core import load_config  # noqa: E402
from fel.runs.build import build_experiment  # noqa: E402
from fel.walker.pinned_batch import replicate_model  # noqa: E402


def per_call(function, repeats: int = 2000) -> float:
    function()
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - start) / repeats * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=10)
    parser.add_argument("--config", default=str(ROOT / "configs" / "biped_hip_only.yaml"))
    args = parser.parse_args()
    experiment = build_experiment(load_config(args.config))
    single, copies = experiment.pinned.model, args.copies
    model = replicate_model(single, copies)
    data = model.createData()
    foot = single.frames[experiment.pinned.foot_ids[experiment.walker.first_stance]].name
    feet = [model.getFrameId(f"c{c}/{foot}") for c in range(copies)]
    rng = np.random.default_rng(0)
    q = np.tile(pin.neutral(single), copies)
    v, tau, zero = rng.uniform(-1, 1, model.nv), rng.uniform(-1, 1, model.nv), np.zeros(model.nv)
    lwa = pin.LOCAL_WORLD_ALIGNED
    single_data = single.createData()
    jacobian, drift = rng.uniform(-1, 1, (2, single.nv)), rng.uniform(-1, 1, 2)
    kkt = rng.uniform(-1, 1, (copies, single.nv + 2, single.nv + 2)) + (single.nv + 2) * np.eye(single.nv + 2)
    rhs = rng.uniform(-1, 1, (copies, single.nv + 2, 1))
    rows = {
        "forwardKinematics(q, v, 0)": lambda: pin.forwardKinematics(model, data, q, v, zero),
        "computeJointJacobians": lambda: pin.computeJointJacobians(model, data),
        f"getFrameJacobian x {copies}": lambda: [pin.getFrameJacobian(model, data, f, lwa) for f in feet],
        f"frame classical acceleration x {copies}": lambda: [pin.getFrameClassicalAcceleration(model, data, f, lwa)
                                                          for f in feet],
        "crba": lambda: pin.crba(model, data, q),
        "rnea": lambda: pin.rnea(model, data, q, v, tau),
        "aba": lambda: pin.aba(model, data, q, v, tau),
        f"forwardDynamics on the walker's model x {copies}": lambda: [
            pin.forwardDynamics(single, single_data, q[:single.nq], v[:single.nv], tau[:single.nv], jacobian, drift,
                                0.0) for _ in range(copies)],
        f"numpy.linalg.solve of {copies} KKT systems": lambda: np.linalg.solve(kkt, rhs),
    }
    print(f"{args.config}: {copies} copies of nv = {single.nv}, us per call")
    for name, function in rows.items():
        print(f"  {name:48s} {per_call(function):8.1f}")


if __name__ == "__main__":
    main()
