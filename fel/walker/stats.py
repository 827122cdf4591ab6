"""Per-step statistics of a walker batch: what each step (half walk cycle) of each seed did on the ground.

A step ends at each switch of stance legs (and at the end of the run). For each step and seed it records the
landing foot's height above the ground [m] and speed [m/s] before the switch, the jumps of the hip velocity [m/s] and
of the absolute angle rates [rad/s] at the switch, the smallest normal force [N] and the largest friction ratio
``|f_t| / f_n`` [1] over the step, and how far the stance foot moved while it was pinned (slip [m]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fel.walker.plant import SwitchRecord

STEP_STATS = ("landing_height_m", "landing_speed_m_s", "hip_velocity_jump_m_s", "angle_rate_jump_rad_s",
              "min_normal_force_N", "max_friction_ratio")


@dataclass
class StepStats:
    """Per-seed lists of per-step values (``per_step[name][s]``), and the running values of the step under way."""

    n_seeds: int
    foot_start: np.ndarray  # (S, 2) the stance foot's (x, z) where the step began [m]
    per_step: dict[str, list[list[float]]] = field(init=False)
    min_normal: np.ndarray = field(init=False)  # (S,) over the step so far [N]
    max_friction: np.ndarray = field(init=False)  # (S,)
    max_slip: np.ndarray = field(init=False)  # (S,) over the run [m]

    def __post_init__(self) -> None:
        self.foot_start = self.foot_start.copy()
        self.per_step = {name: [[] for _ in range(self.n_seeds)] for name in STEP_STATS}
        self.min_normal = np.full(self.n_seeds, np.inf)
        self.max_friction = np.zeros(self.n_seeds)
        self.max_slip = np.zeros(self.n_seeds)

    def record_contacts(self, seeds: list[int], min_normal: np.ndarray, max_friction: np.ndarray) -> None:
        """One control step's contact forces of the ``seeds``: their minimum normal forces [N] and maximum friction
        ratios, (n,) each."""
        low, high = self.min_normal[seeds], self.max_friction[seeds]
        self.min_normal[seeds] = np.where(min_normal < low, min_normal, low)  # Python's min(low, x), max(high, x)
        self.max_friction[seeds] = np.where(max_friction > high, max_friction, high)

    def close_step(self, s: int, stance_foot_now: np.ndarray) -> None:
        """Seed ``s``'s step ends with its stance foot at ``stance_foot_now`` (x, z) [m]."""
        slip = float(np.linalg.norm(stance_foot_now - self.foot_start[s]))
        self.max_slip[s] = max(self.max_slip[s], slip)
        self.per_step["min_normal_force_N"][s].append(float(self.min_normal[s]))
        self.per_step["max_friction_ratio"][s].append(float(self.max_friction[s]))
        self.min_normal[s], self.max_friction[s] = np.inf, 0.0

    def record_switch(self, s: int, record: SwitchRecord, new_foot: np.ndarray) -> None:
        """Seed ``s`` switched legs; the new stance foot stands at ``new_foot`` (x, z) [m]."""
        self.per_step["landing_height_m"][s].append(record.landing_height)
        self.per_step["landing_speed_m_s"][s].append(record.landing_speed)
        self.per_step["hip_velocity_jump_m_s"][s].append(record.hip_velocity_jump)
        self.per_step["angle_rate_jump_rad_s"][s].append(record.angle_rate_jump)
        self.foot_start[s] = new_foot

    def steps_walked(self) -> list[int]:
        return [len(x) for x in self.per_step["min_normal_force_N"]]
