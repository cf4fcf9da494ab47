"""Shape categories of the generated suites (cone-apex, lying-cylinder, plank-bridge).

They join gen_categories.CATEGORIES when core.types knows their shapes.
"""

from __future__ import annotations

from llmscaffold.core.types import SHAPES
from llmscaffold.evals.gen_categories import CATEGORIES

SHAPE_CATEGORIES = ("cone-apex", "lying-cylinder", "plank-bridge")
AVAILABLE = all(s in SHAPES for s in ("cone", "cylinder", "plank"))
