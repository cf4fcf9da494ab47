"""llmscaffold.evals.learning: what exploration teaches; the fair protocol, test sets and reports.

The learner itself (features and model) lives in llmscaffold.symbolic.learned, below the policies.

scikit-learn is imported only when a learner is trained (extra `learn`).
"""

from .data import RunData, from_row, load_runs, read_rows
from llmscaffold.symbolic.learned.features import CATEGORIES, Effect, Transition
from llmscaffold.symbolic.learned.model import METRICS, EffectLearner, Majority, SymbolicCeiling, score
from .testset import TestSet, generate

__all__ = [
    "CATEGORIES", "METRICS", "Effect", "EffectLearner", "Majority", "RunData", "SymbolicCeiling", "TestSet",
    "Transition", "from_row", "generate", "load_runs", "read_rows", "score",
]
