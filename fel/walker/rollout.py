"""The state of a batch of walkers between control steps (:class:`WalkerRollout`) and what each control step logs.

``LOGS`` names the per-step logs (S, N, ...) of a cycle and their trailing shape ("nv": the robot's velocity
coordinates, "n": the absolute angles, "n_act": the actuators, None: a scalar); ``SAVED_EXTRAS`` those a saved cycle
keeps besides a :class:`~fel.experiment.result.SavedCycle`'s own arrays. ``TORSO`` is the torso's index among the
three-angle walker's angles (stance, swing, torso), for the hip-only walker's orbit and LQR; a walker of any chain has
its own (``pinned.torso``, the last angle).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fel.experiment.base import SeedStatus
from fel.primitive.rhythmic import PrimitiveState
from fel.walker.ground import ContactFailures
from fel.walker.stats import StepStats

TORSO = 2  # index of the torso among the angles (stance, swing, torso) and among the primitive DoFs
LOGS = (("q", "nv"), ("v", "nv"), ("q_desired", "nv"), ("v_desired", "nv"), ("u_ff", "nv"), ("u_fb", "nv"),
        ("error", "nv"), ("angles", "n"), ("angles_desired", "n"), ("feedback_angles", "n"),
        ("feedforward_angles", "n"), ("actuator_torque", "n_act"), ("contact_force", 2), ("normal", None),
        ("friction", None), ("q_d", "n"))
SAVED_EXTRAS = ("angles", "angles_desired", "feedback_angles", "feedforward_angles", "actuator_torque",
                "contact_force")


@dataclass
class WalkerRollout:
    """The state of a batch of walkers between control steps (S seeds, N steps per cycle)."""

    status: SeedStatus
    state: PrimitiveState  # the primitives at the next step: (S, 3) first-stance leg, other leg, torso
    q: np.ndarray  # (S, nv) plant state
    v: np.ndarray
    foot: np.ndarray  # (S, 2) pinned stance foot (x, z) [m]
    stats: StepStats
    logs: dict[str, np.ndarray]  # (S, N, ...) this cycle, NaN where a seed had fallen
    stance_log: np.ndarray  # (S, N) index of the stance foot into contact_frames
    jac_log: np.ndarray  # (S, N, 3, 1, n_basis) J_k on the angles
    error_log: np.ndarray  # (S, N, 3) e_k on the angles
    min_normal_cycle: np.ndarray  # (S, cycles) [N]; max_friction_cycle likewise, the ratio |f_t| / f_n
    max_friction_cycle: np.ndarray
    max_actuator: np.ndarray  # (S, n_act) [N m]; fell_time (S,) [s], NaN if standing
    fell_time: np.ndarray
    u_ff: np.ndarray  # (S, 3) the last u_ff of each seed [N m]
    d_ff: np.ndarray  # (3, S, 3) df/dth_ddot, df/dth, df/dth_dot of the torso column
    failures: ContactFailures  # the seeds whose stance foot slipped or lifted off
    state_sensitivity: np.ndarray | None = None  # (S, 6, n_basis) dx/dtheta through the LQR loop (closed_loop)
    extra_saved: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    middle: np.ndarray | None = None  # (S, 6) the state before the mid-cycle switch, in the first step's roles
    dq_log: np.ndarray | None = None  # (N, n_basis) the primitive's dq_d/dtheta at each step
    pinned_leg: np.ndarray | None = None  # (S,) the plant's pinned foot, index into the legs (switch: touchdown)
    clearance: np.ndarray | None = None  # (S,) the swing foot's lowest height at a control step's end [m]
    airborne: np.ndarray | None = None
    lift_off_pending: np.ndarray | None = None  # (S,) MuJoCo's ground: the control step of a touchdown whose old
    # stance foot has not lifted off yet (-1: none); airborne: (S,) its control steps in a row with neither foot down
    touchdowns: list[list[tuple[float, float, float, int]]] = field(default_factory=list)  # per seed: (offset from
    # the clock's switch [s], landing impulse p_n [N s], old stance foot's vertical velocity after it [m/s], iterations)
