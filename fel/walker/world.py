"""The ``plant:`` keys of a walker's world (:mod:`fel.config.plant`), on both its grounds: fel's own (the pinned
stance foot, :class:`~fel.walker.plant.WalkerPlant`) and MuJoCo's (``plant.engine: mujoco``,
:class:`~fel.walker.mujoco_ground.MujocoGround`). The controller (stabilizer, orbit, LQR, pinned-stance feedforward,
learner) keeps the model's walker and is told none of this.

- ``urdf``, ``mass_scale``, ``payload``: the world's walker (:func:`fel.plant.world.plant_robot`).
- ``friction``: joint friction ``viscous v + coulomb tanh(v / friction_smoothing)`` in the plant only. ``"*"`` stands
  for the legs' joints (every joint but the three of the planar base: a base joint is no joint of the robot), a
  base joint gets friction only if named. On fel's ground it is subtracted from the torque at every RK4 stage, with
  the arms' step check (:func:`fel.plant.world.check_friction_step`; the free-floating walker's ``M^-1 D`` bounds the
  pinned one's rates, whose constrained inverse inertia is smaller); on MuJoCo's, the module docstring of
  :mod:`fel.walker.mujoco_ground` says how, and the check is that of its explicit Coulomb torque.
- ``latency_steps = L``: the joints' torque commanded at step k acts over step k + L (:class:`TorqueDelay`, the
  arms'); a push of ``walker.push`` is the world's and is not delayed.
- ``noise``: what the controller measures, ``q, v`` (S, nv; ``q_std`` [rad] on the angles and [m] on the base's two
  slides), gets white noise drawn per cycle from each seed's own stream (:class:`MeasurementNoise`, the arms'); the
  plant's state, the falls and contact checks (the world's judgement) and MuJoCo's foot switches (a force threshold:
  ``noise`` has no force term) do not.
- ``changes``: from cycle K the world integrates the changed walker: on fel's ground another WalkerPlant (its slope
  carried over), on MuJoCo's a rebuilt model with every seed's state carried over (:meth:`MujocoGround.rebuilt`).
  Every walker the changes make is built and checked when the experiment is.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from fel.config.core import ExperimentConfig
from fel.config.plant import Perturbation, PlantConfig
from fel.errors import ConfigError
from fel.model.robot import Robot
from fel.plant.engine import friction_coefficients
from fel.plant.world import (
    MeasurementNoise,
    TorqueDelay,
    check_friction_step,
    friction_arrays,
    friction_rates,
    is_model_robot,
    perturbation_key,
    plant_robot,
)
from fel.walker.mujoco_ground import SETTINGS, MujocoGround
from fel.walker.plant import Friction, WalkerPlant

__all__ = ["EXPLICIT_LIMIT", "WalkerWorld"]

log = logging.getLogger(__name__)

EXPLICIT_LIMIT = 2.0  # |h lambda| at which an explicit (Euler) step stops being stable on a real decay


@dataclass(frozen=True)
class _Walker:
    """The world's walker for one perturbation: its URDF text (MuJoCo's is built from it), its joint friction and
    fel's plant of it."""

    text: str
    friction: Friction | None
    plant: WalkerPlant


class WalkerWorld:
    """The world of a walker experiment (module docstring).

    Args:
        config: the experiment; robot: the model's walker; legs: the legs' joint names (what ``"*"`` covers).
        make_plant: ``(pin.Model, friction) -> WalkerPlant`` on the experiment's feet, solver and impact.
        model_plant: the model's own plant, the world's when the plant is the model.
    """

    def __init__(self, config: ExperimentConfig, robot: Robot, legs: tuple[str, ...],
                 make_plant: Callable[[pin.Model, Friction | None], WalkerPlant], model_plant: WalkerPlant):
        plant = config.plant
        self.plant_config: PlantConfig = plant
        self.mujoco = plant.engine == "mujoco"
        self.nv = robot.nv
        self._dt = 1.0 / config.control.rate_hz
        self._walkers: dict[Perturbation, _Walker] = {}
        for perturbation in [plant.initial] + [plant.perturbation_at(c.cycle) for c in plant.changes]:
            if perturbation not in self._walkers:
                self._walkers[perturbation] = self._build(config, robot, legs, perturbation, make_plant, model_plant)
        self._current = plant.initial
        self.noise = MeasurementNoise(0.0, 0.0, [], self.nv)
        self.delay = TorqueDelay(0)

    def _build(self, config, robot, legs, perturbation, make_plant, model_plant) -> _Walker:
        plant, source = config.plant, config.source
        key = perturbation_key(plant, perturbation)
        plain = is_model_robot(plant, perturbation)
        world, text = (robot, robot.urdf.read_text()) if plain else plant_robot(config, perturbation, robot, key)
        viscous, coulomb = friction_arrays(plant, perturbation, world, source, key, star=legs)
        arrays = friction_coefficients(viscous, coulomb, world.nv)
        friction = None if arrays is None else (*arrays, plant.friction_smoothing)
        if arrays is not None and self.mujoco:
            _check_explicit_coulomb(plant, world, arrays[1], source, key)
        elif arrays is not None:
            substeps = config.control.substeps
            check_friction_step(plant, world, *arrays, self._dt / substeps, substeps, source, key)
        walker = model_plant if plain and friction is None else make_plant(world.model, friction)
        return _Walker(text=text, friction=friction, plant=walker)

    def plant_at(self, cycle: int) -> WalkerPlant:
        """fel's plant of the world's walker during ``cycle``."""
        return self._walkers[self.plant_config.perturbation_at(cycle)].plant

    def start(self, seeds: list[int]) -> None:
        """A run of the batch ``seeds`` starts: the initial walker, the noise's streams, no torque in flight."""
        plant = self.plant_config
        self._current = plant.initial
        self.noise = MeasurementNoise(plant.q_std, plant.v_std, seeds, self.nv)
        self.delay = TorqueDelay(plant.latency_steps)

    def ground(self, joint_names: list[str], feet: dict[str, str], friction: float, n_seeds: int,
               source: str | None) -> MujocoGround:
        """MuJoCo's ground with the initial walker, for ``n_seeds`` walkers."""
        walker = self._walkers[self.plant_config.initial]
        return MujocoGround(walker.text, joint_names, feet, friction, n_seeds, source=source,
                            joint_friction=walker.friction)

    def begin_cycle(self, cycle: int, steps: int, plant: WalkerPlant, ground: MujocoGround | None
                    ) -> tuple[WalkerPlant, MujocoGround | None]:
        """Cycle ``cycle`` of ``steps`` control steps starts: its noise is drawn; from a change on, the changed
        walker's plant (the ground's slope carried over) and MuJoCo's ground rebuilt. Returns ``(plant, ground)``."""
        self.noise.draw(steps)
        perturbation = self.plant_config.perturbation_at(cycle)
        if perturbation == self._current:
            return plant, ground
        log.info("cycle %d: the walker's world changes to %s", cycle, perturbation)
        self._current = perturbation
        walker = self._walkers[perturbation]
        walker.plant.set_slope(plant.slope)
        if ground is not None:
            ground = ground.rebuilt(walker.text, walker.friction)
        return walker.plant, ground

    def measure(self, q: np.ndarray, v: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """What the controller measures of the true state ``q, v`` (S, nv) at ``step`` of the cycle (``q, v``
        themselves without noise)."""
        return self.noise.measure(q, v, step)


def _check_explicit_coulomb(plant: PlantConfig, robot: Robot, coulomb: np.ndarray, source: str | None,
                            key: str) -> None:
    """MuJoCo's ground applies the smoothed Coulomb torque explicitly at each of its steps ``h``
    (:data:`~fel.walker.mujoco_ground.SETTINGS`): near rest it is ``D v`` with ``D = diag(coulomb / v_s)``, and the
    explicit step is stable on the decay rates of ``M^-1 D`` only while ``h lambda < EXPLICIT_LIMIT`` (the viscous
    part is MuJoCo's damping, integrated implicitly: no limit)."""
    if not np.any(coulomb):
        return
    h, smoothing = SETTINGS["timestep"], plant.friction_smoothing
    rates, points = friction_rates(robot, coulomb / smoothing)
    worst = int(np.argmax(rates))
    if h * rates[worst] < EXPLICIT_LIMIT:
        return
    needed = 1.05 * smoothing * h * rates[worst] / EXPLICIT_LIMIT  # the rates fall as 1 / v_s
    raise ConfigError(source, f"{key}.friction",
                      f"the Coulomb friction's slope near rest (coulomb / friction_smoothing, up to "
                      f"{float(np.max(coulomb / smoothing)):.4g} N m s/rad) makes the joints' velocity decay at "
                      f"{rates[worst]:.4g} 1/s (lambda_max(M^-1 D) at q = {np.round(points[worst], 3).tolist()}): too "
                      f"fast for MuJoCo's explicit step of that torque at its timestep of {h:.4g} s (h lambda = "
                      f"{h * rates[worst]:.3g} >= {EXPLICIT_LIMIT})",
                      f"raise plant.friction_smoothing to {needed:.3g} rad/s or more")
