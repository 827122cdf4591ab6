"""Experiment configuration: YAML in, validated dataclasses out.

A config file names a robot (URDF), gives every actuated joint a *role* (``track`` or ``stabilize``) with PD gains and
the initialization of its rhythmic primitive, and sets the control rate, the learning rule and the run length. Every
key is checked: unknown keys, wrong types and impossible values raise :class:`~fel.errors.ConfigError` naming the file,
the key path and the fix. Numbers may be written as expressions of ``pi`` (``pi/2``, ``2*pi/3``).

The resolved config (defaults filled in, paths made absolute) is what a run writes beside its results.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from fel.config.ilc import IlcConfig, parse_ilc
from fel.config.joints import JointConfig, joint_dict, parse_joint
from fel.config.model import ModelLearningConfig, parse_model
from fel.config.plant import PlantConfig, parse_plant
from fel.config.reader import Reader, apply_overrides, override_list, read_yaml
from fel.errors import ConfigError

log = logging.getLogger(__name__)

ERROR_SIGNALS = ("stabilizing", "all")
UPDATE_MODES = ("per_cycle", "online")
STEP_RULES = ("gauss_newton", "normalized", "constant")
GRADIENTS = ("mass_matrix", "full")
FEEDFORWARD_POINTS = ("sample", "midpoint")
METHODS = ("fel", "ilc")


@dataclass(frozen=True)
class PrimitiveConfig:
    """Rhythmic movement primitive hyper-parameters (paper Eq. 1)."""

    period: float | None = 1.0  # [s]; None: estimated from the demonstrations by Fourier analysis
    n_basis: int = 10
    alpha_z: float = 25.0  # [1]
    beta_z: float = 6.25  # [1]
    width: float | None = None  # von Mises concentration h [1]; None: (n_basis / (2 pi))^2


@dataclass(frozen=True)
class RobotConfig:
    urdf: str  # absolute path after resolution
    package_dirs: tuple[str, ...] = ()
    root_joint: str | None = None


@dataclass(frozen=True)
class ControlConfig:
    rate_hz: float = 100.0  # control (zero-order hold) rate [Hz]
    substeps: int = 2  # RK4 steps of the plant per control interval
    feedforward: str = "midpoint"  # u_ff at the sample ("sample", the paper) or at the interval's middle ("midpoint")


@dataclass(frozen=True)
class StepConfig:
    """The update rule. ``gauss_newton``: Levenberg-Marquardt on the closed-loop model (fel.learning.gauss_newton);
    ``normalized``: Eq. 10 with ``alpha_h = eta_h / lambda_max(sum_k J_k^T J_k)``; ``constant``: Eq. 10 with
    ``alpha_h``."""

    rule: str = "gauss_newton"
    eta: float = 0.5  # [1] (normalized)
    alpha: float = 0.0  # (constant) [rad^2 / (N^2 m^2)]: theta [rad] per (J [N m/rad] times e [N m])
    decay_cycles: float | None = None  # h_0 in alpha_h = alpha_0 / (1 + h / h_0); None: constant
    damping: float = 1e-3  # (gauss_newton) initial relative damping mu [1]
    max_change: float | None = 0.2  # (gauss_newton) largest change of a learning joint's q_d per cycle [rad]
    undo: bool = False  # (gauss_newton) take back a step that raised the cost
    rest_below: float | None = None  # (gauss_newton, per cycle) a seed rests below this predicted gain [1]; None: never


@dataclass(frozen=True)
class LearningConfig:
    error: str = "stabilizing"
    update: str = "per_cycle"
    gradient: str = "full"
    skip_cycles: int = 1
    step: StepConfig = field(default_factory=StepConfig)
    target_weight: float = 0.01  # w_j / Kp_j of the prior on the forward trajectory's stabilized coordinates [1]
    target_weight_start: float = 1.0  # w_j / Kp_j in the first learning cycle, fading to target_weight [1]
    target_weight_halflife: float = 2.0  # learning cycles in which the excess over target_weight halves [cycles]
    method: str = "fel"  # "fel": feedback error learning of theta; "ilc": a learned torque (fel.learning.ilc)
    ilc: IlcConfig = field(default_factory=IlcConfig)
    model: ModelLearningConfig = field(default_factory=ModelLearningConfig)


@dataclass(frozen=True)
class RunConfig:
    cycles: int = 500
    seeds: int = 20
    seed: int = 0
    save_cycles: tuple[str, ...] = ("first", "last")
    max_angle_error: float = 1.5  # [rad] a stabilized angle farther than this from its target counts as diverged


@dataclass(frozen=True)
class ExperimentConfig:
    name: str
    source: str  # the YAML file this came from
    robot: RobotConfig
    primitive: PrimitiveConfig
    joints: tuple[JointConfig, ...]
    control: ControlConfig
    learning: LearningConfig
    run: RunConfig
    walker: Any = None  # the ``walker`` section (legged robots, see fel.walker), parsed by that module
    walker_source: Any = None  # that section as written (for the resolved config)
    plant: PlantConfig = field(default_factory=PlantConfig)  # the world, if not the model (fel.config.plant)

    def to_dict(self) -> dict[str, Any]:
        """The resolved config in the input schema (defaults filled in, paths absolute): ``parse_config`` reads it
        back to the same experiment, so a run folder's config.yaml can be run again."""
        data = {
            "name": self.name,
            "robot": {"urdf": self.robot.urdf, "package_dirs": list(self.robot.package_dirs),
                      "root_joint": self.robot.root_joint},
            "primitive": asdict(self.primitive),
            "joints": {joint.name: joint_dict(joint) for joint in self.joints},
            "control": asdict(self.control),
            "learning": asdict(self.learning),
            "run": {"cycles": self.run.cycles, "seeds": self.run.seeds, "seed": self.run.seed,
                    "save_cycles": [c if c in ("first", "last") else int(c) for c in self.run.save_cycles],
                    "max_angle_error": self.run.max_angle_error},
        }
        if self.walker_source is not None:
            data["walker"] = copy.deepcopy(self.walker_source)
        if self.plant != PlantConfig():
            data["plant"] = self.plant.to_dict()
        return _plain(data)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# --------------------------------------------------------------------------------------------------------------------
# Sections


TOP_KEYS = ("name", "robot", "primitive", "joints", "control", "learning", "run", "walker", "plant")


def parse_config(data: Any, source: str, base_dir: Path) -> ExperimentConfig:
    """Validate a config mapping (as read from YAML) and return the experiment it describes.

    Args:
        data: The YAML document.
        source: File name used in error messages.
        base_dir: Directory that relative paths (URDF, demonstrations) are resolved against.
    """
    reader = Reader(source)
    top = reader.mapping(data, "", TOP_KEYS)
    name = _run_name(reader, reader.string(top, "name", "", Path(source).stem))
    robot = _parse_robot(reader, top.get("robot"), base_dir)
    primitive = _parse_primitive(reader, top.get("primitive"))
    joints_raw = top.get("joints")
    if not isinstance(joints_raw, dict) or not joints_raw:
        raise reader.error("joints", "expected a mapping from joint names to their role, gains and primitive",
                           "add e.g. 'joints: {shoulder: {role: track, kp: 100, kd: 10, init: {...}}}'")
    for name_ in joints_raw:
        if not isinstance(name_, str) or not name_.isprintable():
            raise reader.error("joints", f"joint name {name_!r} is not a printable string",
                               "write the URDF joint's name")
    joints = tuple(parse_joint(reader, str(name_), body, base_dir) for name_, body in joints_raw.items())
    if not any(j.learn for j in joints):
        raise reader.error("joints", "no joint has 'learn: true', so nothing would be learned",
                           "set 'learn: true' on the joint(s) whose primitive should adapt")
    control = _parse_control(reader, top.get("control"))
    learning = _parse_learning(reader, top.get("learning"), walker=top.get("walker") is not None)
    run = _parse_run(reader, top.get("run"))
    if learning.update == "online" and learning.skip_cycles < 1:
        raise reader.error("learning.skip_cycles", "online updates need at least 1 skipped cycle: its steps measure "
                                                   "the curvature that normalizes the step", "set skip_cycles: 1")
    if learning.skip_cycles >= run.cycles:
        raise reader.error("learning.skip_cycles", f"{learning.skip_cycles} skipped cycles leave none of the "
                                                   f"{run.cycles} cycles to learn in", "lower it or run more cycles")
    if learning.method == "ilc" and top.get("walker") is not None:
        raise reader.error("learning.method", "ILC is implemented for fixed-base robots only: the walker's plant "
                                              "(stance switches, actuator map) adds no learned feedforward torque and "
                                              "has no linearization of its cycle yet",
                           "use 'method: fel' for a walker")
    if learning.method == "ilc" and learning.update != "per_cycle":
        raise reader.error("learning.update", "ILC updates its torque once per cycle, from the whole cycle",
                           "remove 'update' or set 'update: per_cycle' with 'method: ilc'")
    if learning.method == "ilc":
        _check_ilc(reader, learning.ilc, control.rate_hz, primitive.period)
    walker = None
    if top.get("walker") is not None:
        from fel.config.walker import parse_walker  # legged robots: contact, gait clock, actuation

        walker = parse_walker(reader, top["walker"], base_dir)
    return ExperimentConfig(name=name, source=source, robot=robot, primitive=primitive, joints=joints,
                            control=control, learning=learning, run=run, walker=walker,
                            walker_source=copy.deepcopy(top.get("walker")),
                            plant=parse_plant(reader, top.get("plant"), base_dir))


def _check_ilc(reader: Reader, ilc: IlcConfig, rate_hz: float, period: float | None) -> None:
    """ILC settings that would do nothing: a cutoff above the Nyquist frequency (it removes no harmonic), a
    lead of a whole cycle or more (the shift wraps around the cycle)."""
    if ilc.cutoff_hz is not None and ilc.cutoff_hz > rate_hz / 2:
        raise reader.error("learning.ilc.cutoff_hz", f"{ilc.cutoff_hz:g} Hz is above the Nyquist frequency "
                                                     f"{rate_hz / 2:g} Hz of control.rate_hz = {rate_hz:g}, so the "
                                                     "filter would remove nothing",
                           f"set it to {rate_hz / 2:g} Hz or below, or 'cutoff_hz: null' to keep every harmonic")
    steps = None if period is None else round(period * rate_hz)
    if steps is not None and ilc.lead >= steps:
        raise reader.error("learning.ilc.lead", f"a lead of {ilc.lead} steps is a cycle or more ({steps} steps of "
                                                f"{period:g} s at {rate_hz:g} Hz): the shift wraps around the cycle",
                           f"use a lead below {steps} steps (1 for the one-step delay of a torque)")


def _run_name(reader: Reader, name: str) -> str:
    """``name`` names a folder under ``runs/``: one plain file name, no path."""
    if "/" in name or "\\" in name or name in (".", "..") or name.startswith(".") or len(name) > 200:
        raise reader.error("name", f"{name!r} is not a plain folder name: the run folder is runs/<name>-<date>-<time>",
                           "use letters, digits, '-' and '_' (no '/', no leading '.'); to write elsewhere, pass --out")
    return name


def _parse_robot(reader: Reader, raw: Any, base_dir: Path) -> RobotConfig:
    robot_raw = reader.mapping(raw, "robot", ("urdf", "package_dirs", "root_joint"))
    urdf = reader.string(robot_raw, "urdf", "robot")
    if not urdf.startswith("example-robot-data:"):
        urdf_path = Path(urdf) if Path(urdf).is_absolute() else base_dir / urdf
        if not urdf_path.is_file():
            raise reader.error("robot.urdf", f"URDF file not found: {urdf_path}",
                               "give a path relative to the config file, e.g. '../robots/two_link_arm.urdf'")
        urdf = str(urdf_path.resolve())
    package_dirs_raw = robot_raw.get("package_dirs", [])
    if not isinstance(package_dirs_raw, list) or not all(isinstance(p, str) for p in package_dirs_raw):
        raise reader.error("robot.package_dirs", f"expected a list of paths, got {package_dirs_raw!r}")
    package_dirs = tuple(str((base_dir / p).resolve()) if not Path(p).is_absolute() else p for p in package_dirs_raw)
    return RobotConfig(urdf=urdf, package_dirs=package_dirs,
                       root_joint=reader.string(robot_raw, "root_joint", "robot", None, allow_none=True))


def _parse_primitive(reader: Reader, raw: Any) -> PrimitiveConfig:
    prim_raw = reader.mapping(raw, "primitive", ("period", "n_basis", "alpha_z", "beta_z", "width"))
    return PrimitiveConfig(
        period=reader.number(prim_raw, "period", "primitive", 1.0, positive=True, allow_none=True),
        n_basis=reader.integer(prim_raw, "n_basis", "primitive", 10, minimum=2),
        alpha_z=reader.number(prim_raw, "alpha_z", "primitive", 25.0, positive=True),
        beta_z=reader.number(prim_raw, "beta_z", "primitive", 6.25, positive=True),
        width=reader.number(prim_raw, "width", "primitive", None, positive=True, allow_none=True),
    )


def _parse_control(reader: Reader, raw: Any) -> ControlConfig:
    ctrl_raw = reader.mapping(raw, "control", ("rate_hz", "substeps", "feedforward"))
    return ControlConfig(rate_hz=reader.number(ctrl_raw, "rate_hz", "control", 100.0, positive=True),
                         substeps=reader.integer(ctrl_raw, "substeps", "control", 2, minimum=1),
                         feedforward=reader.choice(ctrl_raw, "feedforward", "control", FEEDFORWARD_POINTS,
                                                   "midpoint"))


def _parse_learning(reader: Reader, raw: Any, walker: bool = False) -> LearningConfig:
    learn_raw = reader.mapping(raw, "learning", ("error", "update", "gradient", "skip_cycles", "step",
                                                 "target_weight", "target_weight_start",
                                                 "target_weight_halflife", "method", "ilc", "model"))
    step_raw = reader.mapping(learn_raw.get("step"), "learning.step", ("rule", "eta", "alpha", "decay_cycles",
                                                                       "damping", "max_change", "undo",
                                                                       "rest_below"))
    step = StepConfig(rule=reader.choice(step_raw, "rule", "learning.step", STEP_RULES, "gauss_newton"),
                      eta=reader.number(step_raw, "eta", "learning.step", 0.5, positive=True),
                      alpha=reader.number(step_raw, "alpha", "learning.step", 0.0, nonnegative=True),
                      decay_cycles=reader.number(step_raw, "decay_cycles", "learning.step", None, positive=True,
                                                 allow_none=True),
                      damping=reader.number(step_raw, "damping", "learning.step", 1e-3, positive=True),
                      max_change=reader.number(step_raw, "max_change", "learning.step", 0.2, positive=True,
                                               allow_none=True),
                      undo=reader.boolean(step_raw, "undo", "learning.step", False),
                      rest_below=reader.number(step_raw, "rest_below", "learning.step", None, positive=True,
                                               allow_none=True))
    method = reader.choice(learn_raw, "method", "learning", METHODS, "fel")
    if step.rest_below is not None and step.rest_below >= 1:
        raise reader.error("learning.step.rest_below", f"must be a fraction below 1 of the cost, got {step.rest_below}",
                           "give a fraction such as 0.001, or null to linearize every cycle")
    if step.rest_below is not None and (step.rule != "gauss_newton" or learn_raw.get("method", "fel") != "fel"
                                        or learn_raw.get("update", "per_cycle") != "per_cycle"):
        log.warning("%s: learning.step.rest_below does nothing without 'rule: gauss_newton' and 'update: per_cycle' "
                    "(or with 'method: ilc'; set it to null to silence this)", reader.source)
    if step.rule == "constant" and step.alpha <= 0:
        raise reader.error("learning.step.alpha", "rule 'constant' needs a positive 'alpha'",
                           "set 'alpha', or use 'rule: normalized' with 'eta' (robot-independent)")
    return LearningConfig(
        error=reader.choice(learn_raw, "error", "learning", ERROR_SIGNALS, "stabilizing"),
        update=reader.choice(learn_raw, "update", "learning", UPDATE_MODES, "per_cycle"),
        gradient=reader.choice(learn_raw, "gradient", "learning", GRADIENTS, "full"),
        skip_cycles=reader.integer(learn_raw, "skip_cycles", "learning", 1, minimum=0),
        step=step,
        target_weight=reader.number(learn_raw, "target_weight", "learning", 0.01, nonnegative=True),
        target_weight_start=reader.number(learn_raw, "target_weight_start", "learning", 1.0, nonnegative=True),
        target_weight_halflife=reader.number(learn_raw, "target_weight_halflife", "learning", 2.0, positive=True),
        method=method,
        ilc=parse_ilc(reader, learn_raw.get("ilc")),
        model=parse_model(reader, learn_raw.get("model"), walker),
    )



def _parse_run(reader: Reader, raw: Any) -> RunConfig:
    run_raw = reader.mapping(raw, "run", ("cycles", "seeds", "seed", "save_cycles", "max_angle_error"))
    save = run_raw.get("save_cycles", ["first", "last"])
    if not isinstance(save, list) or not save:
        raise reader.error("run.save_cycles", f"expected a list such as [first, last, 10], got {save!r}")
    for item in save:
        if not (item in ("first", "last") or (isinstance(item, int) and not isinstance(item, bool) and item >= 0)):
            raise reader.error("run.save_cycles", f"entries must be 'first', 'last' or a cycle index >= 0; got "
                                                  f"{item!r}")
    return RunConfig(cycles=reader.integer(run_raw, "cycles", "run", 500, minimum=1),
                     seeds=reader.integer(run_raw, "seeds", "run", 20, minimum=1, maximum=2 ** 31),
                     seed=reader.integer(run_raw, "seed", "run", 0, minimum=0, maximum=2 ** 32 - 1),
                     save_cycles=tuple(str(s) for s in save),
                     max_angle_error=reader.number(run_raw, "max_angle_error", "run", 1.5, positive=True))


def load_config(path: str | Path, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read, override and validate an experiment config file."""
    if not isinstance(path, (str, Path)):
        raise ConfigError(None, None, f"the config path must be a file path (str or Path), got {path!r}",
                          "pass e.g. 'configs/arm.yaml'")
    path = Path(path)
    overrides = override_list(overrides, str(path))
    data = apply_overrides(read_yaml(path), overrides, str(path))
    return parse_config(data, str(path), path.resolve().parent)
