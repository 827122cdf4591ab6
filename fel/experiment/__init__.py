"""The experiment core (:mod:`~fel.experiment.base`), its result types (:mod:`~fel.experiment.result`), and the
fixed-base experiment (:mod:`~fel.experiment.fixed_base`, its cycle planned and linearized in
:mod:`~fel.experiment.fixed_base_cycle`) with its plant and divergence checks. Walkers extend the
same core in :mod:`fel.walker`; :func:`fel.runs.build.build_experiment` knows both kinds.

Names load on first use, so that reading results (:mod:`fel.experiment.result`) loads no dynamics.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fel.experiment.base import ExperimentBase as ExperimentBase
    from fel.experiment.base import check_save_cycles as check_save_cycles
    from fel.experiment.fixed_base import FixedBaseExperiment as FixedBaseExperiment
    from fel.experiment.result import Extras as Extras
    from fel.experiment.result import RunResult as RunResult
    from fel.experiment.result import SavedCycle as SavedCycle

_PUBLIC = {"ExperimentBase": "fel.experiment.base", "check_save_cycles": "fel.experiment.base",
           "FixedBaseExperiment": "fel.experiment.fixed_base", "Extras": "fel.experiment.result",
           "RunResult": "fel.experiment.result", "SavedCycle": "fel.experiment.result"}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'fel.experiment' has no attribute {name!r}")
