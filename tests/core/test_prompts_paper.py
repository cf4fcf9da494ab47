"""The rendered prompts against the paper's text, byte for byte (LaTeX markup removed by hand)."""

from __future__ import annotations

from llmscaffold.core import prompts
from llmscaffold.core.base.types import Action, ObjectSpec, Pose, SceneState

# Sec. II-B, "The complete system prompt is the following" (paragraph breaks are blank lines).
PAPER_INTERESTING = """There are some objects on the table. Which manipulation alternative on them yields an \
interesting outcome? Choose one and explain.

Your output should be in the following format:

<reasoning> some sentences </reasoning>

Selected action is : <number of the selected action>"""

# Sec. III-D's box: a single newline before the output format (as system_prompt_tower2.md).
PAPER_TOWER = """There are some objects on the table. For building the highest possible tower with the \
objects given below, select the most appropriate manipulation action. Choose one and explain.
Your output should be in the following format:

<reasoning> some sentences </reasoning>

Selected action is : <number of the selected action>"""

# Sec. III-B: "it is replaced with the word 'novel' in the system prompt".
PAPER_NOVEL = PAPER_INTERESTING.replace("interesting", "novel")

# Sec. II-B, "An example prompt that describes the configuration given in step 4"; the box's
# two "\dots" lines (elided history and candidates) are left out: we render what is shown.
PAPER_USER = """There is an orange cube, a green cube, a purple cube, a brown sphere, and a light green cube \
in the current scene.

the green cube is next to the purple cube.

the brown sphere is in front of the purple cube.

the light green cube is stacked on the purple cube.

Previously executed actions:

Put the brown sphere in front of the purple cube

Put the green cube next to the purple cube

Put the light green cube on top of the purple cube

Possible actions:

1 ) Put the green cube in front of the orange cube

2 ) Put the brown sphere next to the light green cube

3 ) Put the orange cube on top of the light green cube"""


def _paper_state() -> SceneState:
    """Step 4 of the paper's Fig. 1: green next to purple, sphere in front of it, light green on it."""
    objects = tuple(ObjectSpec(shape=s, color=c) for s, c in (
        ("cube", "orange"), ("cube", "green"), ("cube", "purple"), ("sphere", "brown"), ("cube", "light green")))
    xyz = [(0.55, -0.35, 0.425), (0.70, 0.15, 0.425), (0.70, 0.0, 0.425), (0.85, 0.0, 0.425),
           (0.70, 0.0, 0.475)]
    return SceneState(objects=objects, poses=tuple(Pose(position=p) for p in xyz))


def test_interesting_system_prompt_is_the_papers():
    assert prompts.system_prompt("interesting") == PAPER_INTERESTING


def test_novel_system_prompt_is_the_papers_substitution():
    assert prompts.system_prompt("novel") == PAPER_NOVEL
    assert "yields an novel outcome" in PAPER_NOVEL


def test_tower_system_prompt_is_the_papers():
    assert prompts.system_prompt("tower") == PAPER_TOWER


def test_sphere_note_where_tower4_puts_it():
    # system_prompt_tower4.md: "...\nNote that a cube cannot be stacked on top of a sphere.\nYour output..."
    text = prompts.system_prompt("tower", ["sphere"])
    head, fmt = PAPER_TOWER.split("\nYour output", 1)
    assert text == head + "\nNote that a cube cannot be stacked on top of a sphere.\nYour output" + fmt


def test_example_user_prompt_is_the_papers():
    state = _paper_state()
    history = [Action(source=3, target=2, position="front"), Action(source=1, target=2, position="next"),
               Action(source=4, target=2, position="top")]
    candidates = [Action(source=1, target=0, position="front"), Action(source=3, target=4, position="next"),
                  Action(source=0, target=4, position="top")]
    # relations from the symbolic reading of the poses, not given by hand
    assert prompts.user_prompt(state, history, candidates) == PAPER_USER
