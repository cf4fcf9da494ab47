"""`llmscaffold report` end to end on a store filled with constructed steps."""

from __future__ import annotations

import base64
import re

import pytest

from llmscaffold.core.base.records import ModelCall
from llmscaffold.core.base.types import UserError
from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.store import RunStore
from llmscaffold.evals.report.build import ReportOptions, build_report, experiment_of, run_label

from steps_factory import height_session


def _fill(store: RunStore, config: ExperimentConfig, sessions: list[list[int]], llm: bool = False) -> str:
    run_id = store.start_run(config)
    for s, heights in enumerate(sessions):
        store.start_session(run_id, s, s)
        for rec in height_session(s, heights, run_id=run_id):
            if llm:
                rec = rec.model_copy(update={"decision": rec.decision.model_copy(update={
                    "calls": [ModelCall(model="scripted", prompt_tokens=50, completion_tokens=5)],
                    "messages": [{"role": "user", "content": "x"}]})})
            store.add_step(rec)
        store.finish_session(run_id, s)
    store.set_run_status(run_id, "done")
    return run_id


@pytest.fixture()
def db(tmp_path):
    path = tmp_path / "runs.db"
    with RunStore(path) as store:
        base = dict(name="exp1", objects="4 cubes", positions=("top", "next"), position_weights={"top": 2, "next": 1},
                    steps=3, sessions=4, mode="symbolic")
        rnd = _fill(store, ExperimentConfig(policy="random", **base), [[1, 2, 2], [2, 1, 1], [1, 2, 3], [2, 3, 4]])
        llm = _fill(store, ExperimentConfig(policy="llm", model="scripted", **base),
                    [[2, 3, 4], [2, 3, 4], [2, 4, 4], [2, 3, 3]], llm=True)
        empty = store.start_run(ExperimentConfig(name="exp3", policy="random", sessions=1))
    return path, rnd, llm, empty


def test_report_writes_markdown_html_and_figures(db, tmp_path):
    path, rnd, llm, empty = db
    res = build_report(path, tmp_path / "out", ReportOptions(snapshots=False, exact=False, n_boot=200))
    assert res.runs == [rnd, llm]
    assert any(empty in n for n in res.notes)  # a run without steps is named, not silently dropped
    md = res.markdown.read_text()
    assert "exp1 random" in md and "exp1 llm scripted" in md
    assert "| exp1 random | " + rnd in md
    assert "1/4" in md and "3/4" in md  # sessions reaching the tallest tower (4)
    # mean height after step 3: random (2+1+3+4)/4, llm (4+4+4+3)/4
    assert "| exp1 random | 1.50 | 2.00 | 2.50 |" in md and "| exp1 llm scripted | 2.00 | 3.25 | 3.75 |" in md
    assert "p (Mann-Whitney)" in md
    assert "The paper's reported outcomes beside ours" in md and "much earlier than random" in md
    for fig in res.figures:
        assert fig.exists() and fig.with_suffix(".svg").exists()
        assert f"figures/{fig.name}" in md
    page = res.html.read_text()
    assert "<img src=\"figures" not in page  # self-contained: no links to files
    uris = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(uris) == len(res.figures)
    assert base64.b64decode(uris[0])[:4] == b"\x89PNG"
    assert "<td>600+60</td>" in page  # tokens of the llm run: 12 calls of 50 + 5


def test_report_runs_filter_and_comparison(db, tmp_path):
    path, rnd, llm, _ = db
    res = build_report(path, tmp_path / "out", ReportOptions(run_ids=[llm], snapshots=False, exact=False, n_boot=200))
    assert res.runs == [llm]
    assert "exp1 random" not in res.markdown.read_text()


def test_report_exact_faithfulness_and_snapshots(db, tmp_path):
    path, rnd, _, _ = db
    res = build_report(path, tmp_path / "out", ReportOptions(run_ids=[rnd], exact_steps=3, n_boot=200))
    [f] = res.faithfulness
    assert f.test_step == 3 and f.sessions == 4 and len(f.exact) == 3
    assert 0 < f.exact[-1] < 0.1  # a 4-tower in 3 random steps is rare
    assert f.empirical == [0.0, 0.0, 0.25]  # session 3 built the 4-tower at step 3
    md = res.markdown.read_text()
    assert "Random baseline vs the exact computation" in md
    snaps = sorted((tmp_path / "out" / "snapshots").glob("*.png"))
    assert snaps and all(p.read_bytes()[:4] == b"\x89PNG" for p in snaps)
    assert "snapshots/" in md and "tallest: session 3, step 3" in md
    # the replay of the tallest-tower session: linked from the Markdown, inlined in the page
    [gif] = res.replays
    assert gif.name.endswith("_s3.gif") and f"(replays/{gif.name})" in md
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 2 * 3 and im.size == (480, 360 + 64)  # before and after of each of 3 steps
    assert "data:image/gif;base64," in res.html.read_text()


def test_no_replay_leaves_the_replays_out(db, tmp_path, capsys):
    path, rnd, _, _ = db
    assert main(["report", "--db", str(path), "--out", str(tmp_path / "o"), "--runs", rnd, "--no-exact",
                 "--no-replay"]) == 0
    assert "replays:" not in capsys.readouterr().out
    assert not (tmp_path / "o" / "replays").exists() and "Replays" not in (tmp_path / "o" / "report.md").read_text()
    assert list((tmp_path / "o" / "snapshots").glob("*.png"))  # snapshots still made


def test_bad_input_is_one_line_user_error(tmp_path, capsys):
    with pytest.raises(UserError, match="no run store"):
        build_report(tmp_path / "missing.db", tmp_path / "out")
    assert not (tmp_path / "missing.db").exists()
    RunStore(tmp_path / "empty.db").close()
    with pytest.raises(UserError, match="no runs with recorded steps"):
        build_report(tmp_path / "empty.db", tmp_path / "out")
    assert main(["report", "--db", str(tmp_path / "missing.db"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no run store" in err


def test_unknown_run_id(db, tmp_path, capsys):
    path, *_ = db
    assert main(["report", "--db", str(path), "--out", str(tmp_path / "o"), "--runs", "nope"]) == 2
    assert "no run 'nope'" in capsys.readouterr().err


def test_cli_report_prints_paths(db, tmp_path, capsys):
    path, *_ = db
    assert main(["report", "--db", str(path), "--out", str(tmp_path / "o"), "--no-snapshots", "--no-exact"]) == 0
    out, err = capsys.readouterr()
    assert "report.html" in out and (tmp_path / "o" / "report.html").exists()
    assert "\r" not in err + out and "%|" not in err and "part/s" not in err  # no progress bar off a terminal


def test_run_label():
    cfg = ExperimentConfig(name="exp4", policy="llm", model="gpt-3.5-turbo", variant="novel")
    assert run_label(cfg) == "exp4 llm gpt-3.5-turbo"  # novel is exp4's own variant
    cfg = ExperimentConfig(name="exp2", policy="llm", model="m", variant="novel")
    assert run_label(cfg) == "exp2 llm m novel"
    assert run_label(ExperimentConfig(name="exp3", policy="random")) == "exp3 random"
    assert run_label(ExperimentConfig(name="exp3-random", policy="random")) == "exp3 random"
    assert experiment_of(ExperimentConfig(name="exp3-random", policy="random")) == "exp3"
    assert experiment_of(ExperimentConfig(name="my-random", policy="oracle")) == "my-random"


def test_prompt_variant_comparison_and_paper_counts(tmp_path):
    path = tmp_path / "v.db"
    with RunStore(path) as store:
        base = dict(objects="4 cubes", positions=("top", "next"), steps=3, sessions=3, mode="symbolic",
                    policy="llm", model="scripted")
        _fill(store, ExperimentConfig(name="exp2", variant="interesting", **base), [[2, 3, 4], [2, 3, 4], [2, 3, 3]])
        _fill(store, ExperimentConfig(name="exp4", variant="novel", **base), [[2, 2, 1], [1, 2, 2], [2, 1, 2]])
        _fill(store, ExperimentConfig(name="exp2-random", **{**base, "policy": "random"}), [[1, 2, 2]] * 3)
    res = build_report(path, tmp_path / "out", ReportOptions(snapshots=False, exact=False, n_boot=200))
    md = res.markdown.read_text()
    assert "## Prompt variants: interesting (exp2) vs novel (exp4)" in md
    assert (tmp_path / "out" / "figures" / "compare_exp2_exp4.png").exists()
    # exp2-random is reported under exp2, beside the paper's count for random (1 of 40)
    assert "exp2 random" in md and "random 1/40" in md
    section = md.split("## exp4")[0]
    assert "exp2 random" in section.split("## exp2")[1]


def test_cli_report_json_carries_the_markdown_tables(db, tmp_path, capsys):
    import json

    path, *_ = db
    assert main(["report", "--db", str(path), "--out", str(tmp_path / "o"), "--no-snapshots", "--no-exact",
                 "--json"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)  # one document, nothing else on stdout
    assert "report.html" in err  # the human lines went to stderr
    md = (tmp_path / "o" / "report.md").read_text()
    assert doc["markdown"] == str(tmp_path / "o" / "report.md") and len(doc["runs"]) == 2
    assert len(doc["tables"]) == md.count("\n|---") >= 3  # every table of the Markdown, no other
    for t in doc["tables"]:
        assert t["section"] and "| " + " | ".join(t["headers"]) + " |" in md
        for row in t["rows"]:
            assert "| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" in md, row
    runs = next(t for t in doc["tables"] if t["section"] == "Runs")
    assert len(runs["rows"]) == 2 and any(re.search(r"\d\.\d", c) for c in runs["rows"][0])
