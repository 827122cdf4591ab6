"""The one place that knows every kind of experiment: a config's ``walker`` section picks the walker."""

from __future__ import annotations

from typing import Any

from fel.config.core import ExperimentConfig
from fel.errors import ConfigError
from fel.experiment import ExperimentBase, FixedBaseExperiment
from fel.walker.experiment import WalkerExperiment


def build_experiment(config: ExperimentConfig, check: bool = True, shared: Any = None) -> ExperimentBase:
    """The experiment a config describes: a fixed-base robot (:class:`~fel.experiment.FixedBaseExperiment`) or,
    with a ``walker`` section, a legged robot on the ground (:class:`~fel.walker.experiment.WalkerExperiment`).
    Building it loads the URDF and checks every joint, frame, period and gain: bad input fails here (``check=False``:
    a fixed base's roles and gains are left to :func:`fel.check.report.inspect`). ``shared``: the
    :meth:`~fel.experiment.ExperimentBase.shared_state` of an experiment of the same config (a walker's orbit)."""
    if config.walker is not None:
        if config.learning.model.learn:
            raise ConfigError(config.source, "learning.model.learn", "model learning is implemented for fixed-base "
                                                                     "robots only: the walker's pinned-stance model "
                                                                     "and its orbit do not take learned parameters yet",
                              "remove learning.model for a walker config")
        return WalkerExperiment(config, shared)
    return FixedBaseExperiment(config, check=check)
