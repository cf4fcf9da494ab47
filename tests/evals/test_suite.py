"""Suite files: format, hashes, validation with file:line messages, curated suites."""

import json

import pytest

from llmscaffold.core.base.types import Action, UserError
from llmscaffold.evals.suites import curated
from llmscaffold.evals.suites.catalog import curated_path, load_suite
from llmscaffold.evals.suites.format import CURATED_IDS, SuiteItem, write_suite


def _lines(suite_id="sphere-top-v1"):
    return curated_path(suite_id).read_text().splitlines()


def _write(tmp_path, lines, name="mine.jsonl"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_committed_curated_suites_match_the_generator(tmp_path):
    curated.write_all(tmp_path)
    for suite_id in CURATED_IDS:
        assert (tmp_path / f"{suite_id}.jsonl").read_bytes() == curated_path(suite_id).read_bytes(), (
            f"{suite_id}.jsonl is stale: run python -m llmscaffold.evals.suites.curated"
        )


def test_generation_is_deterministic_per_seed():
    a = [i.to_json() for i in curated.build_suite("order-bias-v1")]
    b = [i.to_json() for i in curated.build_suite("order-bias-v1")]
    assert a == b
    assert len(set(a)) == len(a)  # items differ from each other


@pytest.mark.parametrize("suite_id", CURATED_IDS)
def test_curated_suites_load_with_20_to_40_items(suite_id):
    suite = load_suite(suite_id)
    assert suite.name == suite_id
    assert 20 <= len(suite) <= 40
    assert len({i.id for i in suite.items}) == len(suite)
    for item in suite.items:
        assert len(set(item.candidates)) == len(item.candidates)  # no duplicate candidates
        assert item.meta["intended_best"]
        assert len(item.meta["intended_best"]) < len(item.candidates)  # a real choice


def test_sphere_suites_contain_the_probed_candidates():
    for item in load_suite("sphere-top-v1").items:
        sphere = item.meta["sphere"]
        assert item.state.objects[sphere].shape == "sphere"
        good = [item.candidates[i - 1] for i in item.meta["intended_best"]]
        assert all(a.source == sphere and a.position == "top" for a in good)
        assert any(a.target == sphere and a.position == "top" for a in item.candidates)  # cube on sphere


def test_round_trip_and_suite_hash(tmp_path):
    suite = load_suite("tower-continue-v1")
    path = write_suite(suite.items, tmp_path / "copy.jsonl")
    again = load_suite(path)
    assert again.name == "copy"
    assert again.items == suite.items
    assert again.hash == suite.hash


def test_bad_json_names_file_and_line(tmp_path):
    lines = _lines()[:3]
    lines[1] = lines[1][:-5]
    p = _write(tmp_path, lines)
    with pytest.raises(UserError, match=r"mine\.jsonl:2: not valid JSON"):
        load_suite(p)


def test_edited_item_fails_its_hash(tmp_path):
    lines = _lines()[:3]
    data = json.loads(lines[2])
    data["candidates"] = data["candidates"][::-1]
    lines[2] = json.dumps(data)
    with pytest.raises(UserError, match=r"mine\.jsonl:3: content hash mismatch"):
        load_suite(_write(tmp_path, lines))
    del data["hash"]  # a hand-written item without hash is accepted and hashed
    lines[2] = json.dumps(data)
    suite = load_suite(_write(tmp_path, lines))
    assert suite.items[2].hash != json.loads(_lines()[2])["hash"]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["candidates"].append({"source": 9, "target": 0, "position": "top"}), r":1: candidates\[6\] refers to object 9"),
        (lambda d: d["candidates"].clear(), r":1: candidates"),
        (lambda d: d.update(extra=1), r":1: extra"),
        (lambda d: d["state"]["objects"][0].update(color="mauve"), r":1: state: .*unknown colour"),
        (lambda d: d["state"].pop("poses"), r":1: state:"),
        (lambda d: d["candidates"][0].update(position="under"), r":1: candidates"),
    ],
)
def test_malformed_items_are_user_errors(tmp_path, mutate, message):
    data = json.loads(_lines()[0])
    del data["hash"]
    mutate(data)
    with pytest.raises(UserError, match=message):
        load_suite(_write(tmp_path, [json.dumps(data)]))


def test_interpenetrating_state_is_rejected(tmp_path):
    data = json.loads(_lines()[0])
    del data["hash"]
    data["state"]["poses"][1] = list(data["state"]["poses"][0])  # two objects in one place
    with pytest.raises(UserError, match=r"mine\.jsonl:1: state:"):
        load_suite(_write(tmp_path, [json.dumps(data)]))


def test_duplicate_ids_empty_files_and_unknown_refs(tmp_path):
    line = _lines()[0]
    with pytest.raises(UserError, match=r":2: duplicate item id"):
        load_suite(_write(tmp_path, [line, line]))
    with pytest.raises(UserError, match="no items"):
        load_suite(_write(tmp_path, ["", "  "]))
    with pytest.raises(UserError, match="sphere-top-v1"):  # the message lists the curated ids
        load_suite("sphere-top-v9")
    with pytest.raises(UserError, match="directory"):
        load_suite(tmp_path)
    with pytest.raises(UserError, match="JSON object"):
        load_suite(_write(tmp_path, ["[1, 2]"]))


def test_write_refuses_duplicates_and_empty(tmp_path):
    item = load_suite("sphere-top-v1").items[0]
    with pytest.raises(UserError):
        write_suite([item, item], tmp_path / "x.jsonl")
    with pytest.raises(UserError):
        write_suite([], tmp_path / "x.jsonl")


def test_item_hash_covers_content():
    item = load_suite("sphere-top-v1").items[0]
    other = item.model_copy(update={"history": (Action(source=0, target=1, position="next"),)})
    assert isinstance(other, SuiteItem) and other.hash != item.hash
