"""The walker's own entries of ``summary.json`` (see docs/biped.md, Outputs): falls, steps, contact forces,
the feedback's reduction and how early it came.

Per seed: ``fell``, ``fell_time_s``, ``fall_reason``, ``steps_walked``, ``first2_feedback`` [N m] (mean of the first
two cycles), ``last10_over_first2``, ``feedback_at_40s``, ``reduction_fraction_by_40s``, normal force minima [N]
(over the run and after the first 3 cycles), friction ratio maxima, landing and jump maxima, slip [m], actuator
torque maxima [N m], and the per-step lists of :mod:`fel.walker.stats`. Shared: the ``walker`` block (actuators,
T, B_theta T, impact, update, solver, angle names).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from fel.experiment.result import Extras
from fel.walker.model_plans import ModelPlanner

SETTLE_CYCLES = 3  # the acceptance's "after the first 3 cycles" for the normal-force statistic
EARLY_TIME = 40.0  # [s] "at least half of the reduction within the first 40 s"


class quiet:
    """Silence numpy's 'All-NaN slice' / 'Mean of empty slice' warnings inside a block."""

    def __enter__(self):
        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)
        return self

    def __exit__(self, *exc):
        return self._catch.__exit__(*exc)


def _finite(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _per_seed_min(array: np.ndarray) -> list[float | None]:
    with quiet():
        return [_finite(np.nanmin(row)) if np.isfinite(row).any() else None for row in array]


def _per_seed_nanmax(array: np.ndarray) -> list[float | None]:
    with quiet():
        return [_finite(np.nanmax(row)) if np.isfinite(row).any() else None for row in array]


def _per_seed_max(values: list[list[float]]) -> list[float | None]:
    return [_finite(max(row)) if row else None for row in values]


def walker_summary(experiment, feedback: np.ndarray, fell: np.ndarray, rollout, cycles: int
                   ) -> tuple[dict[str, list[Any]], dict[str, Any]]:
    """``(per_seed, shared)`` summary entries of a walker batch (see the module docstring)."""
    first2 = feedback[:, :2].mean(axis=1)
    tail = min(10, cycles)
    last10 = feedback[:, -tail:].mean(axis=1)
    early_cycles = int(round(EARLY_TIME / experiment.period))
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = last10 / first2
        early = feedback[:, max(0, early_cycles - 2):early_cycles].mean(axis=1) if early_cycles <= cycles \
            else np.full(len(first2), np.nan)
        fraction = (first2 - early) / (first2 - last10)
    steps = rollout.stats.per_step
    per_seed = {
        "fell": [bool(x) for x in fell],
        "fell_time_s": [_finite(x) for x in rollout.fell_time],
        "fall_reason": list(rollout.status.reasons),
        "steps_walked": rollout.stats.steps_walked(),
        "stance_foot_height_end_m": [float(x) for x in rollout.foot[:, 1]],
        "first2_feedback": [_finite(x) for x in first2],
        "last10_over_first2": [_finite(x) for x in ratio],
        f"feedback_at_{EARLY_TIME:g}s": [_finite(x) for x in early],
        f"reduction_fraction_by_{EARLY_TIME:g}s": [_finite(x) for x in fraction],
        "min_normal_force_N": _per_seed_min(rollout.min_normal_cycle),
        f"min_normal_force_after_{SETTLE_CYCLES}_cycles_N": _per_seed_min(rollout.min_normal_cycle[:, SETTLE_CYCLES:]),
        "max_friction_ratio": _per_seed_nanmax(rollout.max_friction_cycle),
        f"max_friction_ratio_after_{SETTLE_CYCLES}_cycles":
            _per_seed_nanmax(rollout.max_friction_cycle[:, SETTLE_CYCLES:]),
        "max_abs_landing_height_m": [_finite(max(map(abs, r))) if r else None for r in steps["landing_height_m"]],
        "max_hip_velocity_jump_m_s": _per_seed_max(steps["hip_velocity_jump_m_s"]),
        "max_angle_rate_jump_rad_s": _per_seed_max(steps["angle_rate_jump_rad_s"]),
        "max_stance_foot_slip_m": [float(x) for x in rollout.stats.max_slip],
        "max_actuator_torque_Nm": [[float(x) for x in row] for row in rollout.max_actuator],
        **{f"step_{name}": [[float(x) for x in row] for row in values] for name, values in steps.items()},
        **rollout.failures.summary(),
    }
    if experiment.walker.switch == "touchdown":
        per_seed.update(_touchdown_summary(rollout, experiment.dt))
    identify = experiment.walker.stabilizer.identify_slope
    shared = {"walker": {
        "actuators": list(experiment.actuator_names),
        "mapping_T": experiment.mapping.tolist(),
        "delivered_B_theta_T": experiment.delivered.tolist(),
        "exact_actuation": experiment.exact_actuation,
        "impact": experiment.walker.impact,
        "update": experiment.config.learning.update,
        "solver": experiment.walker.solver,
        "angles": list(experiment.angle_names),
        "stabilizer": experiment.walker.stabilizer.kind,
        "friction": experiment.walker.friction,
        "torso_acceleration": experiment.walker.torso_acceleration,
        "switch": experiment.walker.switch,
        "start_ramp_s": experiment.walker.start_ramp,  # the cycles it spans: the "not learning" status's reference
        "start_ramp_cycles": math.ceil(experiment.walker.start_ramp / experiment.period - 1e-9),
        "ground": {"slope": experiment.walker.slope,
                   "changes": [{"time": c.time, "slope": c.slope} for c in experiment.walker.changes]},
        "identify_slope": None if identify is None else {"window_steps": identify.window_steps,
                                                         "tolerance_rad": identify.tolerance,
                                                         "max_change_rad": identify.max_change},
    }}
    if experiment.orbit is not None:
        orbit, lqr = experiment.orbit, experiment.lqr
        torso = orbit.th[:, -1]
        shared["walker"]["orbit"] = {
            "torso_start_rad": float(orbit.start[0]), "torso_rate_start_rad_s": float(orbit.start[1]),
            "torso_min_rad": float(torso.min()), "torso_max_rad": float(torso.max()),
            "torso_mean_rad": float(torso.mean()), "periodicity_residual": float(np.abs(orbit.residual).max()),
            "max_stance_foot_torque_Nm": orbit.max_ankle_torque,
            "open_loop_poincare_eigenvalues_legs_prescribed": [abs(complex(x)) for x in np.linalg.eigvals(
                orbit.monodromy)],
            "lqr_q": list(experiment.walker.stabilizer.q), "lqr_r": experiment.walker.stabilizer.r,
            "lqr_closed_loop_monodromy_radius": lqr.spectral_radius,
            "lqr_open_loop_monodromy_radius": lqr.open_loop_radius,
            "torso_reference": [float(x) for x in torso],
        }
    return per_seed, shared


def _touchdown_summary(rollout, dt: float) -> dict[str, list[Any]]:
    """Per seed (``walker.contact.switch: touchdown``): the touchdowns' largest offset from the gait clock's switch
    [s] and in control steps, the smallest landing impulse p_n [N s] and lift-off velocity of the old stance foot
    [m/s], the root search's most iterations, and the swing foot's lowest height at a control step's end [m]."""
    rows = [np.array(t, dtype=float).reshape(-1, 4) for t in rollout.touchdowns]
    return {
        "touchdowns": [len(r) for r in rows],
        "max_touchdown_offset_s": [_finite(np.abs(r[:, 0]).max()) if len(r) else None for r in rows],
        "touchdown_offset_range_s": [[float(r[:, 0].min()), float(r[:, 0].max())] if len(r) else None for r in rows],
        "max_touchdown_offset_steps": [_finite(np.abs(r[:, 0]).max() / dt) if len(r) else None for r in rows],
        "min_landing_impulse_Ns": [_finite(r[:, 1].min()) if len(r) else None for r in rows],
        "min_lift_off_speed_m_s": [_finite(r[:, 2].min()) if len(r) else None for r in rows],
        "max_touchdown_iterations": [int(r[:, 3].max()) if len(r) else None for r in rows],
        "min_swing_clearance_m": [_finite(x) for x in rollout.clearance],
    }


def walker_extras(experiment, rollout, feedback: np.ndarray, status, cycles: int) -> Extras:
    """The walker's results after its last cycle (``experiment`` the :class:`~fel.walker.experiment.WalkerExperiment`):
    summary entries, saved extras, names."""
    for s in np.flatnonzero(status.active).tolist():  # close the last step's statistics
        stance = experiment.stance_leg(experiment.primitive.steps - 1) if experiment.walker.switch == "clock" \
            else experiment.legs[rollout.pinned_leg[s]]
        rollout.stats.close_step(s, experiment.pinned.foot_position(rollout.q[s], stance))
    fell = ~status.active & np.array([kind is None for kind in rollout.failures.kind])
    per_seed, shared = walker_summary(experiment, feedback, fell, rollout, cycles)
    template, save = rollout.extra_saved[max(rollout.extra_saved)], experiment.cycles_to_save(cycles)
    for cycle in save - set(rollout.extra_saved):  # never simulated: every seed had stopped
        rollout.extra_saved[cycle] = {name: np.full_like(x, -1 if x.dtype.kind == "i" else np.nan)
                                      for name, x in template.items()}
    ordered = sorted(save)
    arrays = {name: np.stack([rollout.extra_saved[c][name] for c in ordered], axis=1)
              for name in rollout.extra_saved[ordered[0]]}
    arrays.update(min_normal_force_per_cycle=rollout.min_normal_cycle,
                  max_friction_per_cycle=rollout.max_friction_cycle)
    names = dict(contact_frames=np.array(experiment.contact_frames, dtype=str),
                 angle_names=np.array(experiment.angle_names, dtype=str),
                 actuator_names=np.array(experiment.actuator_names, dtype=str))
    for extra in (experiment.planner, experiment.cone):
        if extra is not None:
            per_seed.update(extra.summary())
    if isinstance(experiment.planner, ModelPlanner):  # every body's mass per cycle (model_masses.png)
        arrays["model_mass"] = experiment.planner.learner.history
        names["model_bodies"] = np.array(experiment.robot.body_links, dtype=str)
    if experiment.orbit is not None and experiment.lqr is not None:  # the torso's reference, found by fel
        names.update(orbit_angles=experiment.orbit.th, orbit_rates=experiment.orbit.th_dot,
                     lqr_gains=experiment.lqr.gains, orbit_hip_torque=experiment.lqr.cycle.nominal_input)
    return Extras(summary_per_seed=per_seed, summary_shared=shared, rollouts_per_seed=arrays,
                  rollouts_shared=names)
