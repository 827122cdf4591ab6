"""fel: feedback error learning for rhythmic motor primitives (Gopalan, Deisenroth, Peters).

Data flow: config -> robot -> primitive -> feedforward / feedback -> learner -> experiment -> results -> plots.
The public face (see :mod:`fel.api`): ``load_config``, ``run``, ``write_run_folder``, and the result and error types.
"""

__version__ = "0.1.0"

from fel.api import load_config, run, write_run_folder  # noqa: E402
from fel.build import build_experiment  # noqa: E402
from fel.config import ExperimentConfig  # noqa: E402
from fel.errors import ConfigError, FelError, RobotModelError  # noqa: E402
from fel.experiment import RunResult, SavedCycle  # noqa: E402
from fel.results import summarize  # noqa: E402

__all__ = ["ConfigError", "ExperimentConfig", "FelError", "RobotModelError", "RunResult", "SavedCycle",
           "__version__", "build_experiment", "load_config", "run", "summarize", "write_run_folder"]
