"""slitcont: bifurcation analysis of elastic beams with slits."""

from .problem import EnergyProblem, ProblemError, TranslationError
from .settings import ContinuationSettings, SettingsError
from .model import Model

__all__ = ["EnergyProblem", "ProblemError", "TranslationError", "ContinuationSettings",
           "SettingsError", "Model"]
__version__ = "0.1.0"
