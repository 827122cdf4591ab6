"""The one place that knows every kind of experiment: a config's ``walker`` section picks the walker."""

from __future__ import annotations

from fel.config import ExperimentConfig
from fel.experiment import ExperimentBase, FixedBaseExperiment
from fel.walker.experiment import WalkerExperiment


def build_experiment(config: ExperimentConfig) -> ExperimentBase:
    """The experiment a config describes: a fixed-base robot (:class:`~fel.experiment.FixedBaseExperiment`) or,
    with a ``walker`` section, a legged robot on the ground (:class:`~fel.walker.experiment.WalkerExperiment`).
    Building it loads the URDF and checks every joint, frame, period and gain: bad input fails here."""
    if config.walker is not None:
        return WalkerExperiment(config)
    return FixedBaseExperiment(config)
