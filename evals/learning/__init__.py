"""llmscaffold.evals.learning: what exploration teaches, an effect-model learner and its fair protocol.

scikit-learn is imported only when a learner is trained (extra `learn`).
"""

from .data import RunData, from_row, load_runs, read_rows
from .features import CATEGORIES, Effect, Transition
from .model import METRICS, EffectLearner, Majority, SymbolicCeiling, score
from .testset import TestSet, generate

__all__ = [
    "CATEGORIES", "METRICS", "Effect", "EffectLearner", "Majority", "RunData", "SymbolicCeiling", "TestSet",
    "Transition", "from_row", "generate", "load_runs", "read_rows", "score",
]
