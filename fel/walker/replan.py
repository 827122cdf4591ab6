"""The hip-only walker re-plans for the ground it finds (``walker.stabilizer.identify_slope``).

The controller is not told the slope: ``walker.ground`` and ``walker.changes`` turn the plant's gravity only. What the
controller has are its own torques and the measured angles. Over a control step, with the torques ``u`` (3,) [N m] on
the angles (stance, swing, torso) held, the pinned walker obeys (fel.walker.pinned)::

    u = f_s(th_m, th_dot_m, th_ddot_m),    th_m, th_dot_m: the step's mean angles and rates,
                                           th_ddot_m = (th_dot_end - th_dot_start) / dt

with ``f_s`` its inverse dynamics on ground of slope ``s`` [rad], where gravity is ``g (-sin s, -cos s)`` in the
ground's frame. ``f`` is linear in gravity, so near the plan's slope ``s_p``::

    r = u - f_{s_p}(th_m, th_dot_m, th_ddot_m) = c (s - s_p) + O((s - s_p)^2),    c = G(th_m) g (-cos s_p, sin s_p)

(``G(th)`` the gravity torque per unit gravity vector: ``c`` is the inverse dynamics at rest of the same model with
gravity ``dg/ds``). The estimate over the last ``window_steps`` steps under the current plan is
``s_p + sum c.r / sum c.c``. Each quarter of the window is estimated as well, and a re-plan needs the four to agree
within ``tolerance``: a push (an external force on the hip, which the equation also sees as a slope) that lasts at
most half the window leaves at least one quarter without it. A re-plan moves the plan's slope by at most
``max_change`` (the new orbit's Newton search starts from the old orbit), and then waits for a whole window of data
under the new plan.

A :class:`Plan` is the controller's model with its gravity turned by the plan's slope, the zero-dynamics orbit of the
leg gait on it (fel.walker.orbit) and the periodic LQR about that orbit (fel.walker.lqr). Seeds whose slopes agree to
``GRID`` share a plan. With no change of the ground every seed keeps the initial plan, and the walker's numbers are
those of the walker without identification, bit for bit.

What this leaves out: the orbit search takes seconds (the simulation waits for it; a robot would need the plans
computed ahead, e.g. on a grid of slopes); the swing foot's ground is assumed to be the stance foot's plane.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.config.walker import SlopeIdentification
from fel.errors import WalkerModelError
from fel.walker.feedback import WalkerFeedback
from fel.walker.lqr import Actuation, PeriodicLQR
from fel.walker.orbit import LegMotion, Orbit, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.pinned_batch import PinnedBatch, chunks, matvec, replicate_model
from fel.walker.plant import WalkerPlant, gravity_on_slope

__all__ = ["GRID", "Plan", "PlanSetting", "SeedPlans", "SlopePlanner"]

log = logging.getLogger(__name__)

GRID = 1e-5  # [rad] plans for slopes closer than this are one plan
TORSO = 2


@dataclass(frozen=True)
class Plan:
    """The controller's plan for ground of ``slope`` [rad]: ``pinned`` its model there (feedforward and
    identification), ``sensitivity`` the same model with gravity ``dg/ds`` and its data (the identification's
    regressor: its generalized gravity), and the
    ``orbit`` and ``lqr`` it walks by; ``plant`` the controller's plant on this slope (its contact predicts the ground
    force, fel.walker.cone)."""

    slope: float
    pinned: PinnedStance
    plant: WalkerPlant
    sensitivity: tuple[pin.Model, pin.Data] | None  # None: a plan of the model planner (no slope identified)
    orbit: Orbit
    lqr: PeriodicLQR


@dataclass(frozen=True)
class PlanSetting:
    """What building a plan needs besides its slope: the controller's model and its walker layout, the leg gait and
    the LQR's weights (those of the initial plan)."""

    model: pin.Model
    make_pinned: Callable[[pin.Model], PinnedStance]
    make_plant: Callable[[pin.Model, PinnedStance], WalkerPlant]
    legs: LegMotion
    first: str
    steps: int
    q: np.ndarray
    r: float
    substeps: int
    lead: float = 0.0  # [s] the touchdown's lead and the post-impact blend (fel.walker.orbit; the touchdown switch)
    blend: float = 0.0
    actuation: Actuation | None = None  # the LQR's actuators (None: the hip-only walker's)


class SeedPlans(WalkerFeedback):
    """A plan per seed (:class:`Plan`; seeds on one plan share it): the LQR feedback of each seed's plan and its
    orbit's torso reference. ``of_seed`` and ``groups`` are what the walker's experiment reads; a subclass says when a
    seed's plan changes (the slope it finds, :class:`SlopePlanner`; the model it learns,
    :class:`fel.walker.model_plans.ModelPlanner`)."""

    initial: Plan
    torso: int  # the torso's index among the angles

    def start(self, n_seeds: int, cycles: int | None = None) -> None:
        """A new batch of ``n_seeds`` walkers (for ``cycles`` cycles), each on the initial plan."""
        self.of_seed = [self.initial] * n_seeds
        self._groups: list[tuple[Plan, np.ndarray | slice]] | None = None  # groups(), until a seed re-plans

    def groups(self) -> list[tuple[Plan, np.ndarray | slice]]:
        """The seeds of each plan in use (a slice of all seeds when they share one); computed again after a re-plan."""
        if self._groups is None:
            first = self.of_seed[0] if self.of_seed else self.initial
            if all(plan is first for plan in self.of_seed):
                self._groups = [(first, slice(None))]
            else:
                out: dict[int, tuple[Plan, list[int]]] = {}
                for s, plan in enumerate(self.of_seed):
                    out.setdefault(id(plan), (plan, []))[1].append(s)
                self._groups = [(plan, np.array(seeds)) for plan, seeds in out.values()]
        return self._groups

    def feedback(self, th, th_dot, desired, desired_dot, stance, k) -> np.ndarray:
        groups = self.groups()
        if len(groups) == 1:
            return groups[0][0].lqr.feedback(th, th_dot, desired, desired_dot, stance, k)
        out = np.zeros_like(th)
        for plan, seeds in groups:
            out[seeds] = plan.lqr.feedback(th[seeds], th_dot[seeds], desired[seeds], desired_dot[seeds], stance, k)
        return out

    def torso_reference(self, k: int) -> np.ndarray:
        """Each seed's torso reference at step k (S,) [rad]: its plan's orbit."""
        return np.array([plan.orbit.th[k, self.torso] for plan in self.of_seed])


class SlopePlanner(SeedPlans):
    """Per-seed plans and the slope identification that switches them (see the module docstring).

    Args:
        setting: what a plan is built from.
        pinned, plant, orbit, lqr: the plan the walker starts on, the flat ground's (slope 0: the controller is not told
            the configured ground either).
        identification: the window, tolerance and largest change of a re-plan; dt: the control period [s].
    """

    def __init__(self, setting: PlanSetting, pinned: PinnedStance, plant: WalkerPlant, orbit: Orbit, lqr: PeriodicLQR,
                 identification: SlopeIdentification, dt: float):
        self.setting, self.identification, self.dt, self.torso = setting, identification, dt, TORSO
        self.initial = Plan(slope=0.0, pinned=pinned, plant=plant, sensitivity=self.sensitivity_model(setting, 0.0),
                            orbit=orbit, lqr=lqr)
        self.plans: dict[int, Plan] = {self._key(0.0): self.initial}
        self.failed: set[int] = set()
        self._batches: dict[tuple[int, int], tuple[PinnedBatch, tuple[pin.Model, pin.Data]]] = {}
        self.start(0)

    @staticmethod
    def _key(slope: float) -> int:
        return int(round(slope / GRID))

    @staticmethod
    def sensitivity_model(setting: PlanSetting, slope: float) -> tuple[pin.Model, pin.Data]:
        """The controller's model with gravity ``dg/ds`` at ``slope``, and its data: its generalized gravity, through
        ``Phi^T``, is ``c``."""
        g = float(np.linalg.norm(setting.model.gravity.linear))
        model = setting.model.copy()
        model.gravity = pin.Motion(g * np.array([-math.cos(slope), 0.0, math.sin(slope)]), np.zeros(3))
        return model, model.createData()

    def build(self, slope: float, guess: Plan) -> Plan:
        """The plan for ``slope`` [rad] (its orbit's search starts from ``guess``'s). Raises WalkerModelError when the
        orbit is not found."""
        setting = self.setting
        model = setting.model.copy()
        model.gravity = pin.Motion(gravity_on_slope(float(np.linalg.norm(model.gravity.linear)), slope), np.zeros(3))
        pinned = setting.make_pinned(model)
        plant = setting.make_plant(model, pinned)
        plant.set_slope(slope)
        orbit = zero_dynamics_orbit(pinned, plant, setting.legs, setting.first, setting.steps,
                                    guess=(float(guess.orbit.start[0]), float(guess.orbit.start[1])))
        lqr = PeriodicLQR(pinned, plant, orbit, setting.q, setting.r, setting.substeps)
        log.info("re-planned for a slope of %.5f rad: orbit torso %.4f .. %.4f rad, closed-loop monodromy radius %.3g",
                 slope, orbit.th[:, TORSO].min(), orbit.th[:, TORSO].max(), lqr.spectral_radius)
        return Plan(slope=slope, pinned=pinned, plant=plant, sensitivity=self.sensitivity_model(setting, slope),
                    orbit=orbit, lqr=lqr)

    # ---------------------------------------------------------------- per seed

    def start(self, n_seeds: int, cycles: int | None = None) -> None:
        """A new batch of ``n_seeds`` walkers, each on the initial plan."""
        super().start(n_seeds)
        window = self.identification.window_steps
        self._products = np.zeros((n_seeds, window, 2))  # (c.r, c.c) of the last steps, a ring
        self._count = np.zeros(n_seeds, dtype=int)  # steps recorded under the current plan
        self.history: list[list[list[float]]] = [[] for _ in range(n_seeds)]  # [time, slope] of each re-plan
        self.estimate = np.full(n_seeds, np.nan)  # the latest full-window estimate [rad]

    def observe(self, s: int, start: tuple[np.ndarray, np.ndarray], end: tuple[np.ndarray, np.ndarray],
                torque: np.ndarray, stance: str, foot: np.ndarray, time: float) -> None:
        """Seed ``s``'s control step from angles and rates ``start`` to ``end`` (each (3,), (3,)) under ``torque``
        (3,) [N m] on the angles, with the ``stance`` foot at ``foot``; re-plan if the window says so (``time`` [s]:
        the end of the step)."""
        plan = self.of_seed[s]
        self._record(s, plan, *self._measure(plan, start, end, torque, stance, foot), time)

    def _measure(self, plan: Plan, start: tuple[np.ndarray, np.ndarray], end: tuple[np.ndarray, np.ndarray],
                 torque: np.ndarray, stance: str, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c, r) (3,) each of one seed's step (see :meth:`observe`): the slope's direction and the torque residual."""
        th, th_dot = 0.5 * (start[0] + end[0]), 0.5 * (start[1] + end[1])
        th_ddot = (end[1] - start[1]) / self.dt
        state = plan.pinned.state(th, th_dot, th_ddot, stance, foot)  # kinematics only: the same for both models
        residual = torque - state.phi.T @ pin.rnea(plan.pinned.model, plan.pinned.data, state.q, state.v, state.a)
        c = state.phi.T @ pin.computeGeneralizedGravity(*plan.sensitivity, state.q)
        return c, residual

    def observe_many(self, seeds: list[int], start: tuple[np.ndarray, np.ndarray], end: tuple[np.ndarray, np.ndarray],
                     torque: np.ndarray, stance: str, foot: np.ndarray, time: float) -> None:
        """:meth:`observe` for the rows ``seeds`` of (S, 3) angles and rates, torques and (S, 2) feet: the seeds of
        each plan measured in single Pinocchio calls (:class:`~fel.walker.pinned_batch.PinnedBatch`; bit-identical),
        then recorded (and re-planned) in the order of ``seeds``, as one :meth:`observe` after another."""
        plans = {s: self.of_seed[s] for s in seeds}
        by_plan: dict[int, tuple[Plan, list[int]]] = {}
        for s in seeds:
            by_plan.setdefault(id(plans[s]), (plans[s], []))[1].append(s)
        measured: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for plan, rows in by_plan.values():
            if len(rows) == 1:
                s = rows[0]
                measured[s] = self._measure(plan, (start[0][s], start[1][s]), (end[0][s], end[1][s]), torque[s],
                                            stance, foot[s])
                continue
            for part in chunks(len(rows)):
                group = rows[part]
                batch, (gravity_model, gravity_data) = self._batch(plan, len(group))
                th, th_dot = 0.5 * (start[0][group] + end[0][group]), 0.5 * (start[1][group] + end[1][group])
                th_ddot = (end[1][group] - start[1][group]) / self.dt
                q, v, a, phi = batch.state(th, th_dot, th_ddot, stance, foot[group])
                phi_t, shape = np.swapaxes(phi, 1, 2), q.shape
                inverse = pin.rnea(batch.model, batch.data, q.ravel(), v.ravel(), a.ravel()).reshape(shape)
                residual = torque[group] - matvec(phi_t, inverse)
                gravity = pin.computeGeneralizedGravity(gravity_model, gravity_data, q.ravel()).reshape(shape)
                c = matvec(phi_t, gravity)
                for b, s in enumerate(group):
                    measured[s] = (c[b], residual[b])
        for s in seeds:
            self._record(s, plans[s], *measured[s], time)

    def _batch(self, plan: Plan, copies: int) -> tuple[PinnedBatch, tuple[pin.Model, pin.Data]]:
        """The plan's pinned model and sensitivity model, ``copies`` times side by side (made once)."""
        key = (id(plan), copies)
        if key not in self._batches:
            gravity_model = replicate_model(plan.sensitivity[0], copies)
            self._batches[key] = (PinnedBatch(plan.pinned, copies), (gravity_model, gravity_model.createData()))
        return self._batches[key]

    def _record(self, s: int, plan: Plan, c: np.ndarray, residual: np.ndarray, time: float) -> None:
        """One step's products ``(c.r, c.c)`` of seed ``s`` into its window; re-plan if the window says so."""
        window = self.identification.window_steps
        self._products[s, self._count[s] % window] = (c @ residual, c @ c)
        self._count[s] += 1
        if self._count[s] < window:
            return
        ring = self._products[s]
        whole = float(ring[:, 0].sum() / ring[:, 1].sum())
        self.estimate[s] = plan.slope + whole
        tolerance = self.identification.tolerance
        if abs(whole) <= tolerance or math.isnan(whole):
            return
        quarters = [float(p[:, 0].sum() / p[:, 1].sum()) for p in np.split(ring, 4)]
        if max(quarters) - min(quarters) <= tolerance:
            change = max(-self.identification.max_change, min(self.identification.max_change, whole))
            self._replan(s, plan.slope + change, time)

    def _replan(self, s: int, slope: float, time: float) -> None:
        key, old = self._key(slope), self.of_seed[s]
        self._count[s] = 0
        if key in self.failed:
            return
        if key not in self.plans:
            try:
                self.plans[key] = self.build(key * GRID, old)
            except WalkerModelError as exc:
                log.warning("no plan for a slope of %.5f rad (seed index %d keeps %.5f rad): %s", key * GRID, s,
                            old.slope, exc)
                self.failed.add(key)
                return
        self.of_seed[s] = self.plans[key]
        self._groups = None
        self.history[s].append([time, self.plans[key].slope])

    def summary(self) -> dict[str, list]:
        """Per-seed summary.json entries: the re-plans and the slope the controller walks by at the end."""
        return {"slope_replans": [list(h) for h in self.history],
                "planned_slope_end_rad": [plan.slope for plan in self.of_seed],
                "identified_slope_end_rad": [None if math.isnan(x) else float(x) for x in self.estimate]}
