"""The experiment core (:mod:`~fel.experiment.base`), its result types (:mod:`~fel.experiment.result`), and the
fixed-base experiment (:mod:`~fel.experiment.fixed_base`) with its plant and divergence checks. Walkers extend the
same core in :mod:`fel.walker`; :func:`fel.build.build_experiment` knows both kinds."""

from fel.experiment.base import ExperimentBase, check_save_cycles
from fel.experiment.fixed_base import FixedBaseExperiment
from fel.experiment.result import Extras, RunResult, SavedCycle

__all__ = ["ExperimentBase", "Extras", "FixedBaseExperiment", "RunResult", "SavedCycle", "check_save_cycles"]
