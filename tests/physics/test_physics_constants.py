"""The physics constants: the authors' BlocksWorld_v4 values by default, the earlier ones by name, as the world reads them back."""

from __future__ import annotations

from typing import get_args

import pytest

from llmscaffold.core.base.types import PhysicsName, WorldConfig, make_objects
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.physics import World
from llmscaffold.physics.constants import PHYSICS

SHAPES = ["cube", "sphere", "cylinder", "cone", "plank", "tall_box"]


def _read_back(physics: str | None):
    """Gravity, and (lateral, rolling, spinning) friction of the table and of each object, from PyBullet."""
    cfg = WorldConfig(objects=make_objects(SHAPES)) if physics is None else \
        WorldConfig(objects=make_objects(SHAPES), physics=physics)
    with World(cfg) as w:
        w.reset(3)
        p, cid = w._p, w._cid
        gravity = p.getPhysicsEngineParameters(physicsClientId=cid)["gravityAccelerationZ"]

        def friction(body):
            info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
            return (round(info[1], 6), round(info[6], 6), round(info[7], 6))

        return gravity, friction(w._table), [friction(b) for b in w._bodies]


def test_the_default_world_has_the_authors_gravity_and_friction_on_every_object_and_the_table():
    gravity, table, objects = _read_back(None)
    assert gravity == pytest.approx(-9.807)
    assert table == (0.5, 0.0005, 0.001)  # PyBullet's default lateral friction; REFERENCE.md
    assert objects == [(0.5, 0.0005, 0.001)] * len(SHAPES)  # boxes get rolling friction too


def test_the_earlier_constants_stay_available_by_name():
    gravity, table, objects = _read_back("tuned-0.6")
    assert gravity == pytest.approx(-9.81) and table == (0.6, 0.0, 0.0)
    rolls = {s: o[1] for s, o in zip(SHAPES, objects)}
    assert rolls == {"cube": 0.0, "sphere": 0.0005, "cylinder": 0.0005, "cone": 0.0005, "plank": 0.0, "tall_box": 0.0}
    assert all(o[0] == 0.6 and o[2] == 0.001 for o in objects)


def test_every_name_has_its_constants_and_a_source():
    assert set(PHYSICS) == set(get_args(PhysicsName))
    assert "3fdc662" in PHYSICS["authors"].source and "tuned" in PHYSICS["tuned-0.6"].source
    with pytest.raises(ValueError, match="physics"):
        WorldConfig(physics="pybullet-defaults")


def test_new_runs_get_the_authors_physics_and_stored_runs_keep_theirs():
    new = ExperimentConfig()
    assert new.physics == "authors" and new.world_config().physics == "authors"
    stored = new.model_dump(mode="json")
    del stored["physics"]  # a run stored before the field existed ran with the earlier constants
    old = ExperimentConfig.model_validate(stored)
    assert old.physics == "tuned-0.6" and old.world_config().physics == "tuned-0.6"
    assert ExperimentConfig.model_validate({**stored, "physics": "authors"}).physics == "authors"


def test_the_run_flag_chooses_the_constants():
    from llmscaffold.core.cli.cmd_run import build_config
    from llmscaffold.core.cli.main import build_parser

    parser = build_parser()
    assert build_config(parser.parse_args(["run", "exp1"])).physics == "authors"
    assert build_config(parser.parse_args(["run", "exp1", "--physics", "tuned-0.6"])).physics == "tuned-0.6"
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "exp1", "--physics", "default"])
