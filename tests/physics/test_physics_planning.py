"""Grasp and route planning of the arm: pure geometry, no simulation."""

from __future__ import annotations

import math

import numpy as np

from llmscaffold.physics.arm import SAFETY, _route, grasp_yaw
from physics_helpers import scene, tower


def _closing_axis(yaw: float) -> np.ndarray:
    return np.array([math.sin(yaw), -math.cos(yaw)])


def test_grasp_closes_away_from_a_close_neighbour():
    # A neighbour 6 cm away in +y: closing along y would put a finger on it.
    st = scene(["cube", "cube"], [(0.7, 0.0, 0.425), (0.7, 0.06, 0.425)])
    yaw = grasp_yaw(st, 0, current=0.0)
    assert abs(_closing_axis(yaw) @ np.array([0.0, 1.0])) < 1e-6  # closes along x instead
    # With room everywhere, the wrist does not turn.
    free = scene(["cube", "cube"], [(0.7, 0.0, 0.425), (0.9, 0.3, 0.425)])
    assert abs(grasp_yaw(free, 0, current=0.3)) < 1e-9  # the nearest face pair: yaw 0
    assert abs(grasp_yaw(free, 0, current=1.4) - math.pi / 2) < 1e-9


def test_grasp_of_a_sphere_turns_the_wrist_least():
    st = scene(["sphere", "cube"], [(0.7, 0.0, 0.425), (0.95, 0.3, 0.425)])
    assert abs(grasp_yaw(st, 0, current=0.5) - math.pi / 4) < 1e-9  # nearest eighth turn


def test_route_is_straight_when_clear_and_climbs_over_a_tower():
    st = tower(3, x=0.8, y=0.0, extra=[("cube", (0.8, -0.4, 0.425)), ("cube", (0.8, 0.4, 0.425))])
    a, b = np.array([0.8, -0.4, 0.51]), np.array([0.8, 0.4, 0.51])
    corners = _route(st, a, b, skip=-1, held=None)
    assert len(corners) == 4  # up, across, down
    top = 0.4 + 3 * 0.05
    assert corners[1][2] >= top + SAFETY + 0.015 and corners[2][2] == corners[1][2]
    low = scene(["cube", "cube", "cube"], [(0.8, -0.4, 0.425), (0.8, 0.4, 0.425), (0.5, 0.0, 0.425)])
    a2, b2 = np.array([0.8, -0.3, 0.485]), np.array([0.8, 0.4, 0.485])
    assert len(_route(low, a2, b2, skip=-1, held=None)) == 2  # finger tips clear the cube tops
    # Carrying a cube puts its bottom below the finger tips: the same line is no longer clear.
    carried = _route(low, a2, b2, skip=0, held=(0.05, 0.0))
    assert len(carried) == 4 and carried[1][2] >= 0.45 + SAFETY + 0.025
