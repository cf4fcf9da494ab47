"""The symbolic layer's tolerances and relation codes (described in symbolic/scene.py), shared by
the layout reader (layout.py) and the reader of general shapes (general.py)."""

from __future__ import annotations

from llmscaffold.core.base.types import TABLE_TOP_Z, TABLE_X, TABLE_Y

PAPER = frozenset({"cube", "sphere"})
ON, NEXT, FRONT = 0, 1, 2  # relation kind codes (symbolic/scene.py)

ON_DZ_TOL = 0.4
ON_XY_FRAC = 0.9
NEAR_TOL = 0.2
NEAR_PERP = 0.6
LEVEL_TOL = 0.5
PENETRATION_TOL = 0.004  # m: resting contacts in PyBullet penetrate by ~0.1 to 1 mm
BELOW_TABLE_TOL = 0.005  # m


def off_table(x: float, y: float, z: float) -> bool:
    """Whether a centre is off the table: below its top and beside it (fallen to the floor)."""
    return z < TABLE_TOP_Z and not (TABLE_X[0] < x < TABLE_X[1] and TABLE_Y[0] < y < TABLE_Y[1])
