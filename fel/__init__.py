"""fel: feedback error learning for rhythmic motor primitives (Gopalan, Deisenroth, Peters).

Data flow, one subpackage each: config -> model -> primitive -> control -> learning -> plant -> experiment (walker)
-> runs (results, plots) -> sweeps; check verifies a config before it runs; viewer shows a run.
The public face (see :mod:`fel.api`): ``load_config``, ``run``, ``write_run_folder``, ``sweep``
(:mod:`fel.sweeps.sweep`), ``Controller`` (a step API for a real robot, :mod:`fel.controller`), and the result and
error types.
Names load on first use, so ``import fel`` (and ``fel --help``) stays light: Pinocchio loads with the first run.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_PUBLIC = {
    "ConfigError": "fel.errors", "Controller": "fel.controller", "ControllerError": "fel.errors",
    "ExperimentConfig": "fel.config.core", "FelError": "fel.errors", "MeasurementError": "fel.errors",
    "RobotModelError": "fel.errors", "RunResult": "fel.experiment.result", "SavedCycle": "fel.experiment.result",
    "build_experiment": "fel.runs.build", "load_config": "fel.config.core", "run": "fel.api",
    "summarize": "fel.runs.results", "sweep": "fel.sweeps.sweep", "write_run_folder": "fel.runs.output",
}

__all__ = sorted([*_PUBLIC, "__version__"])


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'fel' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
