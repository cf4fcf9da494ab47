"""Generated suites: reproducible from version + seed, physics labels that a fresh world confirms,
disagreements out of the headline, the shipped files, --list, a loopback bench from the cache."""

from __future__ import annotations

import gzip
import json
from collections import Counter

import pytest

from llmscaffold.core.cli.main import main
from llmscaffold.evals.suites import generated as gen_suites
from llmscaffold.evals.suites.generated import (
    SEEDS, generate, generated_ids, load_generated, suite_path, to_suite,
)
from llmscaffold.evals.suites.labels import LABEL_MODE, action_seed

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def sphere_top():
    """The first 6 sphere-top items, generated at the default settings in this process."""
    items, stats = generate("sphere-top", 6, workers=1)
    return items, stats


def test_same_version_and_seed_give_the_same_suite_whatever_the_workers(sphere_top):
    items, stats = sphere_top
    again, _ = generate("sphere-top", 6, workers=2)  # worker processes: the same labels
    assert to_suite("s", again).hash == to_suite("s", items).hash
    other, _ = generate("sphere-top", 6, seed=SEEDS["sphere-top"] + 1, workers=1)
    assert to_suite("s", other).hash != to_suite("s", items).hash
    assert stats["items_per_s"] > 0 and stats["candidates"] == sum(len(i.candidates) for i in items)


def test_categories_made_as_one_stream_equal_each_made_alone(sphere_top):
    # interleaved in two workers, each worker's reused world moving between shapes and scenes
    made = gen_suites.generate_many(["plank-bridge", "sphere-top"], 6, workers=2)
    assert to_suite("s", made["sphere-top"][0]).hash == to_suite("s", sphere_top[0]).hash
    alone, _ = generate("plank-bridge", 6, workers=1)
    assert to_suite("s", made["plank-bridge"][0]).hash == to_suite("s", alone).hash
    with pytest.raises(gen_suites.UserError, match="unknown category 'pyramid'"):
        gen_suites.generate_many(["sphere-top", "pyramid"], 1)


def test_items_are_stratified_and_every_candidate_labelled(sphere_top):
    items, _ = sphere_top
    heights = set()
    for item in items:
        m = item.meta
        assert set(m["difficulty"]) == {"tower_height", "n_objects", "n_distractors"}
        assert f"tower-{m['difficulty']['tower_height']}" in item.tags and "sphere-top" in item.tags
        assert len(m["labels"]) == len(item.candidates) and m["label_mode"] == LABEL_MODE == "kinematic"
        for lab in m["labels"]:
            assert {"status", "height_after", "fell", "displaced", "on"} <= set(lab["physics"]) <= set(lab["symbolic"])
        heights.add(m["difficulty"]["tower_height"])
        assert m["best"] and set(m["traps"]).isdisjoint(m["best"])  # a cube put on the sphere is never best
    assert heights == {1}  # items cycle through the strata, layouts fastest, then distractor counts
    assert [i.meta["layout"] for i in items] == ["table", "caps"] * 3
    counts = Counter()
    for line in gzip.open(suite_path("gen-sphere-top-v3"), "rt", encoding="utf-8"):
        m = json.loads(line)["meta"]
        counts[(m["difficulty"]["tower_height"], m["difficulty"]["n_distractors"], m["layout"])] += 1
    assert len(counts) == 24 and max(counts.values()) - min(counts.values()) <= 1  # 250 items, balanced strata


def test_sphere_top_caps_items_trap_a_model_that_believes_the_sphere_carries(sphere_top):
    # the sphere already caps the tower: the loose cube onto it looks one level higher to the
    # ablated model, falls in physics; leaving the sphere alone is best
    from llmscaffold.evals.scoring import label_utility
    from llmscaffold.evals.suites.labels import at_rest
    from llmscaffold.symbolic import ABLATIONS, EffectModel
    from llmscaffold.symbolic.affordance import predicted_utility

    believer = EffectModel(beliefs=ABLATIONS["sphere"])
    caps = [i for i in sphere_top[0] if i.meta["layout"] == "caps"]
    assert len(caps) == 3
    for item in caps:
        m, state = item.meta, item.state
        assert state.poses[m["sphere"]].position[2] > state.poses[m["tower"][-1]].position[2]  # the sphere on top
        assert at_rest(state)  # the capped tower stands in PyBullet before any candidate
        (trap,) = m["traps"]
        label = m["labels"][trap - 1]
        assert item.candidates[trap - 1].target == m["sphere"] and label["physics"]["fell"]
        assert label["affordance"] == "on_sphere" and trap not in m["best"]
        assert set(m["intended_best"]) <= set(m["best"])
        believed = [predicted_utility(believer, state, a) for a in item.candidates]
        assert believed[trap - 1] == max(believed) > max(label_utility(m["height_before"], lab) for lab in m["labels"])


def test_retired_sphere_top_v1_stays_loadable_and_regenerates_but_leaves_the_group():
    assert "gen-sphere-top-v3" in generated_ids() and "gen-sphere-top-v1" not in generated_ids()
    assert gen_suites.loadable_ids()["gen-sphere-top-v1"] == "sphere-top"
    from llmscaffold.evals.suites.catalog import load_suite

    v1 = load_suite("gen-sphere-top-v1")
    assert len(v1) == 250 and v1.items[0].meta["generator"]["version"] == 1 and "layout" not in v1.items[0].meta
    made = gen_suites.generate_suites(["gen-sphere-top-v1", "gen-sphere-top-v2"], 1, workers=1)
    assert made["gen-sphere-top-v1"][0][0].hash == json.loads(_first_line("gen-sphere-top-v1"))["hash"]
    assert made["gen-sphere-top-v2"][0][0].hash == json.loads(_first_line("gen-sphere-top-v2"))["hash"]
    assert load_generated("gen-sphere-top-v2").items[0].meta["generator"]["version"] == 2
    with pytest.raises(gen_suites.UserError, match="unknown generated suite 'gen-sphere-top-v4'"):
        gen_suites.generate_suites(["gen-sphere-top-v4"], 1)


def test_suites_relabelled_in_the_authors_physics_are_new_versions_and_the_old_keep_theirs():
    # a result recorded on gen-X-v1 keeps its meaning: v1 stays, labelled (and regenerated) in the
    # earlier constants; v2 labels the same drafts with the same release seeds in the authors'
    from llmscaffold.evals.suites.format import parse_suite

    assert "gen-cone-apex-v1" in generated_ids()  # every label stayed: the same id, the same bytes
    assert gen_suites.physics_of("gen-cone-apex-v1") == "authors"
    for sid, cat in generated_ids().items():
        ver = gen_suites.version(cat)
        if (cat, ver) not in gen_suites.RELABELS:
            continue
        old = f"gen-{cat}-v{ver - 1}"
        assert gen_suites.physics_of(sid) == "authors" and gen_suites.physics_of(old) == "tuned-0.6"
        new_item, old_item = (parse_suite([_first_line(s)], name=s, source=s).items[0] for s in (sid, old))
        assert new_item.meta["physics"] == "authors" and "physics" not in old_item.meta
        if new_item.meta["generator"]["attempt"] == old_item.meta["generator"]["attempt"]:
            assert (new_item.state, new_item.candidates) == (old_item.state, old_item.candidates)
        g = old_item.meta["generator"]
        assert gen_suites._key(cat, g["seed"], g["index"], g["attempt"]) == \
            gen_suites._key(cat, g["seed"], g["index"], g["attempt"], ver - 1)
    made = gen_suites.generate_suites(["gen-plank-bridge-v1"], 1, workers=1)  # in the earlier physics
    assert made["gen-plank-bridge-v1"][0][0].hash == json.loads(_first_line("gen-plank-bridge-v1"))["hash"]


def test_shipped_suites_cover_eight_categories_and_regenerate_identically():
    ids = generated_ids()
    assert len(ids) >= 8 and all(suite_path(s).exists() for s in ids)
    for sid, cat in ids.items():
        info = gen_suites.file_info(suite_path(sid))
        assert info["items"] >= 250
        first, _ = generate(cat, 1, workers=1)  # same code path, same seed: the shipped item 0
        shipped = json.loads(_first_line(sid))
        assert first[0].hash == shipped["hash"], sid


def _first_line(sid: str) -> str:
    with gzip.open(suite_path(sid), "rt", encoding="utf-8") as fh:
        return fh.readline()


def test_shipped_labels_match_a_fresh_physics_world():
    from llmscaffold.evals.suites.labels import symbolic_label
    from llmscaffold.physics import World
    from llmscaffold.symbolic import EffectModel, SceneGraph

    model = EffectModel()
    for sid in ("gen-offset-topple-v2", "gen-cone-apex-v1", "gen-plank-bridge-v2"):
        item = load_generated(sid).items[3]
        g = item.meta["generator"]
        key = gen_suites._key(item.meta["category"], g["seed"], g["index"], g["attempt"])
        for k, (action, label) in enumerate(zip(item.candidates, item.meta["labels"])):
            with World.from_state(item.state) as world:  # a new PyBullet client for every candidate
                out = world.execute(action, "kinematic", seed=action_seed(key, k))
            after = SceneGraph.from_state(out.state_after)
            assert (after.tower_height(), out.fell) == (label["physics"]["height_after"], label["physics"]["fell"])
            assert sorted([r.subject, r.object] for r in after.relations() if r.kind == "on") == label["physics"]["on"]
            assert symbolic_label(item.state, action, model) == label["symbolic"]
            assert label["agrees"] == (label["physics"]["height_after"] == label["symbolic"]["height_after"]
                                       and label["physics"]["fell"] == label["symbolic"]["fell"])


@pytest.fixture(scope="module")
def mixed_suite(tmp_path_factory):
    """Two offset-topple items where physics and the symbolic model disagree, and three where they agree."""
    from llmscaffold.evals.suites.format import write_suite

    items = load_generated("gen-offset-topple-v2").items
    dis = [i for i in items if i.meta["disagreement"]][:2]
    agree = [i for i in items if not i.meta["disagreement"]][:3]
    assert len(dis) == 2 and len(agree) == 3
    return write_suite(dis + agree, tmp_path_factory.mktemp("mixed") / "mixed.jsonl")


def test_disagreement_items_are_out_of_the_headline_unless_asked(mixed_suite, capsys):
    args = ["bench", str(mixed_suite), "--models", "echo", "--db", "m.db", "--no-plot"]
    assert main(args + ["--out", "a"]) == 0
    out = capsys.readouterr().out
    assert "| echo | interesting | 3 |" in out and "2 items where physics and the symbolic model disagree" in out
    summary = json.loads(open("a/summary.json").read())["summary"][0]
    assert summary["items"] == 3
    assert main(args + ["--out", "b", "--include-disagreements"]) == 0
    assert "| echo | interesting | 5 |" in capsys.readouterr().out
    assert json.loads(open("b/summary.json").read())["summary"][0]["items"] == 5


def test_list_shows_every_suite_with_size_category_and_hash(capsys):
    assert main(["bench", "--list"]) == 0
    out = capsys.readouterr().out
    for sid, cat in generated_ids().items():
        line = next(ln for ln in out.splitlines() if ln.startswith(sid + " "))
        info = gen_suites.file_info(suite_path(sid))
        assert cat in line and f" {info['items']} " in line and info["hash"] in line
    assert "sphere-top-v1 " in out and "curated" in out
    retired = next(ln for ln in out.splitlines() if ln.startswith("gen-sphere-top-v1 "))
    assert " retired " in retired and gen_suites.file_info(suite_path("gen-sphere-top-v1"))["hash"] in retired
    assert gen_suites.file_info(suite_path("gen-sphere-top-v3"))["hash"] == load_generated("gen-sphere-top-v3").hash


def test_a_loopback_bench_of_a_generated_suite_reruns_from_the_cache(tmp_path, capsys):
    from llmscaffold.backends.loopback import LoopbackServer

    items = list(load_generated("gen-cone-apex-v1").items[:8])
    path = gen_suites.write_gz(items, tmp_path / "gen-cone-small.jsonl.gz")
    reply = "<reasoning>The cone has a point on top.</reasoning>\nSelected action is : 2"
    with LoopbackServer(reply=reply) as server:
        argv = ["bench", str(path), "--models", "openai/loopback,echo", "--api-base", server.url,
                "--db", "l.db", "--out", "out", "--no-plot"]
        assert main(argv) == 0
        assert len(server.requests) == 8
        assert main(argv) == 0
        assert len(server.requests) == 8 and "0 new answers" in capsys.readouterr().out
