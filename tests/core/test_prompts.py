"""Prompts: the paper's system texts, the user prompt layout, variant files and notes."""

from __future__ import annotations

import json

import pytest

from llmscaffold.core import prompts
from llmscaffold.core.base.types import Action, ObjectSpec, Pose, Relation, SceneState, UserError, make_objects

PAPER_SYSTEM = (
    "There are some objects on the table. Which manipulation alternative on them yields an "
    "interesting outcome? Choose one and explain.\n\nYour output should be in the following "
    "format:\n\n<reasoning> some sentences </reasoning>\n\nSelected action is : <number of the "
    "selected action>"
)


def _state(shapes=("cube",) * 5) -> SceneState:
    objs = make_objects(list(shapes))
    poses = tuple(Pose(position=(0.5 + 0.1 * i, 0.0, 0.425)) for i in range(len(objs)))
    return SceneState(objects=objs, poses=poses)


def test_system_prompt_interesting_is_verbatim():
    assert prompts.system_prompt("interesting") == PAPER_SYSTEM


def test_novel_and_tower_variants_differ_only_in_task():
    novel = prompts.system_prompt("novel")
    assert novel == PAPER_SYSTEM.replace("interesting", "novel")  # "an novel", as the paper's substitution
    tower = prompts.system_prompt("tower")
    assert tower.startswith("There are some objects on the table. For building the highest possible "
                            "tower with the objects given below, select the most appropriate "
                            "manipulation action. Choose one and explain.\nYour output")
    assert tower.endswith(prompts.OUTPUT_FORMAT)


def test_notes_appended_like_released_code():
    text = prompts.system_prompt("interesting", ["colors", "sphere"])
    task, fmt = PAPER_SYSTEM.split("\n\nYour output", 1)
    assert text == (task + "\nNote that a cube cannot be stacked on top of a sphere.\n\nYour output" + fmt
                    + "\n Note: Do not put colors into consideration when making your choice.")
    assert prompts.system_prompt("tower", ["Be brief."]).endswith("\n Note: Be brief.")


def test_structured_system_prompt_asks_for_json():
    text = prompts.system_prompt("interesting", structured=True)
    assert "selected_action" in text and "Selected action is" not in text


def test_unknown_variant_is_user_error():
    with pytest.raises(UserError, match="unknown prompt variant 'boring'.*interesting"):
        prompts.system_prompt("boring")


def test_objects_sentence_oxford_comma_and_articles():
    state = _state()
    assert prompts.objects_sentence(state.objects) == (
        "There is a red cube, a green cube, a blue cube, a purple cube, and a black cube in the current scene.")
    objs = make_objects(["cube"] * 6 + ["sphere"])
    # orange (index 5) needs "an"
    assert ", and a black cube" not in prompts.objects_sentence(objs)
    assert "a black cube, an orange cube, and a brown sphere in" in prompts.objects_sentence(objs)
    assert prompts.objects_sentence(objs[:2]) == "There is a red cube and a green cube in the current scene."


def test_paper_example_objects_sentence():
    chosen = [ObjectSpec(shape=s, color=c) for s, c in (
        ("cube", "orange"), ("cube", "green"), ("cube", "purple"), ("sphere", "brown"), ("cube", "light green"))]
    assert prompts.objects_sentence(chosen) == (
        "There is an orange cube, a green cube, a purple cube, a brown sphere, and a light green "
        "cube in the current scene.")


def test_user_prompt_layout():
    state = _state()
    rels = [Relation(kind="on", subject=1, object=0), Relation(kind="next", subject=3, object=2)]
    hist = [Action(source=1, target=0, position="top")]
    cands = [Action(source=4, target=2, position="next"), Action(source=2, target=4, position="front")]
    text = prompts.user_prompt(state, hist, cands, relations=rels)
    assert text == "\n\n".join([
        "There is a red cube, a green cube, a blue cube, a purple cube, and a black cube in the current scene.",
        "the purple cube is next to the blue cube.",  # next, front, then on: the paper's order
        "the green cube is stacked on the red cube.",
        "Previously executed actions:",
        "Put the green cube on top of the red cube",
        "Possible actions:",
        "1 ) Put the black cube next to the blue cube",
        "2 ) Put the blue cube in front of the black cube",
    ])


def test_user_prompt_without_history_has_no_history_block():
    text = prompts.user_prompt(_state(), [], [Action(source=0, target=1, position="top")], relations=[])
    assert "Previously executed actions" not in text
    assert text.endswith("Possible actions:\n\n1 ) Put the red cube on top of the green cube")


def test_object_order_reorders_sentence_and_relations():
    state = _state()
    rels = [Relation(kind="on", subject=1, object=0), Relation(kind="next", subject=3, object=2)]
    text = prompts.user_prompt(state, [], [Action(source=0, target=1, position="top")],
                               object_order=[4, 3, 2, 1, 0], relations=rels)
    assert text.startswith("There is a black cube, a purple cube, a blue cube, a green cube, and a red cube")
    assert text.index("purple cube is next to") < text.index("green cube is stacked")
    with pytest.raises(UserError, match="permutation"):
        prompts.user_prompt(state, [], [Action(source=0, target=1, position="top")],
                            object_order=[0, 1, 2], relations=rels)


def test_messages_is_fresh_system_user_pair():
    msgs = prompts.messages(_state(), [], [Action(source=0, target=1, position="top")], "tower",
                            ["colors"], relations=[])
    assert [m["role"] for m in msgs] == ["system", "user"]
    assert msgs[0]["content"] == prompts.system_prompt("tower", ["colors"])


def test_variant_files(tmp_path):
    (tmp_path / "curious.txt").write_text("Pick the most surprising action.\n")
    assert prompts.load_variants(tmp_path / "curious.txt") == {"curious": "Pick the most surprising action."}
    (tmp_path / "v.json").write_text(json.dumps([{"name": "a", "text": "Task A."}, {"name": "b", "text": "Task B."}]))
    variants = prompts.load_variants(tmp_path / "v.json")
    assert prompts.system_prompt("b", variants=variants) == "Task B.\n\n" + prompts.OUTPUT_FORMAT
    (tmp_path / "v.toml").write_text('[[variant]]\nname = "t"\ntext = "Task T."\n')
    assert prompts.load_variants(tmp_path / "v.toml") == {"t": "Task T."}
    # a path to a one-variant file works as the variant itself
    assert prompts.system_prompt(str(tmp_path / "curious.txt")).startswith("Pick the most surprising action.\n\n")


@pytest.mark.parametrize("name,content,match", [
    ("empty.txt", "  \n", "empty"),
    ("bad.json", "{not json", "not valid JSON"),
    ("bad.toml", "name = ", "not valid TOML"),
    ("noname.json", json.dumps({"text": "x"}), "non-empty 'name'"),
    ("extra.json", json.dumps([{"name": "x", "text": "y", "colour": 1}]), "only 'name' and 'text'"),
    ("dup.json", json.dumps([{"name": "x", "text": "y"}, {"name": "x", "text": "z"}]), "defined twice"),
    ("v.yaml", "name: x", "use a .txt"),
])
def test_bad_variant_files(tmp_path, name, content, match):
    (tmp_path / name).write_text(content)
    with pytest.raises(UserError, match=match):
        prompts.load_variants(tmp_path / name)


def test_missing_variant_file():
    with pytest.raises(UserError, match="not found"):
        prompts.load_variants("nope.txt")


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 16), data=st.data())
def test_property_object_order_names_every_object_once(n, data):
    objs = make_objects(["cube"] * n)
    state = SceneState(objects=objs, poses=tuple(Pose(position=(0.3 + 0.08 * i, 0.0, 0.425)) for i in range(n)))
    order = data.draw(st.permutations(list(range(n))))
    sentence = prompts.user_prompt(state, [], [Action(source=0, target=1, position="top")],
                                   object_order=order, relations=[]).split("\n\n")[0]
    assert sentence.startswith("There is ") and sentence.endswith(" in the current scene.")
    body = sentence[len("There is "):-len(" in the current scene.")]
    items = body.replace(", and ", ", ").replace(" and ", ", ").split(", ")
    assert [item.split(" ", 1)[1] for item in items] == [objs[i].name for i in order]
    assert all(item.split(" ", 1)[0] == ("an" if item.split(" ", 1)[1][0] in "aeiou" else "a") for item in items)
