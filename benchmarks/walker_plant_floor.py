"""Benchmark: the per-call costs that set the floor of a walker's control step (docs/performance.md, issue 20).

    python benchmarks/walker_plant_floor.py [--copies 10]

A walker's plant solves each seed's constrained forward dynamics once per RK4 stage. Pinocchio 4.1's Python API has
no batched constrained dynamics, so fel makes one ``forwardDynamics`` call per seed and stage, after reading the
stance foot's Jacobian and drift off a model of ``--copies`` walkers (``fel.walker.contact_batch``). This prints the
microseconds of each of those calls per walker, the batched kinematics calls they follow (per walker), the whole
batched stage (``BatchedContact.accelerate``) and the one-walker stage it replaced (``PointContact.accelerate``),
and what four stages (one RK4 step) cost. Prints numbers; asserts nothing.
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

from fel.walker.contact import LWA, PLANE, PointContact  # noqa: E402
from fel.walker.contact_batch import BatchedContact  # noqa: E402
from fel.walker.pinned_batch import MAX_COPIES  # noqa: E402


def per_call(function, repeats: int) -> float:
    """Microseconds per call of ``function`` (best of 5 rounds of ``repeats`` calls)."""
    function()
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            function()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=MAX_COPIES, help=f"walkers per call (at most {MAX_COPIES})")
    args = parser.parse_args()
    copies = args.copies
    model = pin.buildModelFromUrdf(str(ROOT / "robots" / "planar_biped.urdf"))
    contact = PointContact(model, "left_foot", "kkt")
    batch = BatchedContact(contact, copies)
    rng = np.random.default_rng(0)
    q, v = rng.uniform(-0.3, 0.3, (copies, model.nv)), rng.normal(0.0, 0.5, (copies, model.nv))
    tau = rng.normal(0.0, 20.0, (copies, model.nv))
    big, data, feet = batch.model, batch.data, batch.feet
    pin.forwardKinematics(big, data, q.ravel(), v.ravel(), np.zeros(big.nv))
    pin.computeJointJacobians(big, data)
    jacobian = pin.getFrameJacobian(big, data, feet[0], LWA)[PLANE, batch.blocks[0]]
    drift = pin.getFrameClassicalAcceleration(big, data, feet[0], LWA).linear[PLANE].copy()
    rows = [
        ("forwardKinematics (q, v, 0) of all copies, per walker",
         lambda: pin.forwardKinematics(big, data, q.ravel(), v.ravel(), np.zeros(big.nv)), copies),
        ("computeJointJacobians of all copies, per walker", lambda: pin.computeJointJacobians(big, data), copies),
        ("the foot's frame Jacobian of one copy (getFrameJacobian, sliced)",
         lambda: pin.getFrameJacobian(big, data, feet[0], LWA)[PLANE, batch.blocks[0]], 1),
        ("the foot's drift of one copy (getFrameClassicalAcceleration)",
         lambda: pin.getFrameClassicalAcceleration(big, data, feet[0], LWA).linear[PLANE].copy(), 1),
        ("forwardDynamics(q, v, tau, J, drift) on the walker's own model",
         lambda: pin.forwardDynamics(model, contact.data, q[0], v[0], tau[0], jacobian, drift, 0.0), 1),
        ("one batched stage (BatchedContact.accelerate), per walker", lambda: batch.accelerate(q, v, tau), copies),
        ("one one-walker stage (PointContact.accelerate)", lambda: contact.accelerate(q[0], v[0], tau[0]), 1),
    ]
    print(f"{copies} walkers per call; microseconds per walker (best of 5 rounds)")
    stage = None
    for label, function, walkers in rows:
        cost = per_call(function, 2000 // walkers) / walkers
        if label.startswith("one batched stage"):
            stage = cost
        print(f"  {label:<70} {cost:7.2f}")
    if stage is not None:
        print(f"four batched stages (one RK4 step of one walker): {4 * stage:.1f} us")


if __name__ == "__main__":
    main()
