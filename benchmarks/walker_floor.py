"""Benchmark: the floor of a walker's control step under the project's rules, against an arm seed-step (issue 27,
item 6; docs/performance.md).

    python benchmarks/walker_floor.py [--config configs/rabbit.yaml] [--copies 10] [--cycles 20] [--seeds 20]

In one sitting it prints (a) an arm seed-step (``fel.run`` of configs/arm.yaml, wall time less the build, over its
control steps) and the walker's own, (b) per walker, what each Pinocchio call a walker's control step cannot do
without costs (on a model of ``--copies`` walkers where Pinocchio has a call for all, else once per walker): the
plant's four RK4 stages (the foot's Jacobian and drift, then ``forwardDynamics``, the call the walkers' 1e-9 rule
leaves: see (c)), the zero-dynamics feedforward with its derivatives, and the swing foot's height; their sum, in arm
seed-steps, is the floor with no Python or NumPy around the calls. (c) The one faster exact solver found: one
``constraintDynamics`` on B walkers, each on a massless y slide that makes the 3D point contact regular (built here
only). It agrees with ``forwardDynamics`` to about 1e-15 relative per call, but 20 seeds x 20 cycles of RABBIT then end
with weights 3.6e-8 away (the hip-only walker's 1.2e-9): outside the walkers' rule of 1e-9, so fel does not use it.
Prints numbers; asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.walker_plant_floor import per_call  # noqa: E402
from fel.api import run  # noqa: E402
from fel.config.core import load_config  # noqa: E402
from fel.runs.build import build_experiment  # noqa: E402
from fel.walker.contact import LWA, PLANE  # noqa: E402

REPEATS = 1000  # calls per timing round (per_call: the best of 5 rounds)


def seed_step(path: Path, cycles: int, seeds: int) -> float:
    """A whole learning run's microseconds per seed-step (its wall time less the build, which fel.run repeats)."""
    config = load_config(path, [f"run.cycles={cycles}"])
    start = time.perf_counter()
    build_experiment(config)
    build = time.perf_counter() - start
    start = time.perf_counter()
    result = run(config, seeds=seeds)
    return max(time.perf_counter() - start - build, 0.0) / result.control_steps * 1e6


def slid_contact(single: pin.Model, foot_id: int, copies: int):
    """``copies`` walkers, each on a massless prismatic y joint, with a 3D contact at each one's foot: (model, data,
    constraint models, constraint datas). Only for (c): fel does not integrate with it."""
    model = pin.Model()
    model.gravity = single.gravity
    frame = single.frames[foot_id]
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in range(copies):
        joints = {0: model.addJoint(0, pin.JointModelPY(), pin.SE3.Identity(), f"c{c}/slide")}
        for j in range(1, single.njoints):
            joints[j] = model.addJoint(joints[single.parents[j]], single.joints[j], single.jointPlacements[j],
                                       f"c{c}/{single.names[j]}")
            model.appendBodyToJoint(joints[j], single.inertias[j], pin.SE3.Identity())
        constraint = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, joints[frame.parentJoint],
                                              frame.placement, LWA)
        models.append(constraint)
        datas.append(constraint.createData())
    model.armature = np.tile(np.concatenate([[0.0], single.armature]), copies)
    data = model.createData()
    pin.initConstraintDynamics(model, data, models, datas)
    return model, data, models, datas


def walker_calls(experiment, copies: int) -> tuple[list[tuple[str, float, int]], float, float]:
    """(label, us per walker, calls per control step) of each call, the batched stage fel runs and the slid
    constraintDynamics stage (us per walker each)."""
    stance = experiment.walker.first_stance
    plant_batch = experiment.plant.batched_contact(stance, copies)
    batch = experiment.pinned_batches(copies)
    big, data, feet = plant_batch.model, plant_batch.data, plant_batch.feet
    rng = np.random.default_rng(0)
    n = experiment.n_angles
    start = experiment.orbit.th[0] if experiment.orbit is not None else np.zeros(n)
    th, th_dot = start + rng.uniform(-0.05, 0.05, (copies, n)), rng.normal(0.0, 0.5, (copies, n))
    q, v, _, _ = batch.state(th, th_dot, np.zeros((copies, n)), stance, np.zeros(2))
    tau = rng.normal(0.0, 20.0, q.shape)
    flat_q, flat_v, zero = q.ravel(), v.ravel(), np.zeros(big.nv)
    pin.forwardKinematics(big, data, flat_q, flat_v, zero)
    pin.computeJointJacobians(big, data)
    jacobian = pin.getFrameJacobian(big, data, feet[0], LWA)[PLANE, plant_batch.blocks[0]]
    drift = pin.getFrameClassicalAcceleration(big, data, feet[0], LWA).linear[PLANE].copy()
    single, single_data = plant_batch.contact.model, plant_batch.contact.data
    fm, fd, foot = batch.model, batch.data, batch.foot_ids[stance][0]
    rows = [
        ("plant: forwardKinematics (q, v, 0)", lambda: pin.forwardKinematics(big, data, flat_q, flat_v, zero),
         copies, 4),
        ("plant: computeJointJacobians", lambda: pin.computeJointJacobians(big, data), copies, 4),
        ("plant: the foot's Jacobian (getFrameJacobian)", lambda: pin.getFrameJacobian(big, data, feet[0], LWA), 1, 4),
        ("plant: the foot's drift (getFrameClassicalAcceleration)",
         lambda: pin.getFrameClassicalAcceleration(big, data, feet[0], LWA), 1, 4),
        ("plant: forwardDynamics(q, v, tau, J, drift)",
         lambda: pin.forwardDynamics(single, single_data, q[0], v[0], tau[0], jacobian, drift, 0.0), 1, 4),
        ("feedforward: framesForwardKinematics", lambda: pin.framesForwardKinematics(fm, fd, flat_q), copies, 1),
        ("feedforward and swing height: a foot's placement (oMf)", lambda: fd.oMf[foot].translation, 1, 3),
        ("feedforward: computeJointJacobians (q)", lambda: pin.computeJointJacobians(fm, fd, flat_q), copies, 1),
        ("feedforward: the foot's Jacobian", lambda: pin.getFrameJacobian(fm, fd, foot, LWA), 1, 1),
        ("feedforward: forwardKinematics (q, v, 0)", lambda: pin.forwardKinematics(fm, fd, flat_q, flat_v, zero),
         copies, 1),
        ("feedforward: the foot's drift", lambda: pin.getFrameClassicalAcceleration(fm, fd, foot, LWA), 1, 1),
        ("feedforward: rnea (the torso's zero-dynamics acceleration)", lambda: pin.rnea(fm, fd, flat_q, flat_v,
                                                                                     flat_v), copies, 1),
        ("feedforward: crba", lambda: pin.crba(fm, fd, flat_q), copies, 1),
        ("feedforward: computeRNEADerivatives", lambda: pin.computeRNEADerivatives(fm, fd, flat_q, flat_v, flat_v),
         copies, 1),
        ("swing height: framesForwardKinematics", lambda: pin.framesForwardKinematics(fm, fd, flat_q), copies, 1),
    ]
    costs = [(label, per_call(call, REPEATS) / walkers, count) for label, call, walkers, count in rows]
    stage = per_call(lambda: plant_batch.accelerate(q, v, tau), REPEATS) / copies
    slid = slid_contact(single, plant_batch.contact.foot_id, copies)
    padded = [np.zeros((copies, single.nv + 1)) for _ in range(3)]
    for target, source in zip(padded, (q, v, tau)):
        target[:, 1:] = source
    settings = pin.ProximalSettings(1e-12, 0.0, 1)
    constraint = per_call(lambda: pin.constraintDynamics(slid[0], slid[1], padded[0].ravel(), padded[1].ravel(),
                                                         padded[2].ravel(), slid[2], slid[3], settings),
                          REPEATS) / copies
    return costs, stage, constraint


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "rabbit.yaml")
    parser.add_argument("--copies", type=int, default=10)
    parser.add_argument("--cycles", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    os.environ.setdefault("MPLBACKEND", "Agg")
    arm = seed_step(ROOT / "configs" / "arm.yaml", 100, args.seeds)
    walker = seed_step(args.config, args.cycles, args.seeds)
    print(f"machine load {os.getloadavg()[0]:.2f}; {args.seeds} seeds, one process")
    print(f"(a) arm seed-step {arm:.1f} us; {args.config.name} seed-step {walker:.1f} us ({walker / arm:.1f} arm "
          "seed-steps)")
    costs, stage, constraint = walker_calls(build_experiment(load_config(args.config, ["run.cycles=2"])),
                                            args.copies)
    print(f"(b) per walker, {args.copies} walkers per call where Pinocchio has one for all (us; calls per step):")
    for label, cost, count in costs:
        print(f"  {label:<62} {cost:7.2f} x {count}")
    floor = sum(cost * count for _, cost, count in costs)
    print(f"  the floor: {floor:.1f} us per seed-step = {floor / arm:.1f} arm seed-steps (the issue's bound: 5, "
          "goal 3)")
    print(f"(c) one RK4 stage per walker: fel's (BatchedContact.accelerate) {stage:.2f} us; one constraintDynamics "
          f"on {args.copies} slid walkers {constraint:.2f} us (not used: outside the walkers' rule, module docstring)")


if __name__ == "__main__":
    main()
