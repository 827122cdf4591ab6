"""The walker learns its model (``learning.model.learn``): the inertial parameters of the controller's pinned model
from the measured motion, and a new plan (orbit, LQR, feedforward) for each seed whose learned model has moved enough.

The data. Over a control step with the actuators' torques held, the pinned walker obeys (fel.walker.pinned)::

    u = Phi^T f(q_m, v_m, a_m) = Phi^T Y(q_m, v_m, a_m) pi

    u      (n,) the torques the actuators put on the angles [N m] (``B_theta T`` of what they were commanded)
    Phi    (nv, n) the pinned stance's velocity map: ``Phi^T`` removes the stance foot's unknown ground force
    q_m, v_m, a_m: the floating state at the step's mean angles and rates, and the mean angular accelerations
           ``(th_dot_end - th_dot_start) / dt``, with the stance foot pinned (PinnedStance.state)
    Y      (nv, 10 n_bodies) Pinocchio's joint-torque regressor (``computeJointTorqueRegressor``), pi the bodies'
           parameters (fel.model.inertial)

so each step gives n rows ``Phi^T Y`` of the regressor. A step in which a foot landed (its impulse is in the step's
velocity change) or in which the plant's stance is not the clock's (the touchdown switch's landing step) gives none;
nor does a step whose residual under the seed's model is an outlier of its cycle (:data:`OUTLIER_RATIO` times the
median: a soft impact on MuJoCo's ground).

What the controller is not told stays in the data, as for the arms: ``u`` is the torque it commanded, so under
``plant.latency_steps`` the motion is paired with the torque of a later step (and across a switch of legs with
another stance's), a ``walker.push`` is a force the equation does not have (its steps are dropped only when they are
outliers), a ground slope (``walker.ground``) is absorbed into the bodies' centres of mass, and measurement noise
enters ``a_m`` divided by dt, biasing the inertias a little low.
The per-cycle identification is the arms' (fel.learning.model: normal equations with forgetting, a few
Levenberg-Marquardt steps on the log-Cholesky parameters, the prior's pull to the URDF), without its low-pass (the
impacts make the velocities jump at every step: ``learning.model.harmonics`` must be null for a walker) and without
friction.

The re-plan. After each cycle a seed's learned model is compared with the model its plan was built on by the
generalized gravity they predict on the plan's orbit, ``Phi^T g(q)`` at :data:`ORBIT_SAMPLES` samples (gravity is most
of a walker's torque): when the largest difference exceeds ``REPLAN_CHANGE`` of the largest torque, the seed gets a
plan of its own on the learned model (the zero-dynamics orbit searched from the old one's start, the periodic LQR about
it; the feedforward then uses the learned model), when that LQR keeps the hybrid cycle stable (with
``plant.latency_steps``); a seed whose re-plan fails keeps its plan and tries again after another ``REPLAN_CHANGE``
of its model. A re-plan costs one orbit search and LQR (about 1.5 s for the
hip-only walker, 9 s for RABBIT); a seed whose orbit is not found keeps its plan (a warning). A re-planning seed whose
learned model is within ``SHARE_CHANGE`` (the same measure) of the model of a plan already made takes that plan
instead: seeds that learn the same load share one orbit search, and their feedforward stays one batched call.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from fel.config.model import ModelLearningConfig
from fel.config.walker import StabilizerConfig
from fel.control.seed_models import SeedModels
from fel.errors import ConfigError, WalkerModelError
from fel.learning.model import ModelLearner, learned_bodies
from fel.model.robot import Robot
from fel.walker.lqr import PeriodicLQR
from fel.walker.orbit import Orbit, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.plant import WalkerPlant
from fel.walker.replan import Plan, PlanSetting, SeedPlans

__all__ = ["ORBIT_SAMPLES", "REPLAN_CHANGE", "ModelPlanner", "walker_bodies"]

log = logging.getLogger(__name__)

REPLAN_CHANGE = 0.01  # [1] re-plan when the learned model's gravity torque on the orbit moved this much of its largest
SHARE_CHANGE = 0.001  # [1] a re-planning seed takes another's plan whose model is this close to its own (same measure)
OUTLIER_RATIO = 10.0  # [1] a step whose residual under the seed's model is this many times the cycle's median: dropped
ORBIT_SAMPLES = 16  # orbit samples the re-plan test compares the models at


def walker_bodies(config: ModelLearningConfig, robot: Robot, source: str | None) -> np.ndarray:
    """The learned bodies: ``learning.model.bodies``, or every body with mass (the planar base's massless links
    have no parameters to learn)."""
    massive = robot.body_parameters()[:, 0] > 0.0
    if config.bodies is None:
        return np.flatnonzero(massive)
    chosen = learned_bodies(config, robot, source)
    links = robot.body_links
    massless = [links[b] for b in chosen.tolist() if not massive[b]]
    if massless:
        raise ConfigError(source, "learning.model.bodies", f"{', '.join(massless)} carries no mass in "
                          f"{robot.urdf.name} (a planar base's virtual link): it has no parameters to learn",
                          f"name links with mass: {', '.join(links[b] for b in np.flatnonzero(massive).tolist())}")
    return chosen


def check_walker_model_learning(config: ModelLearningConfig, stabilizer: StabilizerConfig, source: str | None
                                ) -> None:
    """What a walker's model learning does not do, refused naming the key."""
    if stabilizer.kind != "lqr":
        raise ConfigError(source, "learning.model.learn", "a walker's learned model feeds its orbit and LQR "
                          "(fel/walker/model_plans.py): the PD walker has neither",
                          "use 'walker.stabilizer: {kind: lqr}', or remove learning.model")
    if stabilizer.identify_slope is not None:
        raise ConfigError(source, "learning.model.learn", "a walker learns its model or identifies the slope, not "
                          "both (each re-plans the seed on its own model)", "remove one of learning.model and "
                          "walker.stabilizer.identify_slope")
    if config.harmonics is not None:
        raise ConfigError(source, "learning.model.harmonics", "a walker's velocities jump at every touchdown: the "
                          "cycle's low-pass would smear the impacts into the data", "set 'harmonics: null'")
    if config.friction:
        raise ConfigError(source, "learning.model.friction", "a walker's model learns its bodies only",
                          "remove learning.model.friction")


class ModelPlanner(SeedPlans):
    """Per-seed models learned from the measured steps and per-seed plans rebuilt on them (module docstring).

    Args:
        setting: what a plan is built from (the controller's model, the leg gait, the LQR's weights).
        pinned, plant, orbit, lqr: the plan every seed starts on (the URDF's model).
        robot: the controller's model (every seed's learned model starts as its copy).
        config: ``learning.model``; bodies: the learned bodies (:func:`walker_bodies`); dt: the control period [s];
        torso: the torso's index among the angles; latency: ``plant.latency_steps`` (a re-plan's LQR must take it).
    """

    def __init__(self, setting: PlanSetting, pinned: PinnedStance, plant: WalkerPlant, orbit: Orbit, lqr: PeriodicLQR,
                 robot: Robot, config: ModelLearningConfig, bodies: np.ndarray, dt: float, torso: int,
                 latency: int = 0):
        self.setting, self.robot, self.config, self.bodies = setting, robot, config, np.asarray(bodies, dtype=int)
        self.dt, self.torso, self.latency = dt, torso, latency
        self._data = robot.model.createData()  # the regressor's
        self.initial = Plan(slope=0.0, pinned=pinned, plant=plant, sensitivity=None, orbit=orbit, lqr=lqr)
        self.start(0, 1)

    def start(self, n_seeds: int, cycles: int | None = None) -> None:
        """A new batch of ``n_seeds`` walkers on the initial plan, their models the URDF's, for ``cycles`` cycles."""
        super().start(n_seeds)
        self.models = SeedModels(self.robot, n_seeds)
        self.learner = ModelLearner(self.config, self.models, self.bodies, self.dt, cycles or 1)
        self.planned = [self.robot.body_parameters() for _ in range(n_seeds)]  # the model each seed's plan is on
        self.replans: list[list[int]] = [[] for _ in range(n_seeds)]  # the cycles after which each seed re-planned
        self.failed_replans = [0] * n_seeds
        self.dropped_steps = [0] * n_seeds  # steps left out as outliers (_drop_outliers), over the run
        self._built: list[tuple[np.ndarray, Plan]] = []  # the plans re-planned so far and the models they are on
        self._rows: np.ndarray | None = None
        self._targets = np.zeros((n_seeds, 0, self.initial.pinned.n_angles))

    def begin_cycle(self, steps: int) -> None:
        """A cycle of ``steps`` control steps starts: its regressor rows (S, N, n, P) and torques (S, N, n)."""
        n_seeds, n = len(self.of_seed), self.initial.pinned.n_angles
        self._rows = np.zeros((n_seeds, steps, n, self.learner.n_eta))
        self._targets = np.zeros((n_seeds, steps, n))

    def observe_step(self, k: int, seeds: list[int], start: tuple[np.ndarray, np.ndarray],
                     end: tuple[np.ndarray, np.ndarray], torque: np.ndarray, stance: str, foot: np.ndarray) -> None:
        """Step ``k``'s data of the ``seeds`` whose step was a pinned stance on ``stance`` throughout (module
        docstring): angles and rates ``start`` and ``end`` (S, n) each, the torques on the angles (S, n) [N m], the
        stance feet (S, 2) [m]."""
        if self._rows is None:
            return
        pinned, model = self.initial.pinned, self.robot.model
        data = self._data
        fixed_columns, fixed_values = self.learner.fixed_columns, self.learner.fixed_values
        for s in seeds:
            th, th_dot = 0.5 * (start[0][s] + end[0][s]), 0.5 * (start[1][s] + end[1][s])
            th_ddot = (end[1][s] - start[1][s]) / self.dt
            state = pinned.state(th, th_dot, th_ddot, stance, foot[s])  # kinematics: the same on every model
            regressor = state.phi.T @ pin.computeJointTorqueRegressor(model, data, state.q, state.v, state.a)
            self._rows[s, k] = regressor[:, self.learner.columns]
            self._targets[s, k] = torque[s] - regressor[:, fixed_columns] @ fixed_values

    def end_cycle(self, cycle: int, active: np.ndarray) -> None:
        """Identify each active seed's model from the cycle's steps; re-plan the seeds whose model moved enough."""
        if self._rows is None:
            return
        self._drop_outliers()
        self.learner.update(cycle, self._rows, self._targets, active)
        for s in np.flatnonzero(active).tolist():
            learned = self.models.copies[s].body_parameters()
            if self._gravity_change(self.of_seed[s], self.planned[s], learned) <= REPLAN_CHANGE:
                continue
            shared = next(((parameters, plan) for parameters, plan in self._built
                           if self._gravity_change(plan, parameters, learned) <= SHARE_CHANGE), None)
            if shared is None:
                self._replan(s, learned, cycle)
            else:  # another seed's plan, on a model within SHARE_CHANGE of this one's
                self.planned[s], self.of_seed[s] = shared
                self._groups = None
                self.replans[s].append(cycle)

    def _drop_outliers(self) -> None:
        """Drop (zero) each seed's steps whose torque residual under its current model (the largest over the angles)
        is more than :data:`OUTLIER_RATIO` times the median over its cycle's steps: steps the pinned stance does not
        describe (on MuJoCo's ground a soft impact spreads over the step after the clock's switch: its residual was
        6000 N m where the median is 0.45)."""
        assert self._rows is not None
        learned = self.learner.columns
        for s in range(len(self.of_seed)):
            used = np.abs(self._rows[s]).sum(axis=(1, 2)) > 0
            if not used.any():
                continue
            pi = self.models.copies[s].body_parameters().ravel()[learned]
            residual = np.abs(self._rows[s] @ pi - self._targets[s]).max(axis=1)  # (N,)
            dropped = used & (residual > OUTLIER_RATIO * np.median(residual[used]))
            self._rows[s, dropped] = 0.0
            self._targets[s, dropped] = 0.0
            self.dropped_steps[s] += int(dropped.sum())

    def _gravity_change(self, plan: Plan, planned: np.ndarray, learned: np.ndarray) -> float:
        """The largest difference of ``Phi^T g(q)`` on ``plan``'s orbit between the models of body parameters
        ``planned`` and ``learned``, over the largest ``|Phi^T g|`` of ``planned`` [1]."""
        pinned, orbit = self.initial.pinned, plan.orbit
        samples = np.linspace(0, len(orbit.stance) - 1, ORBIT_SAMPLES).round().astype(int)
        torques = []
        for parameters in (planned, learned):
            robot = self.robot.copy()
            robot.set_body_parameters(parameters)
            model = robot.model
            data = model.createData()
            rows = []
            for k in samples.tolist():
                state = pinned.state(orbit.th[k], np.zeros(pinned.n_angles), np.zeros(pinned.n_angles),
                                     orbit.stance[k], np.zeros(2))
                rows.append(state.phi.T @ pin.computeGeneralizedGravity(model, data, state.q))
            torques.append(np.array(rows))
        return float(np.abs(torques[1] - torques[0]).max() / max(np.abs(torques[0]).max(), 1e-12))

    def _replan(self, s: int, learned: np.ndarray, cycle: int) -> None:
        setting, old = self.setting, self.of_seed[s]
        model = self.models.copies[s].model.copy()
        pinned = setting.make_pinned(model)
        plant = setting.make_plant(model, pinned)
        try:
            orbit = zero_dynamics_orbit(pinned, plant, setting.legs, setting.first, setting.steps,
                                        guess=(float(old.orbit.start[0]), float(old.orbit.start[1])),
                                        lead=setting.lead, blend=setting.blend)
            lqr = PeriodicLQR(pinned, plant, orbit, setting.q, setting.r, setting.substeps, setting.actuation)
            radius = lqr.delayed_radius(self.latency)
            if not radius < 1.0:
                raise WalkerModelError(f"its LQR leaves the hybrid cycle unstable (closed-loop monodromy radius "
                                       f"{radius:.4g} with {self.latency} step(s) of latency)")
        except (WalkerModelError, np.linalg.LinAlgError) as exc:
            self.failed_replans[s] += 1
            self.planned[s] = learned  # tried on this model: the next try waits for another REPLAN_CHANGE
            log.warning("seed index %d, cycle %d: no plan on the learned model (it keeps its plan): %s", s, cycle, exc)
            return
        self.of_seed[s] = Plan(slope=0.0, pinned=pinned, plant=plant, sensitivity=None, orbit=orbit, lqr=lqr)
        self.planned[s] = learned
        self._built.append((learned, self.of_seed[s]))
        self._groups = None
        self.replans[s].append(cycle)
        log.info("seed index %d re-planned on its learned model after cycle %d: orbit torso %.4f .. %.4f rad, "
                 "closed-loop monodromy radius %.3g", s, cycle, orbit.th[:, self.torso].min(),
                 orbit.th[:, self.torso].max(), lqr.spectral_radius)

    def summary(self) -> dict[str, list]:
        """Per-seed summary.json entries: the identified bodies (before and after), the cycles after which each seed
        re-planned on its learned model and the re-plans whose orbit was not found."""
        return {"model": [self.learner.summary(s) for s in range(len(self.of_seed))],
                "model_replans": [list(r) for r in self.replans],
                "model_failed_replans": list(self.failed_replans), "model_dropped_steps": list(self.dropped_steps)}
