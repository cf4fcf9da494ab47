"""Report figures are named by run id and grouped by what was run, whatever the run names."""

from __future__ import annotations

import re

from llmscaffold.core.cli.main import main
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.store import RunStore
from llmscaffold.evals.report.build import ReportOptions, build_report, file_stem

from steps_factory import height_session

OPTS = ReportOptions(snapshots=False, exact=False, n_boot=100)


def _fill(store: RunStore, config: ExperimentConfig, sessions: list[list[int]]) -> str:
    run_id = store.start_run(config)
    for s, heights in enumerate(sessions):
        store.start_session(run_id, s, s)
        for rec in height_session(s, heights, run_id=run_id):
            store.add_step(rec)
        store.finish_session(run_id, s)
    store.set_run_status(run_id, "done")
    return run_id


BASE = dict(objects="4 cubes", positions=("top", "next"), steps=3, sessions=2, mode="symbolic", policy="random")


def _sections(md: str) -> dict[str, str]:
    parts = re.split(r"^## ", md, flags=re.MULTILINE)
    return {p.splitlines()[0]: p for p in parts[1:]}


def test_names_that_slug_alike_get_their_own_figures(tmp_path):
    path = tmp_path / "r.db"
    with RunStore(path) as store:
        a = _fill(store, ExperimentConfig(name="x y", **BASE), [[1, 2, 2], [1, 1, 1]])
        b = _fill(store, ExperimentConfig(name="x_y", **BASE), [[2, 3, 4], [2, 3, 4]])
    res = build_report(path, tmp_path / "out", OPTS)
    names = [f.name for f in res.figures]
    assert len(names) == len(set(names)) == 6  # three figures per run, none shared
    md = res.markdown.read_text()
    sections = _sections(md)
    assert f"figures/{file_stem(a)}_heights.png" in sections["x y: 4 cubes; top, next"]
    assert f"figures/{file_stem(b)}_heights.png" in sections["x_y: 4 cubes; top, next"]
    assert file_stem(a) != file_stem(b)


def test_one_name_with_other_objects_is_two_groups_never_compared(tmp_path):
    path = tmp_path / "g.db"
    with RunStore(path) as store:
        _fill(store, ExperimentConfig(name="same", **BASE), [[1, 2, 2], [1, 1, 1]])
        _fill(store, ExperimentConfig(name="same", **{**BASE, "objects": "3 cubes + 1 sphere"}),
              [[1, 2, 2], [1, 1, 2]])
        _fill(store, ExperimentConfig(name="same", **{**BASE, "position_weights": {"top": 1, "next": 1}}),
              [[1, 2, 3], [1, 1, 2]])
    res = build_report(path, tmp_path / "out", OPTS)
    md = res.markdown.read_text()
    headings = [h for h in _sections(md) if h.startswith("same")]
    assert len(headings) == 3 and len(set(headings)) == 3, headings
    for heading in headings:  # each group holds one run: no test of one task against another
        assert "p (Mann-Whitney)" not in _sections(md)[heading]
    assert len(res.figures) == 9


def test_a_run_with_a_5000_character_name_is_reported(tmp_path, capsys):
    path = tmp_path / "long.db"
    with RunStore(path) as store:
        run_id = _fill(store, ExperimentConfig(name="n" * 5000, **BASE), [[1, 2, 2], [1, 1, 1]])
    assert len(run_id) > 5000
    assert main(["report", "--db", str(path), "--out", str(tmp_path / "out"), "--no-exact"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    figures = list((tmp_path / "out" / "figures").glob("*.png"))
    assert figures and all(len(f.name) < 100 for f in figures)
    snaps = list((tmp_path / "out" / "snapshots").glob("*.png"))
    assert all(len(f.name) < 120 for f in snaps)
    gifs = list((tmp_path / "out" / "replays").glob("*.gif"))
    assert gifs and all(len(f.name) < 120 for f in gifs)
