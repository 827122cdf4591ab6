"""Writing a run folder: the resolved config, ``summary.json``, ``rollouts.npz`` and the figures.

A run folder is written whole or not at all: everything goes to a temporary sibling folder that is renamed at the
end, so an interrupted or failed run leaves nothing half-written behind.

``summary.json`` keys (per-seed lists are in the order of ``seeds``):
    seeds, cycles, period_s, dt_s, wall_s (the whole run's wall clock), control_steps (over all seeds),
    feedback_per_cycle [N m] (mean over each cycle of the summed absolute learning error; null after a divergence),
    diverged, diverged_cycle (null if not), divergence_reason,
    first_cycle_feedback, last10_feedback [N m] (mean over the last 10 cycles), reduction (last10 / first),
    target_error_rad (last cycle, the stabilized coordinates on the forward trajectory against their targets),
    status, status_reason (per seed; see :func:`seed_status`),
    and from the command line fel_version, config_file, overrides and method (``learning.method``: fel or ilc).

``rollouts.npz`` arrays (S saved seeds, C saved cycles, N steps per cycle):
    seeds (S,), cycles (S, C), t (S, C, N) [s], q, q_desired (S, C, N, nq), v (S, C, N, nv),
    q_d (S, C, N, n_dof) the primitives' forward trajectory with primitive_names (n_dof,),
    u_ff, u_fb, error (S, C, N, nv) [N m], joint_names (nq,), feedback_per_cycle (S, cycles),
    theta_initial, theta_final (S, n_dof, n_basis) the primitive weights before and after learning,
    step_sizes (S, cycles) the step alpha_h of each cycle's update (0: no update; ILC: its gain),
    ilc_torque (S, N, nv) [N m] with ``learning.method: ilc`` only: the learned torque of the last cycle.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fel.experiment.result import RunResult

log = logging.getLogger(__name__)


def _finite_or_none(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


NOT_LEARNING_GROWTH = 3.0  # last-10 feedback over the first cycle's above which a seed is "not learning"
STATUSES = ("ok", "diverged", "drifting", "not learning")  # "ok" first, the others in the order they are decided


@dataclass(frozen=True)
class JointRange:
    """The URDF range [rad or m] of the joint that a learning primitive DoF drives (its forward trajectory)."""

    dof: int  # index of the primitive DoF (into ``q_d``'s last axis)
    name: str
    lower: float
    upper: float


def seed_status(result: RunResult, ranges: tuple[JointRange, ...] = ()) -> tuple[list[str], list[str]]:
    """Each seed's status and the reason, the first that applies of:

    ``diverged``: stopped by the divergence check (its ``divergence_reason``);
    ``drifting``: in a saved cycle (``run.save_cycles``) the forward trajectory ``q_d`` of a learning DoF left the URDF
    range of the joint it drives (``ranges``; a joint whose ``lower == upper`` has none);
    ``not learning``: the feedback grew: the mean over the last 10 cycles (all, if fewer) is more than
    ``NOT_LEARNING_GROWTH`` = 3 times the first cycle's;
    ``ok``: none of these. The reason is ``""`` for ``ok``.
    """
    feedback = result.feedback_per_cycle
    tail = min(10, result.cycles)
    statuses, reasons = [], []
    for s in range(len(result.seeds)):
        if result.diverged[s]:
            statuses.append("diverged")
            reasons.append(result.divergence_reason[s])
            continue
        drift = _drift(result, s, ranges)
        if drift:
            statuses.append("drifting")
            reasons.append(drift)
            continue
        first, last = float(feedback[s, 0]), float(feedback[s, -tail:].mean())
        if last > NOT_LEARNING_GROWTH * first:
            statuses.append("not learning")
            reasons.append(f"the feedback grew {last / first:.3g} times: {last:.4g} N m over the last {tail} cycles "
                           f"against {first:.4g} N m in the first (more than {NOT_LEARNING_GROWTH:g} times counts as "
                           "not learning)")
            continue
        statuses.append("ok")
        reasons.append("")
    return statuses, reasons


def _drift(result: RunResult, seed: int, ranges: tuple[JointRange, ...]) -> str:
    """Why seed number ``seed``'s forward trajectory left a joint's range in a saved cycle, or ``""``."""
    for cycle in sorted(result.saved):
        q_d = result.saved[cycle].q_d
        if q_d is None:
            continue
        for joint in ranges:
            if joint.lower >= joint.upper:
                continue
            path = q_d[seed, :, joint.dof]
            outside = (path < joint.lower) | (path > joint.upper)
            if outside.any():
                k = int(np.argmax(outside))
                return (f"the forward trajectory of '{joint.name}' reached {path[k]:.4g} at step {k} of cycle {cycle}, "
                        f"outside its URDF range [{joint.lower:.4g}, {joint.upper:.4g}]")
    return ""


def summarize(result: RunResult, wall_s: float, ranges: tuple[JointRange, ...] = ()) -> dict[str, Any]:
    """The JSON summary of a run (see the module docstring); ``ranges``: the joints the learning DoFs drive, for the
    ``drifting`` status."""
    feedback = result.feedback_per_cycle
    first = feedback[:, 0]
    tail = min(10, result.cycles)
    with np.errstate(invalid="ignore"):
        last10 = np.where(result.diverged, np.nan, feedback[:, -tail:].mean(axis=1))
        reduction = last10 / first
    status, status_reason = seed_status(result, ranges)
    return {
        "seeds": [int(s) for s in result.seeds],
        "cycles": int(result.cycles),
        "period_s": float(result.period),
        "dt_s": float(result.dt),
        "wall_s": float(wall_s),
        "control_steps": result.control_steps,
        "feedback_per_cycle": [[_finite_or_none(x) for x in row] for row in feedback],
        "diverged": [bool(d) for d in result.diverged],
        "diverged_cycle": [int(c) if c >= 0 else None for c in result.diverged_cycle],
        "divergence_reason": list(result.divergence_reason),
        "first_cycle_feedback": [_finite_or_none(x) for x in first],
        "last10_feedback": [_finite_or_none(x) for x in last10],
        "reduction": [_finite_or_none(x) for x in reduction],
        "target_error_rad": [_finite_or_none(x) for x in result.target_error],
        "status": status,
        "status_reason": status_reason,
        **result.extras.summary_per_seed,
        **result.extras.summary_shared,
    }


def rollout_arrays(result: RunResult, joint_names: list[str]) -> dict[str, np.ndarray]:
    """The arrays of ``rollouts.npz``: every seed, the saved cycles in increasing order."""
    cycles = sorted(result.saved)
    stack = {name: np.stack([getattr(result.saved[c], name) for c in cycles], axis=1)
             for name in ("q", "q_desired", "v", "u_ff", "u_fb", "error")}
    n_seeds = len(result.seeds)
    times = np.stack([result.saved[c].t for c in cycles])
    return {
        "seeds": np.array(result.seeds, dtype=int),
        "cycles": np.tile(np.array(cycles, dtype=int), (n_seeds, 1)),
        "t": np.tile(times[None], (n_seeds, 1, 1)),
        **stack,
        "joint_names": np.array(joint_names, dtype=str),
        **({"q_d": np.stack([result.saved[c].q_d for c in cycles], axis=1),
            "primitive_names": np.array(result.primitive_names, dtype=str)}
           if all(result.saved[c].q_d is not None for c in cycles) else {}),
        "feedback_per_cycle": result.feedback_per_cycle,
        "theta_initial": result.theta_initial,
        "theta_final": result.theta_final,
        "step_sizes": result.step_sizes,
        **result.extras.rollouts_per_seed,
        **result.extras.rollouts_shared,
    }


class RunFolder:
    """A run folder being written: files go to a temporary folder, moved into place by :meth:`commit`."""

    def __init__(self, path: str | Path, overwrite: bool = False):
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"output folder {self.path} exists; choose another --out or pass --overwrite")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._staging = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        umask = os.umask(0)
        os.umask(umask)
        self._staging.chmod(0o777 & ~umask)  # mkdtemp makes it private; a run folder is an ordinary folder
        self.overwrite = overwrite

    def file(self, name: str) -> Path:
        return self._staging / name

    def write_yaml(self, name: str, data: Any) -> None:
        self.file(name).write_text(yaml.safe_dump(data, sort_keys=False))

    def write_json(self, name: str, data: Any) -> None:
        self.file(name).write_text(json.dumps(data, indent=1))

    def write_npz(self, name: str, arrays: dict[str, np.ndarray]) -> None:
        np.savez_compressed(self.file(name), **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool

    def commit(self) -> Path:
        if self.path.exists() and self.overwrite:
            shutil.rmtree(self.path)
        self._staging.rename(self.path)
        log.info("wrote %s", self.path)
        return self.path

    def abandon(self) -> None:
        shutil.rmtree(self._staging, ignore_errors=True)
