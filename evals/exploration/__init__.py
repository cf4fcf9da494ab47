"""llmscaffold.evals.exploration: LLM scaffolding against curious robots, one command (`compare-exploration`).

plan: the runs (policies x settings x seeds at one budget); compare: run them, measure each and learn
from each; metrics: towers, coverage and cost of one run; report: tables, learning curves, JSON.
"""

from .compare import DEFAULT_SIZES, SettingResult, compare
from .plan import DEFAULT_SETTINGS, POLICIES, SETTINGS, plan

__all__ = ["DEFAULT_SETTINGS", "DEFAULT_SIZES", "POLICIES", "SETTINGS", "SettingResult", "compare", "plan"]
