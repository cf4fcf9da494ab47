"""The paper's prompts: system prompt variants and the user prompt <S_i><H><A>.

System prompts are the verbatim task texts of the paper followed by its output-format block;
user-defined variants come from files. The user prompt lists the objects, one line per spatial
relation (next-to, then in-front-of, then stacked-on, as the paper's example), the session's
previous actions and the numbered candidates, with a blank line between lines as in the paper's
example box. Each step is a fresh dialogue: [system, user]. tests/core/test_prompts_paper.py
compares the rendered texts with the paper's, byte for byte.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from llmscaffold.core.base.types import Action, ObjectSpec, Relation, SceneState, UserError

_INTERESTING = (
    "There are some objects on the table. Which manipulation alternative on them yields an "
    "interesting outcome? Choose one and explain."
)
_TOWER = (
    "There are some objects on the table. For building the highest possible tower with the "
    "objects given below, select the most appropriate manipulation action."
)
TASKS: dict[str, str] = {
    "interesting": _INTERESTING,
    # Experiment 4: "it is replaced with the word 'novel'": exactly that substitution, so the
    # prompt reads "yields an novel outcome", as the authors' must have.
    "novel": _INTERESTING.replace("interesting", "novel"),
    "tower": _TOWER + " Choose one and explain.",
    # the authors' system_prompt_tower_ask_new_set.md (not in the paper, whose discussion proposes
    # it): the tower prompt with one more line after its first sentence, their line breaks and the
    # trailing space after "want." kept
    "tower_ask_new_set": _TOWER + "\nYou can ask for a different set of actions if you want. \nChoose one and explain.",
}
"""The built-in task texts (paper, Sec. 'GPT system prompt definition' and Experiments 4, 6; the
authors' released ask-for-a-new-set prompt)."""

NEW_SET_VARIANTS = frozenset({"tower_ask_new_set"})
"""Built-in variants that invite the model to ask for a different set of actions."""

TASK_SEPARATORS: dict[str, str] = {"tower": "\n", "tower_ask_new_set": "\n"}
"""What joins a task text to the output format: a blank line, but a single newline for the tower
prompts (the paper's Sec. III-D box and the released system_prompt_tower2.md and
system_prompt_tower_ask_new_set.md)."""

OUTPUT_FORMAT = (
    "Your output should be in the following format:\n\n"
    "<reasoning> some sentences </reasoning>\n\n"
    "Selected action is : <number of the selected action>"
)
"""The paper's output-format block, appended to every free-text system prompt."""

OUTPUT_FORMAT_JSON = (
    "Your output should be a JSON object with two fields: \"reasoning\" (some sentences) and "
    "\"selected_action\" (the number of the selected action)."
)
"""The output-format block used when the backend is asked for JSON-schema output."""

OUTPUT_FORMAT_JSON_NEW_SET = (
    "Your output should be a JSON object with three fields: \"reasoning\" (some sentences), \"new_set\" "
    "(true to ask for a different set of actions instead of choosing one, else false) and "
    "\"selected_action\" (the number of the selected action)."
)
"""The JSON output-format block of a variant that invites asking for a different set."""

NOTES: dict[str, str] = {
    "colors": "\n Note: Do not put colors into consideration when making your choice.",
    "sphere": "Note that a cube cannot be stacked on top of a sphere.",
}
"""Named notes. 'colors' is appended exactly as the released code does ("\\n Note: ..."); 'sphere'
is a line of its own before the output format, as in the released system_prompt_tower4.md."""

LINE_NOTES = frozenset({"sphere"})
"""Notes that go on their own line between the task and the output format (the others are appended)."""

VARIANT_SUFFIXES = (".txt", ".md", ".json", ".toml")

OBSERVATIONS = ("text", "image", "text+image")
"""What the model is shown of the scene: its description (the paper), its picture, or both."""

IMAGE_LINE = "The image shows the objects on the table in the current scene."
"""What stands for S_i in an image observation's text (the picture shows objects and relations)."""


def invites_new_set(variant: str) -> bool:
    """Whether a built-in variant invites the model to ask for a different set of actions."""
    return variant in NEW_SET_VARIANTS


def builtin_variants() -> list[str]:
    """Names of the built-in system prompt variants."""
    return list(TASKS)


def load_variants(path: str | Path) -> dict[str, str]:
    """Variants from a file: .txt/.md (the stem is the name, the content the task text),
    .json ({"name", "text"} or a list of them, or {name: text}), .toml (name/text or [[variant]])."""
    p = Path(path)
    if not p.is_file():
        raise UserError(f"variant file {str(p)!r} not found; give a .txt, .md, .json or .toml file")
    suffix = p.suffix.lower()
    if suffix not in VARIANT_SUFFIXES:
        raise UserError(f"variant file {p.name!r}: use a .txt, .md, .json or .toml file")
    try:
        raw = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"variant file {p.name!r} cannot be read: {exc}") from None
    if suffix in (".txt", ".md"):
        text = raw.strip()
        if not text:
            raise UserError(f"variant file {p.name!r} is empty; write the task text into it")
        return {p.stem: text}
    if suffix == ".json":
        try:
            data: Any = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise UserError(f"variant file {p.name!r} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    else:
        import tomllib

        try:
            data = tomllib.loads(raw)
        except tomllib.TOMLDecodeError as exc:
            raise UserError(f"variant file {p.name!r} is not valid TOML: {exc}") from None
        if isinstance(data, dict) and "variant" in data and isinstance(data["variant"], list):
            data = data["variant"]
    return _variants_from_data(data, p.name)


def _variants_from_data(data: Any, fname: str) -> dict[str, str]:
    hint = 'write {"name": "...", "text": "..."}, a list of those, or {"<name>": "<text>"}'
    if isinstance(data, dict) and "text" in data:
        data = [data]
    elif isinstance(data, dict):
        data = [{"name": k, "text": v} for k, v in data.items()]
    if not isinstance(data, list) or not data:
        raise UserError(f"variant file {fname!r} holds no variants; {hint}")
    out: dict[str, str] = {}
    for item in data:
        if not isinstance(item, dict) or set(item) - {"name", "text"}:
            raise UserError(f"variant file {fname!r}: each variant has only 'name' and 'text'; {hint}")
        name, text = item.get("name"), item.get("text")
        if not isinstance(name, str) or not name.strip() or not isinstance(text, str) or not text.strip():
            raise UserError(f"variant file {fname!r}: each variant needs a non-empty 'name' and 'text'; {hint}")
        if name in out:
            raise UserError(f"variant file {fname!r}: variant {name!r} is defined twice")
        out[name.strip()] = text.strip()
    return out


def resolve_task(variant: str, variants: Mapping[str, str] | None = None) -> str:
    """The task text of a variant: user-defined first, then built-in; a path to a
    single-variant file also works. Raises UserError for an unknown name."""
    if variants and variant in variants:
        return variants[variant]
    if variant in TASKS:
        return TASKS[variant]
    if variant.lower().endswith(VARIANT_SUFFIXES):
        loaded = load_variants(variant)
        if len(loaded) != 1:
            raise UserError(f"variant file {variant!r} holds {len(loaded)} variants; name one of them "
                            f"({', '.join(loaded)}) and pass the file as the variants file")
        return next(iter(loaded.values()))
    known = list(TASKS) + [v for v in (variants or {}) if v not in TASKS]
    raise UserError(f"unknown prompt variant {variant!r}; use one of: {', '.join(known)}, or a variant file")


def note_text(note: str) -> str:
    """A named note ('colors', 'sphere') or a free text, as appended to the system prompt."""
    if note in NOTES:
        return NOTES[note]
    if not note.strip():
        raise UserError(f"empty note; use one of: {', '.join(NOTES)}, or a sentence")
    return f"\n Note: {note.strip()}"


def system_prompt(
    variant: str = "interesting",
    notes: Iterable[str] = (),
    *,
    variants: Mapping[str, str] | None = None,
    structured: bool = False,
    new_set: bool = False,
) -> str:
    """The system prompt: task, line notes, separator, output format, then appended notes.

    new_set: with structured output, name the JSON field by which the model asks for another set.
    """
    task = resolve_task(variant, variants)
    fmt = (OUTPUT_FORMAT_JSON_NEW_SET if new_set else OUTPUT_FORMAT_JSON) if structured else OUTPUT_FORMAT
    notes = list(notes)
    texts = [note_text(n) for n in notes]  # validates every note first
    lines = "".join("\n" + t for n, t in zip(notes, texts) if n in LINE_NOTES)
    tail = "".join(t for n, t in zip(notes, texts) if n not in LINE_NOTES)
    # the separator belongs to the built-in text, not to a user's variant that reuses its name
    sep = TASK_SEPARATORS.get(variant, "\n\n") if task == TASKS.get(variant) else "\n\n"
    return task + lines + sep + fmt + tail


def _article(name: str) -> str:
    return "an" if name[:1].lower() in "aeiou" else "a"


def objects_sentence(objects: Sequence[ObjectSpec], order: Sequence[int] | None = None) -> str:
    """'There is a red cube, a green cube, and an orange cube in the current scene.'"""
    idx = list(range(len(objects))) if order is None else list(order)
    names = [f"{_article(objects[i].name)} {objects[i].name}" for i in idx]
    if not names:
        raise UserError("a scene needs at least one object to describe")
    if len(names) == 1:
        listed = names[0]
    elif len(names) == 2:
        listed = f"{names[0]} and {names[1]}"
    else:
        listed = ", ".join(names[:-1]) + f", and {names[-1]}"
    return f"There is {listed} in the current scene."


def check_order(order: Sequence[int] | None, n_objects: int) -> list[int] | None:
    """Validate an object order (a permutation of 0..n-1); raise UserError if it is not one."""
    if order is None:
        return None
    order = [int(i) for i in order]
    if sorted(order) != list(range(n_objects)):
        raise UserError(f"object order {order} is not a permutation of 0..{n_objects - 1}")
    return order


_KIND_RANK = {"next": 0, "front": 1, "on": 2}  # the paper's example lists them in this order


def _ordered_relations(relations: Sequence[Relation], order: list[int] | None) -> list[Relation]:
    if order is None:
        return sorted(relations, key=lambda r: _KIND_RANK[r.kind])  # stable within a kind
    rank = {obj: r for r, obj in enumerate(order)}
    # within a kind, relations about objects named first in S_i come first
    return sorted(relations, key=lambda r: (_KIND_RANK[r.kind], rank[r.subject], rank[r.object]))


def _scene_lines(state: SceneState, order: list[int] | None,
                 relations: Sequence[Relation] | None) -> list[str]:
    if relations is None:
        from llmscaffold.symbolic import relations as symbolic_relations

        relations = symbolic_relations(state)
    objs = state.objects
    return [objects_sentence(objs, order)] + [r.sentence(objs) for r in _ordered_relations(relations, order)]


def scene_description(
    state: SceneState,
    object_order: Sequence[int] | None = None,
    relations: Sequence[Relation] | None = None,
) -> str:
    """S_i alone: the objects sentence and one line per relation."""
    order = check_order(object_order, len(state.objects))
    return "\n\n".join(_scene_lines(state, order, relations))


def user_prompt(
    state: SceneState,
    history: Sequence[Action],
    candidates: Sequence[Action],
    object_order: Sequence[int] | None = None,
    relations: Sequence[Relation] | None = None,
    scene: bool = True,
) -> str:
    """<S_i><H><A>: objects sentence, relation lines, previous actions, numbered candidates.

    Relations default to `llmscaffold.symbolic.relations(state)`; pass them to skip that.
    The history block is left out when the session has no history yet (as the released code).
    scene=False (image observation): S_i is replaced by IMAGE_LINE, the picture says the rest.
    """
    objs = state.objects
    order = check_order(object_order, len(objs))
    if not candidates:
        raise UserError("the user prompt needs at least one candidate action")
    lines = _scene_lines(state, order, relations) if scene else [IMAGE_LINE]
    if history:
        lines.append("Previously executed actions:")
        lines += [a.sentence(objs) for a in history]
    lines.append("Possible actions:")
    lines += [f"{i} ) {a.sentence(objs)}" for i, a in enumerate(candidates, start=1)]
    return "\n\n".join(lines)


def messages(
    state: SceneState,
    history: Sequence[Action],
    candidates: Sequence[Action],
    variant: str = "interesting",
    notes: Iterable[str] = (),
    *,
    object_order: Sequence[int] | None = None,
    relations: Sequence[Relation] | None = None,
    variants: Mapping[str, str] | None = None,
    structured: bool = False,
    new_set: bool = False,
    observation: str = "text",
    image: bytes | None = None,
) -> list[dict[str, Any]]:
    """A fresh dialogue for one step: [system, user].

    observation text (the paper): the user content is the prompt text. text+image: the same text
    then the scene's PNG `image` as an OpenAI image_url part; image: the text without S_i (IMAGE_LINE
    instead: instructions, history and candidates stay), then the picture.
    """
    system = system_prompt(variant, notes, variants=variants, structured=structured, new_set=new_set)
    if observation not in OBSERVATIONS:
        raise UserError(f"unknown observation {observation!r}; use one of: {', '.join(OBSERVATIONS)}")
    if (observation == "text") != (image is None):
        raise UserError(f"observation {observation} {'takes no' if image is not None else 'needs an'} image")
    text = user_prompt(state, history, candidates, object_order, relations, scene=observation != "image")
    if image is None:
        return [{"role": "system", "content": system}, {"role": "user", "content": text}]
    from llmscaffold.backends.images import image_part

    return [{"role": "system", "content": system},
            {"role": "user", "content": [{"type": "text", "text": text}, image_part(image)]}]
