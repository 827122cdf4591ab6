"""The walker's actuation and stabilizer, built, and what they do to a control step.

The actuation: ``T`` (n_act, 3) from ``walker.actuators``, ``B_theta`` (3, n_act) what each actuator puts on the
angles (stance, swing, torso), and per stance leg the generalized force of each actuator. The stabilizer of
``walker.stabilizer: {kind: lqr}``: the zero-dynamics orbit of the leg primitives' gait (:mod:`fel.walker.orbit`) and
the periodic LQR about it (:mod:`fel.walker.lqr`), with the slope planner when it identifies the ground
(:mod:`fel.walker.replan`). Per control step: the learning's Jacobian through the LQR's closed loop
(``stabilizer.gradient: closed_loop``) and the feedback scaled into the friction cone (``stabilizer.friction_limit``,
:mod:`fel.walker.cone`).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from fel.config.walker import ACTUATORS, WalkerConfig
from fel.errors import ConfigError
from fel.experiment.base import ExperimentBase
from fel.walker.cone import ConeLimiter
from fel.walker.feedback import WalkerFeedback
from fel.walker.lqr import HIP_ANGLES, PeriodicLQR, closed_loop_step
from fel.walker.orbit import LegMotion, Orbit, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.plant import WalkerPlant
from fel.walker.replan import PlanSetting, SlopePlanner
from fel.walker.rollout import TORSO, WalkerRollout

log = logging.getLogger(__name__)


class WalkerActuation(ExperimentBase):
    """The actuation and the stabilizer of :class:`~fel.walker.experiment.WalkerExperiment` (module docstring); the
    attributes below are the experiment's."""

    walker: WalkerConfig
    legs: tuple[str, ...]
    feet: dict[str, str]
    pinned: PinnedStance
    model_plant: WalkerPlant
    stabilizer: WalkerFeedback
    orbit: Orbit | None
    lqr: PeriodicLQR | None
    planner: SlopePlanner | None
    _base: tuple[int, int, int]
    _hips: dict[str, int]
    _shared: Any

    def _build_actuation(self) -> None:
        """T (n_act, 3) from the config; B_theta (3, n_act) what each actuator puts on the angles."""
        walker = self.walker
        self.actuator_names = walker.actuators
        self.mapping = np.array(walker.mapping, dtype=float)
        self.actuator_angles = np.array([ACTUATORS[name] for name in walker.actuators]).T
        self.delivered = self.actuator_angles @ self.mapping  # B_theta T (3, 3)
        self.exact_actuation = bool(np.allclose(self.delivered, np.eye(3), atol=1e-12))
        self._actuator_forces = {leg: self.pinned.actuator_directions(leg, walker.actuators) for leg in self.legs}
        if not self.exact_actuation:
            log.info("the actuators deliver B_theta T = %s on the angles (stance, swing, torso), not the identity",
                     np.round(self.delivered, 6).tolist())

    def _build_lqr(self) -> None:
        """The zero-dynamics orbit of the leg primitives' gait and the periodic LQR about it (the hips only)."""
        source, cfg = self.config.source, self.walker.stabilizer
        hips = np.array([[float(name == "stance_hip"), float(name == "swing_hip")] for name in self.actuator_names])
        self._hip_order = hips  # (n_act, 2): actuator i is hip j
        if set(self.actuator_names) != {"stance_hip", "swing_hip"} or not np.allclose(self.mapping @ HIP_ANGLES, hips):
            raise ConfigError(source, "walker.actuators", "the lqr stabilizer drives the two hips: it needs the "
                                                          "actuators stance_hip and swing_hip with T B_theta = I",
                              "declare 'stance_hip: [0, -1, -1]' and 'swing_hip: [0, 1, 0]' only")
        theta, g = self.initial_weights(self.config.run.seed)
        self._orbit_legs = theta[:2].copy()
        start = self.primitive.settle(theta[None], g[None])
        legs = self.primitive.cycle(theta[None], g[None], start).q[0, :, :2]
        if self._shared is not None and np.array_equal(self._shared[0], legs):  # found once per run, not per worker
            self.lqr = self._shared[1]
            self.orbit = self.lqr.orbit
        else:
            self.orbit = zero_dynamics_orbit(self.pinned, self.model_plant, LegMotion(legs, self.period),
                                             self.walker.first_stance, self.primitive.steps)
            self.lqr = PeriodicLQR(self.pinned, self.model_plant, self.orbit, np.array(cfg.q), cfg.r,
                                   self.config.control.substeps)
        self._shared = (legs, self.lqr)
        self.stabilizer = self.lqr
        if cfg.identify_slope is not None:  # per-seed plans, re-planned for the slope the walker finds
            setting = PlanSetting(self.robot.model, self._make_pinned, self._make_plant, LegMotion(legs, self.period),
                                  self.walker.first_stance, self.primitive.steps, np.array(cfg.q), cfg.r,
                                  self.config.control.substeps)
            self.stabilizer = self.planner = SlopePlanner(setting, self.pinned, self.model_plant, self.orbit, self.lqr,
                                                          cfg.identify_slope, self.dt)
        log.info("zero-dynamics orbit: torso %.4f .. %.4f rad, closed-loop monodromy radius %.3g (open loop %.3g)",
                 self.orbit.th[:, TORSO].min(), self.orbit.th[:, TORSO].max(), self.lqr.spectral_radius,
                 self.lqr.open_loop_radius)

    def _make_pinned(self, model) -> PinnedStance:  # on the controller's model, the world's, or a re-plan's
        return PinnedStance(model, self._base, self._hips, self.feet)

    def _make_plant(self, model, pinned: PinnedStance) -> WalkerPlant:
        return WalkerPlant(model, pinned, self.feet, self.walker.solver, self.walker.impact)

    def _closed_loop_jacobian(self, rollout: WalkerRollout, delivered: np.ndarray, k: int) -> np.ndarray:
        """``-de_k/dtheta`` (S, 3, n_basis) through the LQR's linearized closed loop (``stabilizer.gradient:
        closed_loop``): ``S_k = dx_k/dtheta`` carried from step to step, ``S_{k+1} = (A_k - B_k K_k) S_k + B_k dh_k``
        with ``dh_k`` the hips' share of this step's feedforward sensitivity, and ``de_k = -B_theta K_k S_k``."""
        sens = rollout.state_sensitivity
        assert self.lqr is not None and sens is not None
        groups = [(self.lqr, slice(None))] if self.planner is None else [
            (plan.lqr, seeds) for plan, seeds in self.planner.groups()]
        jac, hips = np.zeros_like(delivered), np.einsum("aj,sjb->sab", self._hip_order.T @ self.mapping, delivered)
        for lqr, seeds in groups:
            jac[seeds], sens[seeds] = closed_loop_step(lqr, k, sens[seeds], hips[seeds])
        return jac

    def _limit_feedback(self, rollout: WalkerRollout, u_fb: np.ndarray, stance: str, cone: ConeLimiter) -> np.ndarray:
        forces, scaled = self._actuator_forces[stance], u_fb.copy()
        tau_ff, tau = ((rollout.u_ff @ self.mapping.T) @ forces.T, ((rollout.u_ff + u_fb) @ self.mapping.T) @ forces.T)
        seeds = np.flatnonzero(rollout.status.active).tolist()
        plants = [self.model_plant if self.planner is None else self.planner.of_seed[s].plant for s in seeds]
        scale = cone.limit_many(seeds, plants, self.model_plant, stance, rollout.q, rollout.v, tau_ff, tau)
        scaled[seeds] *= scale[:, None]
        return scaled
