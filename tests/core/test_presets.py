"""Experiment presets match the paper's table; ExperimentConfig validates and parses text forms."""

import pytest

from llmscaffold.core.base.types import UserError
from llmscaffold.core.candidates import parse_weights
from llmscaffold.core.config import ExperimentConfig, make_config
from llmscaffold.core.presets import PRESETS, get_preset, preset_table

PAPER = {  # name: (cubes, spheres, positions, variant), from REFERENCE.md's table
    "exp1": (4, 0, ("top", "next"), "interesting"),
    "exp2": (5, 0, ("top", "next"), "interesting"),
    "exp3": (5, 0, ("top", "next", "front"), "interesting"),
    "exp4": (5, 0, ("top", "next"), "novel"),
    "exp5": (4, 1, ("top", "next", "front"), "interesting"),
    "exp6a": (5, 0, ("top", "next", "front"), "tower"),
    "exp6b": (4, 1, ("top", "next", "front"), "tower"),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_preset_matches_the_paper(name):
    cubes, spheres, positions, variant = PAPER[name]
    c = get_preset(name).config
    shapes = [o.shape for o in c.objects]
    assert (shapes.count("cube"), shapes.count("sphere")) == (cubes, spheres)
    assert c.positions == positions and c.variant == variant
    assert (c.sessions, c.steps, c.temperature, c.policy, c.model) == (40, 10, 0.0, "llm", "local/smollm2")
    assert c.candidates == 10 and c.candidate_mode == "paper"
    assert (c.mode, c.max_reasks, c.object_order) == ("arm", 20, "random")
    assert c.name == name
    prov = get_preset(name).provenance
    assert prov.section and prov.figure.startswith("Fig.") and prov.reported


def test_preset_list_and_table():
    assert list(PRESETS) == ["exp1", "exp2", "exp3", "exp4", "exp5", "exp6a", "exp6b", "exp6a-ask", "exp6b-ask"]
    rows = preset_table()
    assert [r["name"] for r in rows] == list(PRESETS)
    assert rows[0]["position_weights"] == {"top": 2.0, "next": 1.0}
    assert rows[2]["position_weights"] == {"top": 1.0, "next": 1.0, "front": 1.0}
    assert "exp2" in rows[3]["provenance"]["compare_with"]  # novel is compared with interesting
    for r in rows:
        asks = {"new_sets"} if r["variant"] == "tower_ask_new_set" else set()
        assert set(r["sources"]) == {"mode", "position_weights", "max_reasks", "object_order", "physics"} | asks
        assert all(r["sources"].values())
        assert r["physics"] == "authors" and "BlocksWorld_v4" in r["sources"]["physics"]
    assert "released sampler" in rows[0]["sources"]["position_weights"]
    assert "uniform" in rows[2]["sources"]["position_weights"]


@pytest.mark.parametrize("name,base", [("exp6a-ask", "exp6a"), ("exp6b-ask", "exp6b")])
def test_ask_presets_are_exp6_with_the_authors_prompt(name, base):
    ask, paper = get_preset(name), get_preset(base)
    assert ask.config.variant == "tower_ask_new_set"
    assert ask.config.model_dump(exclude={"name", "variant"}) == paper.config.model_dump(exclude={"name", "variant"})
    assert base in ask.provenance.compare_with
    assert "system_prompt_tower_ask_new_set.md" in ask.provenance.section
    assert "system_prompt_tower_ask_new_set.md" in ask.sources["new_sets"]


def test_unknown_preset():
    with pytest.raises(UserError, match="unknown preset 'exp9'.*exp1"):
        get_preset("exp9")


def test_config_accepts_text_forms():
    c = ExperimentConfig(objects="4 cubes + 1 sphere", positions="top,front", position_weights="top=2,front=1",
                         notes="colors")
    assert [o.shape for o in c.objects] == ["cube"] * 4 + ["sphere"]
    assert [o.color for o in c.objects][:2] == ["red", "green"]
    assert c.positions == ("top", "front") and c.weights() == {"top": 2.0, "front": 1.0}
    assert c.notes == ("colors",)
    assert c.objects_text() == "4 cubes + 1 sphere"


def test_config_defaults_and_default_weights():
    c = ExperimentConfig()
    assert (c.steps, c.sessions, c.mode, c.candidates, c.candidate_mode, c.temperature) == (10, 40, "kinematic", 10, "paper", 0.0)
    assert c.weights() == {"top": 2.0, "next": 1.0}
    assert ExperimentConfig(positions="top,next,front").weights() == {"top": 1.0, "next": 1.0, "front": 1.0}


@pytest.mark.parametrize("overrides, match", [
    ({"stesp": 3}, "stesp"),
    ({"steps": 0}, "steps"),
    ({"positions": "top,up"}, "positions"),
    ({"positions": "top,top"}, "repeats"),
    ({"objects": "3 pyramids"}, "pyramid"),
    ({"objects": "1 cube"}, "two objects"),
    ({"position_weights": {"front": 1.0}}, "not in use: the positions are"),
    ({"position_weights": {"top": 0.0, "next": 0.0}}, "> 0"),
    ({"position_weights": {"top": 2.0}}, r"no weight for \['next'\]"),
    ({"position_weights": "top=1,next=0"}, "'next' must be a finite number > 0"),
    ({"mode": "fast"}, "mode"),
    ({"candidate_mode": "best"}, "candidate_mode"),
])
def test_bad_config_is_one_clear_user_error(overrides, match):
    with pytest.raises(UserError, match=match) as info:
        make_config(None, **overrides)
    assert "\n" not in str(info.value)


def test_make_config_overrides_a_preset():
    c = make_config(get_preset("exp3").config, policy="random", sessions=3, seed=None)
    assert (c.policy, c.sessions, c.seed, c.positions) == ("random", 3, 0, ("top", "next", "front"))


@pytest.mark.parametrize("text", ["top", "top=x", "up=1", "", "top=2,,next"])
def test_bad_position_weights_text(text):
    with pytest.raises(UserError, match="weight"):
        make_config(None, position_weights=text)
    with pytest.raises(UserError, match="weight"):
        parse_weights(text)  # the config parses text with the same function


def test_position_weights_text():
    assert make_config(None, position_weights="top=2, next=1").position_weights == {"top": 2.0, "next": 1.0}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_every_preset_weights_every_position(name):
    c = get_preset(name).config
    assert set(c.weights()) == set(c.positions) and all(w > 0 for w in c.weights().values())


def test_a_preset_runs_in_its_default_arm_mode(tmp_path):
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore

    config = make_config(get_preset("exp5").config, policy="random", sessions=1, steps=2)
    with RunStore(tmp_path / "r.db") as store:
        run_id = run_experiment(config, store, progress=False)
        steps = list(store.steps(run_id))
    assert [s.mode for s in steps] == ["arm", "arm"]
    assert all(s.status in ("ok", "unreachable", "off_table") for s in steps)
