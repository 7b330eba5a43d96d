"""Gains tuned by the exact gradient of whole closed-loop runs (``python -m runtime.tune``)."""

from runtime.studies.tuning.cli import main
from runtime.studies.tuning.file import Tuning, TuningError, load_tuning
from runtime.studies.tuning.objective import scenario_objective
from runtime.studies.tuning.run import tune

__all__ = ["Tuning", "TuningError", "load_tuning", "main", "scenario_objective", "tune"]
