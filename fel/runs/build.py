"""The one place that knows every kind of experiment: a config's ``walker`` section picks the walker."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from fel.config.core import ExperimentConfig
from fel.errors import ConfigError
from fel.experiment import ExperimentBase, FixedBaseExperiment
from fel.experiment.base import SeedStatus
from fel.learning.model import learned_bodies
from fel.walker.experiment import WalkerExperiment
from fel.walker.ground import fall_reason


def build_experiment(config: ExperimentConfig, check: bool = True, shared: Any = None) -> ExperimentBase:
    """The experiment a config describes: a fixed-base robot (:class:`~fel.experiment.FixedBaseExperiment`) or,
    with a ``walker`` section, a legged robot on the ground (:class:`~fel.walker.experiment.WalkerExperiment`).
    Building it loads the URDF and checks every joint, frame, period and gain: bad input fails here (``check=False``:
    a fixed base's roles and gains are left to :func:`fel.check.report.inspect`). ``shared``: the
    :meth:`~fel.experiment.ExperimentBase.shared_state` of an experiment of the same config (a walker's orbit)."""
    if config.walker is not None:
        walker = WalkerExperiment(config, shared)
        check_start_standing(walker)
        return walker
    experiment = FixedBaseExperiment(config, check=check)
    check_model_learning(config, experiment)
    return experiment


def check_model_learning(config: ExperimentConfig, experiment: FixedBaseExperiment) -> None:
    """``learning.model.bodies`` must name moving bodies of the robot, also while ``learn`` is off (a typo would
    surface only when learning is turned on); with ``learn`` on, ``harmonics`` must be at most the N // 2 harmonics
    that a cycle's N samples hold (more keeps every harmonic: the filter would do nothing)."""
    model = config.learning.model
    learned_bodies(model, experiment.robot, config.source)
    steps = experiment.steps_per_cycle
    if model.learn and model.harmonics is not None and model.harmonics > steps // 2:
        raise ConfigError(config.source, "learning.model.harmonics",
                          f"{model.harmonics} harmonics is more than the {steps // 2} that a cycle's {steps} samples "
                          f"hold (primitive.period x control.rate_hz), so the filter would remove nothing",
                          f"set it to {steps // 2} or below, or 'harmonics: null' to keep every harmonic")


def config_sha256(config: ExperimentConfig) -> str:
    """The SHA-256 of the resolved config without ``run.seeds``, ``run.cycles`` and ``run.seed`` (which ``fel.run``'s
    arguments override): what a result records it was run with, and what ``write_run_folder`` compares."""
    resolved = config.to_dict()
    resolved["run"] = {k: v for k, v in resolved["run"].items() if k not in ("seeds", "cycles", "seed")}
    return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()


def check_start_standing(experiment: WalkerExperiment) -> None:
    """Refuse a walker that would count as fallen in its initial state (seed ``run.seed``'s, on the first stance
    foot) at its first control step: the hip below ``walker.fall.min_hip_height`` (sized to the legs,
    :mod:`fel.walker.sizing`, which also checks the leg gait's cycle) or the torso beyond ``max_torso_angle``."""
    config, fall = experiment.config, experiment.walker.fall
    theta, g = experiment.initial_weights(config.run.seed)
    rollout = experiment.start_rollout(theta[None], g[None], SeedStatus([config.run.seed]), None, 1)
    q, v, foot = rollout.q[0], rollout.v[0], rollout.foot[0]
    reason = fall_reason(fall, q, v, foot, experiment.base_z, experiment.base_pitch)
    if not reason:
        return
    height = float(q[experiment.base_z] - foot[1])
    if height < fall.min_hip_height:
        raise ConfigError(config.source, "walker.fall.min_hip_height",
                          f"the walker would fall at its first control step: its hip starts {height:.3f} m above "
                          f"the stance foot (seed {config.run.seed}'s initial state), below walker.fall."
                          f"min_hip_height = {fall.min_hip_height:.3g} m",
                          f"set walker.fall.min_hip_height below {height:.3f} m, e.g. 80 % of it: "
                          f"'fall: {{min_hip_height: {0.8 * height:.2g}}}'")
    raise ConfigError(config.source, "walker.fall.max_torso_angle",
                      f"the walker would fall at its first control step (seed {config.run.seed}'s initial "
                      f"state): {reason}", "start the torso nearer the ground's normal (joints.torso), or raise "
                      "walker.fall.max_torso_angle")
