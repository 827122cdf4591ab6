"""The world a batch of seeds acts on: an engine, the latency of the torque, noise on the measurement, and changes of
the robot from given cycles on (``plant:``, :mod:`fel.config.plant`).

The controller's side of one control step k is::

    q_m, v_m = world.measure()        # the measured state [rad, rad/s] (S, nv): true state + noise
    world.apply(tau)                  # the torque [N m] (S, nv) computed from that measurement

- **Latency** (``latency_steps = L``): the torque computed at step k acts over step k + L. Before the first command
  has arrived, the plant holds that first command (the robot is assumed held there before the run starts).
- **Noise** (``noise: {q_std, v_std}``): white Gaussian noise on every measurement, drawn per cycle from the seed's own
  generator ``numpy.random.default_rng(SeedSequence([seed, NOISE_STREAM]))``: reproducible, and a seed's noise does
  not depend on the other seeds of its batch.
- **Changes** (``changes: [{cycle: K, ...}]``): from cycle K on the engine integrates the changed robot; the
  controller is not told.
"""

from __future__ import annotations

import logging
import tempfile
from collections import deque
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fel.config.core import ExperimentConfig
from fel.config.plant import JointFriction, Perturbation, PlantConfig
from fel.config.walker_checks import check_late_changes
from fel.errors import ConfigError, FelError, did_you_mean
from fel.model.robot import Robot
from fel.model.urdf import resolve_urdf
from fel.plant.description import perturbed_urdf
from fel.plant.engine import Engine

log = logging.getLogger(__name__)

NOISE_STREAM = 0x6E6F6973  # "nois": the noise's stream of a seed, apart from the stream of its initial weights
RK4_LIMIT = 2.78  # |h lambda| at which RK4 stops being stable on a real decay


class World:
    """S copies of the world's robot as the controller meets it (see the module docstring).

    Args:
        plant: the ``plant:`` section.
        make_engine: builds the engine for a perturbation of the robot (S copies).
        seeds: the batch's seeds (for the noise).
        nv: velocity coordinates.
        dt: control period [s]; substeps: integration steps per period.
    """

    def __init__(self, plant: PlantConfig, make_engine: Callable[[Perturbation], Engine], seeds: list[int], nv: int,
                 dt: float, substeps: int):
        self.plant = plant
        self._make_engine = make_engine
        self._perturbation = plant.perturbation_at(0)
        self.engine = make_engine(self._perturbation)
        self.seeds = list(seeds)
        self.nv, self.dt, self.substeps = nv, dt, substeps
        self.q = np.zeros((len(seeds), nv))  # the true state
        self.v = np.zeros((len(seeds), nv))
        self.noise = MeasurementNoise(plant.q_std, plant.v_std, seeds, nv)
        self.delay = TorqueDelay(plant.latency_steps)
        self._step = 0

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put every copy at ``q, v`` (S, nv)."""
        self.q, self.v = np.array(q, dtype=float), np.array(v, dtype=float)

    def park(self, stopped: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
        """Put the copies of the stopped seeds (mask (S,)) at ``q, v`` (S, nv), where their dynamics are harmless."""
        self.q[stopped], self.v[stopped] = q[stopped], v[stopped]

    def begin_cycle(self, cycle: int, steps: int) -> None:
        """Cycle ``cycle`` of ``steps`` control steps starts: changes of the robot take effect, noise is drawn."""
        perturbation = self.plant.perturbation_at(cycle)
        if perturbation != self._perturbation:
            log.info("cycle %d: the plant changes to %s", cycle, perturbation)
            self._perturbation = perturbation
            self.engine = self._make_engine(perturbation)
        self._step = 0
        self.noise.draw(steps)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured state of this step, ``(q, v)`` (S, nv). Without noise these are the true state's own arrays
        (they change when the world steps: copy what you keep)."""
        return self.noise.measure(self.q, self.v, self._step)

    def apply(self, tau: np.ndarray) -> None:
        """Hold the torque commanded at this step (S, nv) [N m]; with latency, the one commanded L steps ago."""
        self.engine.step(self.q, self.v, self.delay(tau), self.dt, self.substeps)
        self._step += 1


class MeasurementNoise:
    """White Gaussian noise on the measured state of S seeds (``plant.noise``; the arms' :class:`World` and the
    walkers' world share it): ``q_std`` [rad] (or [m] on a prismatic joint) and ``v_std`` [rad/s] on every
    coordinate, drawn per cycle from each seed's own generator ``default_rng(SeedSequence([seed, NOISE_STREAM]))``.

    Args:
        q_std, v_std: the standard deviations; seeds: the batch's seeds; nv: coordinates.
    """

    def __init__(self, q_std: float, v_std: float, seeds: list[int], nv: int):
        self.nv = nv
        self.noisy = q_std > 0 or v_std > 0
        self._scale = np.concatenate([np.full(nv, q_std), np.full(nv, v_std)])
        self._rngs = [np.random.default_rng(np.random.SeedSequence([int(s), NOISE_STREAM])) for s in seeds]
        self._noise: np.ndarray | None = None

    def draw(self, steps: int) -> None:
        """A cycle of ``steps`` control steps starts: its noise, one row per step and one for the state the cycle
        ends in (nothing is drawn without noise)."""
        if self.noisy:
            self._noise = np.stack([rng.standard_normal((steps + 1, 2 * self.nv)) * self._scale for rng in self._rngs])

    def measure(self, q: np.ndarray, v: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """The measurement of the true state ``q, v`` (S, nv) at ``step`` of the cycle: without noise, ``q`` and
        ``v`` themselves (not copies)."""
        if self._noise is None:
            return q, v
        noise = self._noise[:, step]
        return q + noise[:, :self.nv], v + noise[:, self.nv:]


class TorqueDelay:
    """The latency of the torque (``plant.latency_steps = L``): called with the torque commanded at step k, it
    returns the one commanded at step k - L; before the first command has arrived, that first command (the robot is
    assumed held there before the run starts). With L = 0 it returns its argument itself."""

    def __init__(self, steps: int):
        self.steps = int(steps)
        self._pending: deque[np.ndarray] = deque()

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        if not self.steps:
            return tau
        if not self._pending:
            self._pending.extend(np.array(tau, dtype=float) for _ in range(self.steps))
        self._pending.append(np.array(tau, dtype=float))
        return self._pending.popleft()


def friction_arrays(plant: PlantConfig, perturbation: Perturbation, robot: Robot, source: str | None,
                    key: str = "plant", star: tuple[str, ...] | None = None
                    ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Each joint's ``(viscous, coulomb)`` (nv,) [N m s/rad], [N m] of ``perturbation.friction``, ``"*"`` standing
    for every joint not named, or only for the joints ``star`` (a walker's: not its base); ``(None, None)`` without
    friction. A name that is not a movable joint is refused (``<key>.friction.<name>``)."""
    entries = dict(perturbation.friction)
    if not entries:
        return None, None
    for name in entries:
        if name != "*" and name not in robot.joint_names:
            raise ConfigError(source, f"{key}.friction.{name}", f"joint '{name}' is not a movable joint of "
                                                                f"{robot.urdf.name}"
                                                                f"{did_you_mean(name, robot.joint_names)}",
                              f"valid joints: {', '.join(robot.joint_names)}, or \"*\" for every joint")
    default = entries.get("*", JointFriction())
    per_joint = [entries.get(name, default if star is None or name in star else JointFriction())
                 for name in robot.joint_names]
    viscous = np.array([f.viscous for f in per_joint])
    coulomb = np.array([f.coulomb for f in per_joint])
    return viscous, coulomb


FRICTION_CHECK_CONFIGURATIONS = 16  # random configurations (besides the neutral one) the friction check looks at


def friction_rates(robot: Robot, slope: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fastest decay rate [1/s] the friction's slope ``D = diag(slope)`` [N m s/rad] gives the joints,
    ``lambda_max(M(q)^-1 D)``, at the neutral configuration and ``FRICTION_CHECK_CONFIGURATIONS`` configurations
    drawn uniformly within +-pi (a fixed generator): ``(rates (P,), configurations (P, nv))``."""
    rng = np.random.default_rng(0)
    points = np.vstack([robot.neutral()[None], rng.uniform(-np.pi, np.pi, (FRICTION_CHECK_CONFIGURATIONS, robot.nv))])
    root = np.sqrt(slope)
    rates = np.empty(len(points))
    for i, q in enumerate(points):  # M^-1 D is similar to the symmetric D^1/2 M^-1 D^1/2
        minv = np.linalg.inv(robot.mass_matrix(q))
        rates[i] = float(np.linalg.eigvalsh(root[:, None] * minv * root[None, :]).max())
    return rates, points


def check_friction_step(plant: PlantConfig, robot: Robot, viscous: np.ndarray, coulomb: np.ndarray, h: float,
                        substeps: int, source: str | None, key: str) -> None:
    """RK4 must integrate the friction's decay: near rest the friction torque is ``D v`` with
    ``D = diag(viscous + coulomb / v_s)``, so ``v`` decays at the rates of ``M^-1 D``, and RK4 at the substep ``h``
    is stable on a real decay ``lambda`` only while ``h lambda < RK4_LIMIT``. Checked at several configurations (the
    mass matrix varies); the refusal gives the smoothing ``v_s`` and the substeps that pass."""
    rates, points = friction_rates(robot, viscous + coulomb / plant.friction_smoothing)
    worst = int(np.argmax(rates))
    if h * rates[worst] < RK4_LIMIT:
        return
    fixes = []
    if np.any(coulomb > 0) and h * friction_rates(robot, viscous)[0].max() < RK4_LIMIT:
        low, high = plant.friction_smoothing, plant.friction_smoothing
        while h * friction_rates(robot, viscous + coulomb / high)[0].max() >= RK4_LIMIT:
            low, high = high, 2.0 * high
        for _ in range(40):  # bisection for the smallest smoothing that passes (the rate falls as v_s grows)
            middle = 0.5 * (low + high)
            if h * friction_rates(robot, viscous + coulomb / middle)[0].max() < RK4_LIMIT:
                high = middle
            else:
                low = middle
        fixes.append(f"raise plant.friction_smoothing to {1.05 * high:.3g} rad/s or more")
    needed = int(np.floor(h * substeps * rates[worst] / RK4_LIMIT)) + 1
    fixes.append(f"raise control.substeps to {needed} or more")
    slope = float(np.max(viscous + coulomb / plant.friction_smoothing))
    raise ConfigError(source, f"{key}.friction",
                      f"the friction's slope near rest (viscous + coulomb / friction_smoothing, up to {slope:.4g} "
                      f"N m s/rad) makes the joints' velocity decay at {rates[worst]:.4g} 1/s (lambda_max(M^-1 D) at "
                      f"q = {np.round(points[worst], 3).tolist()}): too fast for RK4 at a substep of {h:.4g} s "
                      f"(h lambda = {h * rates[worst]:.3g} >= {RK4_LIMIT})", ", or ".join(fixes))


def is_model_robot(plant: PlantConfig, perturbation: Perturbation) -> bool:
    """Whether the world's robot under ``perturbation`` is the model's own (no ``plant.urdf``, ``mass_scale`` or
    ``payload``): then :func:`plant_robot` is not needed (friction aside, which acts in the engine)."""
    return plant.urdf is None and not perturbation.mass_scale and perturbation.payload is None


def plant_robot(config: ExperimentConfig, perturbation: Perturbation, model: Robot, key: str) -> tuple[Robot, str]:
    """The world's robot as a checked :class:`Robot` and its URDF text. The plant's own URDF is loaded (and so
    checked, its errors naming that file) before the perturbation is written into it."""
    plant = config.plant
    if plant.urdf is None:
        path = model.urdf
    else:
        path, _ = resolve_urdf(plant.urdf, config.source, "plant.urdf")
        if not path.is_file():
            raise ConfigError(config.source, "plant.urdf", f"the plant's URDF file not found: {path}",
                              "give an existing file, or remove plant.urdf to integrate robot.urdf")
        Robot(path, source=config.source)
    text = perturbed_urdf(path, perturbation, config.source, key)
    with tempfile.TemporaryDirectory() as folder:
        written = Path(folder) / path.name
        written.write_text(text)
        try:
            robot = Robot(written, source=config.source)
        except FelError as exc:  # the written file is gone when the user reads this: name the key and the values
            raise ConfigError(config.source, _perturbed_key(perturbation, key),
                              f"the plant's robot ({path.name} with {_perturbation_text(perturbation)}) is not a "
                              f"valid robot: {getattr(exc, 'problem', exc)}",
                              "give a physical payload (mass [kg] > 0 and a centre of mass [m] in the link's "
                              "frame of a size like the robot's) and mass scalings like 0.5 or 2") from None
    if robot.joint_names != model.joint_names:
        raise ConfigError(config.source, "plant.urdf", f"the plant's URDF {path.name} has the movable joints "
                                                       f"{robot.joint_names}, the model's {model.urdf.name} has "
                                                       f"{model.joint_names}",
                          "give the plant a URDF of the same robot: the same movable joints, by name, in the same "
                          "order")
    _check_joint_kinds(config, robot, model, path)
    return robot, text


def _perturbed_key(perturbation: Perturbation, key: str) -> str:
    """The key under ``key`` (``plant`` or ``plant.changes[i]``) whose value made the plant's robot."""
    return f"{key}.payload" if perturbation.payload is not None and not perturbation.mass_scale else \
        f"{key}.mass_scale" if perturbation.payload is None else key


def _perturbation_text(perturbation: Perturbation) -> str:
    parts = [f"mass_scale {dict(perturbation.mass_scale)}"] if perturbation.mass_scale else []
    if perturbation.payload is not None:
        p = perturbation.payload
        parts.append(f"a payload of {p.mass:g} kg at {list(p.com)} m on {p.frame}")
    return " and ".join(parts) or "no perturbation"


def _joint_kinds(robot: Robot) -> list[str]:
    """Each movable joint's kind, ``revolute`` (an angle [rad], a torque [N m]) or ``prismatic`` (a length [m], a force
    [N]), in joint order."""
    return ["prismatic" if robot.is_prismatic(robot.model.joints[j].idx_v) else "revolute"
            for j in range(1, robot.model.njoints)]


def _check_joint_kinds(config: ExperimentConfig, robot: Robot, model: Robot, path: Path) -> None:
    """The plant's joints must move as the model's do: a prismatic joint where the model has a revolute one would
    be driven by torques sized for an angle (and its state read in other units)."""
    for name, plant_kind, model_kind in zip(model.joint_names, _joint_kinds(robot), _joint_kinds(model)):
        if plant_kind != model_kind:
            raise ConfigError(config.source, "plant.urdf", f"joint '{name}' is {plant_kind} in the plant's URDF "
                                                           f"{path.name} and {model_kind} in the model's "
                                                           f"{model.urdf.name}",
                              f"make '{name}' {model_kind} in {path.name} (the plant's joints must be of the model's "
                              "types), or give the model the plant's joint")


def perturbation_key(plant: PlantConfig, perturbation: Perturbation) -> str:
    """The config key a perturbation comes from, for messages: ``plant`` or ``plant.changes[i]``."""
    if perturbation is plant.initial:
        return "plant"
    for i in reversed(range(len(plant.changes))):
        if plant.perturbation_at(plant.changes[i].cycle) == perturbation:
            return f"plant.changes[{i}]"
    return "plant"


def engine_factory(config: ExperimentConfig, model: Robot, n_copies: int) -> Callable[[Perturbation], Engine]:
    """A function that builds the world's engine for a perturbation of the robot, checking it first."""
    plant = config.plant
    substeps = config.control.substeps
    h = 1.0 / config.control.rate_hz / substeps

    def make(perturbation: Perturbation) -> Engine:
        key = perturbation_key(plant, perturbation)
        plain = is_model_robot(plant, perturbation)
        robot, text = (model, None) if plain else plant_robot(config, perturbation, model, key)
        viscous, coulomb = friction_arrays(plant, perturbation, robot, config.source, key)
        if viscous is not None and coulomb is not None:
            check_friction_step(plant, robot, viscous, coulomb, h, substeps, config.source, key)
        if plant.engine == "mujoco":
            from fel.plant.mujoco_plant import MujocoEngine, require_mujoco  # optional: pip install '.[mujoco]'

            require_mujoco(config.source)
            if text is None:
                text = robot.urdf.read_text()
            return MujocoEngine(text, robot, n_copies, viscous, coulomb, plant.friction_smoothing)
        from fel.plant.pinocchio_plant import PinocchioEngine

        return PinocchioEngine(robot.model, n_copies, viscous, coulomb, plant.friction_smoothing)

    return make


def check_changes(config: ExperimentConfig, cycles: int) -> None:
    """A change of the plant at or past the last cycle of a ``cycles``-cycle run would never happen: refused; so is
    a walker's change of the ground at or after the run's end (:func:`fel.config.walker.check_late_changes`)."""
    check_late_changes(config, cycles)
    late = [c.cycle for c in config.plant.changes if c.cycle >= cycles]
    if late:
        raise ConfigError(config.source, "plant.changes", f"changes at cycles {late} come after the last cycle "
                                                          f"({cycles - 1}) of a {cycles}-cycle run: they would never "
                                                          "happen", "move them before the end, or run more cycles "
                                                                    "(run.cycles, --cycles)")


def check_plant(config: ExperimentConfig, model: Robot, cycles: int | None = None) -> None:
    """Build every robot the plant will be (initial and after each change) once, so that a bad name or value fails
    before anything is simulated; with ``cycles``, a change past that run's last cycle is refused too
    (:func:`check_changes`)."""
    plant = config.plant
    if cycles is not None:
        check_changes(config, cycles)
    make = engine_factory(config, model, 1)
    make(plant.initial)
    for change in plant.changes:
        make(plant.perturbation_at(change.cycle))


def build_world(config: ExperimentConfig, model: Robot, seeds: list[int]) -> World:
    """The world a batch of seeds acts on, as the config's ``plant:`` section describes it."""
    make = engine_factory(config, model, len(seeds))
    return World(config.plant, make, seeds, model.nv, 1.0 / config.control.rate_hz, config.control.substeps)
