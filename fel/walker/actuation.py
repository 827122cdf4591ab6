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

from fel.config.walker import WalkerConfig
from fel.errors import ConfigError, WalkerModelError
from fel.experiment.base import ExperimentBase
from fel.walker.cone import ConeLimiter
from fel.walker.feedback import WalkerFeedback
from fel.walker.landing import touchdown_lead
from fel.walker.lqr import Actuation, PeriodicLQR, closed_loop_step
from fel.walker.lqr_checks import check_latency, checked_lqr, found_orbit
from fel.walker.model_plans import ModelPlanner, walker_bodies
from fel.walker.orbit import LegMotion, Orbit, zero_dynamics_orbit
from fel.walker.pinned import PinnedStance
from fel.walker.plant import Friction, WalkerPlant
from fel.walker.replan import PlanSetting, SeedPlans, SlopePlanner
from fel.walker.rollout import WalkerRollout

log = logging.getLogger(__name__)

_NEW_FORM = ("write 'actuators: urdf' (the legs' joints with URDF <limit effort> > 0) or list the legs' actuated "
             "joints, e.g. 'actuators: [left_hip, left_knee, right_hip, right_knee]' (and 'stance_ankle')")


def derived_mapping(actuator_torque_map: np.ndarray, links: int, source: Any = None) -> np.ndarray:
    """T (n_act, n) from B_theta (n, n_act): every actuator's torque chosen so that the angles D get exactly the
    torques asked of them, ``(B_theta T)[D] = I[D]``, ``T = [B_theta[D]^-1 on D, 0 elsewhere]``. D is all the
    angles when the walker is fully actuated (n_act = n: ``T = B_theta^-1``); with n - n_act missing actuators it
    leaves out the stance leg's lowest links (the point foot is the unactuated joint; RABBIT: its stance tibia, the
    paper's hip-only biped: its stance leg, as configs/biped_hip_only.yaml writes T). Entries within 1e-9 of an
    integer are that integer (B_theta is integer for the URDF chains of fel.walker.chain, and so is T when
    ``B_theta[D]`` is unimodular)."""
    n, n_act = actuator_torque_map.shape
    missing = n - n_act
    if missing < 0 or missing > links:
        raise ConfigError(source, "walker.actuators", f"{n_act} actuators for {n} angles: at most {n} and at least "
                          f"{n - links}", _NEW_FORM)
    rows = [i for i in range(n) if not links - missing <= i < links]
    block = actuator_torque_map[rows]
    if np.linalg.matrix_rank(block) < n_act:
        raise ConfigError(source, "walker.actuators", "these actuators cannot move the angles other than the stance "
                          "leg's lowest links independently", _NEW_FORM)
    mapping = np.zeros((n_act, n))
    mapping[:, rows] = np.linalg.inv(block)
    rounded = np.round(mapping)
    return np.where(np.abs(mapping - rounded) < 1e-9, rounded, mapping)


DEFAULT_POST_IMPACT_BLEND = 0.1  # [s] walker.stabilizer.post_impact_blend's default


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
    planner: SeedPlans | None
    _base: tuple[int, int, int]
    _hips: dict[str, tuple[int, ...]]
    angle_names: tuple[str, ...]
    torso: int
    _shared: Any

    def _build_actuation(self) -> None:
        """The actuators (in roles), T (n_act, n) and B_theta (n, n_act) what each actuator puts on the angles."""
        walker = self.walker
        if walker.mapping is not None:  # the explicit form: kinds and their rows of T, as written
            self.actuator_names = walker.actuators
            self.mapping = np.array(walker.mapping, dtype=float)
            if self.pinned.n_angles != 3:
                raise ConfigError(self.config.source, "walker.actuators", "the explicit rows of T are for the "
                                  "three-angle walker (stance, swing, torso)", _NEW_FORM)
        else:
            self.actuator_names = self._actuators_in_roles()
        self.actuator_torque_map = self.pinned.actuator_torque_map(self.actuator_names)
        if walker.mapping is None:
            self.mapping = derived_mapping(self.actuator_torque_map, self.pinned.links, self.config.source)
        self.delivered = self.actuator_torque_map @ self.mapping  # B_theta T (n, n)
        self.exact_actuation = bool(np.allclose(self.delivered, np.eye(len(self.delivered)), atol=1e-12))
        self._actuator_forces = {leg: self.pinned.actuator_directions(leg, self.actuator_names) for leg in self.legs}
        if not self.exact_actuation:
            log.info("the actuators deliver B_theta T = %s on the angles %s, not the identity",
                     np.round(self.delivered, 6).tolist(), self.angle_names)

    def _actuators_in_roles(self) -> tuple[str, ...]:
        """``walker.actuators`` as ``urdf`` or a list of URDF leg joints (and ``stance_ankle``), in roles:
        ``stance_ankle`` first, then the stance leg's actuated joints hip to foot, then the swing leg's (both legs
        must have the same ones)."""
        source, robot, walker = self.config.source, self.robot, self.walker
        chains = {leg: walker.legs[leg].joints for leg in self.legs}
        if walker.actuators == ("urdf",):
            efforts = robot.effort_limit
            given = [name for leg in self.legs for name in chains[leg]
                     if efforts[robot.joint_index(name)] > 0]
            ankle = False
        else:
            given, ankle = [a for a in walker.actuators if a != "stance_ankle"], "stance_ankle" in walker.actuators
            on_legs = {name for chain in chains.values() for name in chain}
            for name in given:
                if name not in on_legs:
                    raise ConfigError(source, "walker.actuators", f"'{name}' is not a joint of a leg (the legs' "
                                      f"joints: {', '.join(sorted(on_legs))})", _NEW_FORM)
        positions = {leg: [m for m, name in enumerate(chains[leg]) if name in given] for leg in self.legs}
        bare = [leg for leg in self.legs if not positions[leg]]
        if len(bare) == 1:
            source_of = "URDF <limit effort> 0 on" if walker.actuators == ("urdf",) else "none listed of"
            raise ConfigError(source, "walker.actuators", f"leg {bare[0]} has no actuated joint ({source_of} "
                              f"{', '.join(chains[bare[0]])}): the roles pass from leg to leg at every step",
                              f"actuate the same joints of both legs (the other leg's: {', '.join(given)}); "
                              + ("give them <limit effort> > 0 in the URDF" if walker.actuators == ("urdf",)
                                 else "list them in walker.actuators"))
        if positions[self.legs[0]] != positions[self.legs[1]]:
            raise ConfigError(source, "walker.actuators", f"the legs' actuated joints differ ({given}): the roles "
                              "pass from leg to leg at every step", "actuate the same joints of both legs")
        if not positions[self.legs[0]]:
            raise ConfigError(source, "walker.actuators", "no leg joint is actuated (URDF <limit effort> 0, or none "
                              "listed): a walker needs at least its hips", _NEW_FORM)
        suffixes = self.pinned.chains.suffixes
        return (("stance_ankle",) if ankle else ()) + tuple(
            f"{role}_{suffixes[m]}" for role in ("stance", "swing") for m in positions[self.legs[0]])

    def _build_lqr(self) -> None:
        """The zero-dynamics orbit of the leg primitives' gait and the periodic LQR about it, on the actuators: the
        leg joints of an underactuated walker (n - 1 of them, one degree of underactuation at the point foot: the
        three-angle biped's two hips, RABBIT's hips and knees), whose torques are internal (``1^T B_theta = 0``)."""
        source, cfg = self.config.source, self.walker.stabilizer
        n, n_act = self.pinned.n_angles, len(self.actuator_names)
        if len(cfg.q) != 2 * n:
            raise ConfigError(source, "walker.stabilizer.q", f"{len(cfg.q)} state weights for {n} angles: the LQR's "
                              f"state is the angles and their rates ({2 * n})",
                              f"give {2 * n} weights ({', '.join(self.angle_names)}, then their rates)")
        internal = np.allclose(self.actuator_torque_map.sum(axis=0), 0.0, rtol=0, atol=1e-12)
        if (n_act != n - 1 or not internal or "stance_ankle" in self.actuator_names
                or not np.allclose(self.mapping @ self.actuator_torque_map, np.eye(n_act), rtol=0, atol=1e-12)):
            raise ConfigError(source, "walker.actuators", f"the lqr stabilizer drives the leg joints of a walker with "
                              f"a point foot: {n - 1} joint actuators (no stance_ankle) with T B_theta = I, got "
                              f"{list(self.actuator_names)}",
                              "declare 'stance_hip: [0, -1, -1]' and 'swing_hip: [0, 1, 0]' (three angles), or "
                              "'actuators: urdf' with every leg joint actuated")
        self._lqr_actuation = Actuation(angles=self.actuator_torque_map, mapping=self.mapping,
                                        directions=dict(self._actuator_forces))
        theta, g = self.initial_weights(self.config.run.seed)
        self._orbit_legs = theta[:n - 1].copy()
        start = self.primitive.settle(theta[None], g[None])
        legs = self.primitive.cycle(theta[None], g[None], start).q[0, :, :n - 1]
        motion = LegMotion(legs, self.period)
        lead = 0.0
        if self.walker.switch == "touchdown":  # the orbit and the LQR switch at the gait's touchdown
            try:
                lead = touchdown_lead(self.pinned, motion, self.walker.first_stance, self.primitive.steps)
            except WalkerModelError as exc:
                raise ConfigError(source, "walker.contact.switch", str(exc), "design the leg gait to land in "
                                  "the last control step of each step, or use 'switch: clock'") from exc
        blend = self._post_impact_blend()
        if self._shared is not None and np.array_equal(self._shared[0], legs):  # found once per run, not per worker
            self.lqr = self._shared[1]
            self.orbit = self.lqr.orbit
        else:
            self.orbit = orbit = found_orbit(source, lambda: zero_dynamics_orbit(
                self.pinned, self.model_plant, motion, self.walker.first_stance, self.primitive.steps, lead=lead,
                blend=blend))
            self.lqr = checked_lqr(source, lambda: PeriodicLQR(self.pinned, self.model_plant, orbit, np.array(cfg.q),
                                                               cfg.r, self.config.control.substeps,
                                                               self._lqr_actuation))
        self._shared = (legs, self.lqr)
        self.stabilizer = self.lqr
        latency = self.config.plant.latency_steps
        if latency:
            radius = check_latency(source, self.lqr, latency, self.config.control.rate_hz)
            log.info("with %d step(s) of torque latency the LQR's closed-loop monodromy radius is %.3g", latency,
                     radius)
        if cfg.identify_slope is not None and n != 3:
            raise ConfigError(source, "walker.stabilizer.identify_slope", "the slope planner (fel/walker/replan.py) "
                              "is the three-angle hip-only walker's", "remove identify_slope")
        if cfg.identify_slope is not None:  # per-seed plans, re-planned for the slope the walker finds
            setting = PlanSetting(self.robot.model, self._make_pinned, self._make_plant, LegMotion(legs, self.period),
                                  self.walker.first_stance, self.primitive.steps, np.array(cfg.q), cfg.r,
                                  self.config.control.substeps)
            self.stabilizer = self.planner = SlopePlanner(setting, self.pinned, self.model_plant, self.orbit, self.lqr,
                                                          cfg.identify_slope, self.dt)
        if self.config.learning.model.learn:  # per-seed plans, re-planned on the model each seed learns
            self._build_model_planner(motion, lead, blend)
        log.info("zero-dynamics orbit: torso %.4f .. %.4f rad, closed-loop monodromy radius %.3g (open loop %.3g)",
                 self.orbit.th[:, -1].min(), self.orbit.th[:, -1].max(), self.lqr.spectral_radius,
                 self.lqr.open_loop_radius)

    def _build_model_planner(self, motion: LegMotion, lead: float, blend: float) -> None:
        """``learning.model.learn``: the model planner (fel.walker.model_plans), its plans built as the first."""
        source, cfg, model = self.config.source, self.walker.stabilizer, self.config.learning.model
        setting = PlanSetting(self.robot.model, self._make_pinned, self._make_plant, motion, self.walker.first_stance,
                              self.primitive.steps, np.array(cfg.q), cfg.r, self.config.control.substeps, lead=lead,
                              blend=blend, actuation=self._lqr_actuation)
        assert self.orbit is not None and self.lqr is not None
        self.stabilizer = self.planner = ModelPlanner(setting, self.pinned, self.model_plant, self.orbit, self.lqr,
                                                      self.robot, model, walker_bodies(model, self.robot, source),
                                                      self.dt, self.torso, self.config.plant.latency_steps)

    def _post_impact_blend(self) -> float:
        """[s] the orbit's post-impact correction (fel.walker.landing.post_impact_correction): with the touchdown
        switch ``walker.stabilizer.post_impact_blend`` (default 0.1 s), at most a step less two control periods (it
        must be nil by the step's landing step); none with the clock's."""
        blend = self.walker.stabilizer.post_impact_blend
        key = "walker.stabilizer.post_impact_blend"
        if self.walker.switch != "touchdown":
            if blend is not None:
                raise ConfigError(self.config.source, key, "the post-impact correction is the touchdown switch's",
                                  "remove the key, or set 'walker.contact.switch: touchdown'")
            return 0.0
        if self.config.control.feedforward != "midpoint":
            raise ConfigError(self.config.source, "control.feedforward", "the orbit's post-impact correction and "
                              "its landing step's held torque are at the holds' middles",
                              "use 'feedforward: midpoint' with the touchdown switch")
        blend = DEFAULT_POST_IMPACT_BLEND if blend is None else blend
        longest = self.period / 2 - 2 * self.dt
        if blend > longest:
            raise ConfigError(self.config.source, key, f"{blend} s does not end before the step's landing step "
                              f"(a step is {self.period / 2} s)", f"give at most {longest:.4g}")
        return blend

    def _make_pinned(self, model) -> PinnedStance:  # on the controller's model, the world's, or a re-plan's
        return PinnedStance(model, self._base, dict(self._hips), self.feet)

    def _make_plant(self, model, pinned: PinnedStance, friction: Friction | None = None) -> WalkerPlant:
        return WalkerPlant(model, pinned, self.feet, self.walker.solver, self.walker.impact, friction)

    def _closed_loop_jacobian(self, rollout: WalkerRollout, delivered: np.ndarray, k: int) -> np.ndarray:
        """``-de_k/dtheta`` (S, n, n_basis) through the LQR's linearized closed loop (``stabilizer.gradient:
        closed_loop``): ``S_k = dx_k/dtheta`` carried from step to step, ``S_{k+1} = (A_k - B_k K_k) S_k + B_k dh_k``
        with ``dh_k`` the actuators' share (T) of this step's feedforward sensitivity, and
        ``de_k = -B_theta K_k S_k``."""
        sens = rollout.state_sensitivity
        assert self.lqr is not None and sens is not None
        groups = [(self.lqr, slice(None))] if self.planner is None else [
            (plan.lqr, seeds) for plan, seeds in self.planner.groups()]
        jac, hips = np.zeros_like(delivered), self.mapping @ delivered  # (m, n) @ (S, n, n_basis)
        for lqr, seeds in groups:
            jac[seeds], sens[seeds] = closed_loop_step(lqr, k, sens[seeds], hips[seeds])
        return jac

    def _limit_feedback(self, rollout: WalkerRollout, u_fb: np.ndarray, stance: str, cone: ConeLimiter,
                        q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``u_fb`` scaled into the cone the controller assumes, at its measured state ``q, v`` (S, nv)."""
        forces, scaled = self._actuator_forces[stance], u_fb.copy()
        tau_ff, tau = ((rollout.u_ff @ self.mapping.T) @ forces.T, ((rollout.u_ff + u_fb) @ self.mapping.T) @ forces.T)
        seeds = np.flatnonzero(rollout.status.active).tolist()
        plants = [self.model_plant if self.planner is None else self.planner.of_seed[s].plant for s in seeds]
        scale = cone.limit_many(seeds, plants, self.model_plant, stance, q, v, tau_ff, tau)
        scaled[seeds] *= scale[:, None]
        return scaled
