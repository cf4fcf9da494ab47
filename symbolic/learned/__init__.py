"""llmscaffold.symbolic.learned: an effect model learned from observed transitions (features, learner).

It sits below the policies so curious policies can train it while they explore; the fair
protocol, the test sets and the reports that use it stay in evals.learning. scikit-learn is
imported only when a learner is trained (extra `learn`).
"""

from .features import CATEGORIES, Effect, Transition
from .model import METRICS, EffectLearner, Majority, score

__all__ = ["CATEGORIES", "METRICS", "Effect", "EffectLearner", "Majority", "Transition", "score"]
