"""slitcont: bifurcation analysis of elastic beams with slits.

Four nouns and a verb: a problem (:class:`EnergyProblem`), an algorithm
(:class:`PALC`, :class:`Natural`), settings (:class:`ContinuationSettings`) and a
result (:class:`Branch`); :func:`continuation` computes a branch, :func:`switch_branch`
switches at a branch point, :func:`explore` follows everything reachable, and
:class:`BifurcationGraph` holds the diagram. Nothing is compiled or plotted at import.
"""

from .branch import Branch, ContinuationError, SpecialPoint, Status
from .continuation import PALC, Natural, cone_stable, continuation
from .explore import Exploration, explore
from .graph import BifurcationGraph, GraphFormatError
from .model import Model
from .problem import EnergyProblem, ProblemError, ResidualProblem, TranslationError
from .settings import ContinuationSettings, SettingsError
from .switching import BranchSwitchError, switch_branch

__all__ = [
    "BifurcationGraph", "Branch", "BranchSwitchError", "ContinuationError", "ContinuationSettings",
    "EnergyProblem", "Exploration", "GraphFormatError", "Model", "Natural", "PALC", "ProblemError",
    "ResidualProblem", "SettingsError", "SpecialPoint", "Status", "TranslationError", "cone_stable", "continuation",
    "explore", "switch_branch",
]
__version__ = "0.1.0"
