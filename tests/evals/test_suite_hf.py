"""`bench --export-suite --format hf`: parquet rows and a dataset card that give back the same items."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest
import yaml

from llmscaffold.core.base.types import UserError
from llmscaffold.core.cli.main import main
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.hf import DATA_FILE, item_from_row, read_parquet, schema

GENERATED = "gen-plank-bridge-v1"  # generated, labelled in physics, with disagreements and scene notes


def _export(suite: str, out, capsys) -> str:
    assert main(["bench", "--export-suite", suite, "--format", "hf", "--out", str(out)]) == 0
    return capsys.readouterr().out


def _card(out) -> tuple[dict, str]:
    text = (out / "README.md").read_text(encoding="utf-8")
    _, head, body = text.split("---\n", 2)
    return yaml.safe_load(head), body


def test_a_generated_suite_round_trips_through_parquet_with_every_hash(tmp_path, capsys):
    suite = load_suite(GENERATED)
    printed = _export(GENERATED, tmp_path / "ds", capsys)
    assert f"wrote {len(suite.items)} items of {GENERATED} (suite hash {suite.hash})" in printed
    table = pq.read_table(tmp_path / "ds" / DATA_FILE)
    assert table.schema.equals(schema()) and table.num_rows == len(suite.items) == 250
    back = read_parquet(tmp_path / "ds" / DATA_FILE)
    assert [i.hash for i in back.items] == [i.hash for i in suite.items] and back.hash == suite.hash
    assert back.items == suite.items  # the same items, field for field, not only the same hashes
    rows = table.to_pylist()
    for row, item in zip(rows, suite.items):
        labels = item.meta["labels"]
        assert row["hash"] == item.hash and row["best"] == item.meta["best"]
        assert [p["height_after"] for p in row["physics"]] == [lab["physics"]["height_after"] for lab in labels]
        assert [s["fell"] for s in row["symbolic"]] == [lab["symbolic"]["fell"] for lab in labels]
        assert row["agrees"] == [lab["agrees"] for lab in labels]
        assert row["affordance"] == [lab["affordance"] for lab in labels]
    assert any(r["disagreement"] for r in rows) and any(a is not None for r in rows for a in r["affordance"])
    # the prompt is the bench's, scene note included, under the default variant
    noted = next(r for r, i in zip(rows, suite.items) if i.meta.get("scene_note"))
    assert json.loads(noted["meta_json"])["scene_note"] in noted["user_prompt"]
    assert noted["variant"] == "interesting" and "interesting outcome" in noted["system_prompt"]
    assert "1 ) " + noted["candidate_sentences"][0] in noted["user_prompt"]

    header, body = _card(tmp_path / "ds")
    assert header["license"] == "mit" and header["size_categories"] == ["n<1K"]
    assert "robotics" in header["task_categories"]
    assert header["configs"] == [{"config_name": "default", "data_files": [{"split": "test", "path": DATA_FILE}]}]
    assert [f["name"] for f in header["dataset_info"]["features"]] == schema().names
    assert header["dataset_info"]["splits"] == [{"name": "test", "num_examples": 250}]
    assert suite.hash in body and "PyBullet" in body and "seed 7108" in body


def test_an_edited_row_is_caught_by_its_hash(tmp_path, capsys):
    _export("sphere-top-v1", tmp_path / "ds", capsys)
    row = pq.read_table(tmp_path / "ds" / DATA_FILE).to_pylist()[0]
    assert item_from_row(row).hash == row["hash"]
    row["poses"][0][0] += 0.001
    with pytest.raises(UserError, match="content hash mismatch"):
        item_from_row(row)


def test_a_curated_suite_carries_the_symbolic_predictions(tmp_path, capsys):
    suite = load_suite("sphere-top-v1")
    _export("sphere-top-v1", tmp_path / "ds", capsys)
    rows = pq.read_table(tmp_path / "ds" / DATA_FILE).to_pylist()
    assert read_parquet(tmp_path / "ds" / DATA_FILE).hash == suite.hash
    assert all(r["physics"] is None and r["agrees"] is None for r in rows)
    assert all(len(r["symbolic"]) == len(r["candidates"]) and r["symbolic"][0]["status"] for r in rows)
    # a sphere under a cube breaks an affordance; the symbolic model says where
    assert any(a for r in rows for a in r["affordance"])
    assert main(["bench", "--export-suite", "sphere-top-v1", "--out", str(tmp_path / "j"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)["export"]  # --json: the one document on stdout
    assert doc["suite_hash"] == suite.hash and doc["items"] == len(suite.items) and doc["data"].endswith(DATA_FILE)
    header, body = _card(tmp_path / "ds")
    assert "Curated" in body and header["dataset_info"]["splits"][0]["num_examples"] == len(suite.items)


@pytest.mark.parametrize("argv, says", [
    (["--export-suite", "sphere-top-v1"], "give it with --out DIR"),
    (["sphere-top-v1", "--export-suite", "sphere-top-v1", "--out", "d"], "leave out the suite"),
    (["--export-suite", "sphere-top-v1", "--out", "d", "--variants", "interesting,tower"], "one --variants"),
    (["--export-suite", "sphere-top-v1", "--out", "d", "--variants", "bogus"], "unknown prompt variant"),
    (["--export-suite", "no-such-suite", "--out", "d"], "no suite 'no-such-suite'"),
])
def test_bad_export_arguments_are_one_line(argv, says, capsys, tmp_path):
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "d" / DATA_FILE).exists()


def test_datasets_reads_the_export_back_with_the_same_hashes_and_features(tmp_path, capsys, monkeypatch):
    datasets = pytest.importorskip("datasets")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    suite = load_suite(GENERATED)
    out = tmp_path / "ds"
    _export(GENERATED, out, capsys)
    ds = datasets.load_dataset("parquet", data_files=str(out / DATA_FILE), split="train",
                               cache_dir=str(tmp_path / "cache"))
    assert [item_from_row(r).hash for r in ds] == [i.hash for i in suite.items]
    header, _ = _card(out)
    assert header["dataset_info"]["features"] == ds.features._to_yaml_list()  # the card says what datasets reads
    by_card = datasets.load_dataset(str(out), split="test", cache_dir=str(tmp_path / "cache2"))  # the card's configs
    assert by_card["hash"] == [i.hash for i in suite.items]
