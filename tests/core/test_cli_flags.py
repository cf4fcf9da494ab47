"""The shared flags: defined once, present with the same help wherever they apply; examples end every help."""

from __future__ import annotations

import argparse
import inspect
import shlex

import pytest

from llmscaffold.core.cli import flags
from llmscaffold.core.cli.flags import SHARED, add_shared
from llmscaffold.core.cli.main import COMMANDS, build_parser

APPLIES = {
    # command      db  out  json no_progress quiet seed   (a new command adds its row here)
    "run":         "db      json no_progress quiet seed",
    "experiments": "        json",
    "describe":    "        json                   seed",
    "bench":       "db  out json no_progress quiet seed",
    "report":      "db  out json no_progress quiet seed",
    "export":      "db  out json             quiet",
    "demo":        "    out json no_progress quiet seed",
    "learn":       "db  out json no_progress quiet",
    "replay":      "db  out      no_progress quiet",
    "reproduce":   "db  out json no_progress quiet",
    "view":        "db  out      no_progress quiet",
    "compare-exploration": "db  out json no_progress quiet",
}
"""Which shared flags each command takes."""

FIGURES = ("bench", "report", "learn", "reproduce", "demo", "compare-exploration")
"""Commands that compute figures: each prints them as JSON with --json."""


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {s: a for a in p._actions for s in a.option_strings}


def test_the_table_names_every_command():
    assert set(_commands()) == set(APPLIES) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(APPLIES))
def test_shared_flags_exist_where_they_apply_with_one_help(command):
    p = _commands()[command]
    options = _options(p)
    wanted = set(APPLIES[command].split())
    for name, spec in SHARED.items():
        if name in wanted:
            action = options.get(spec["flags"][-1])
            assert action is not None, f"{command} lacks {spec['flags'][-1]}"
            assert action.dest == name and tuple(action.option_strings) == spec["flags"]
            assert action.help == spec["help"], f"{command} {spec['flags'][-1]}: its own help"
            rendered = p.format_help()
            assert "%(" not in rendered and "default: None" not in rendered
        else:  # a flag of that name made by hand would have its own help: none at all
            assert not set(spec["flags"]) & set(options), f"{command} has {spec['flags'][-1]} outside the table"
    assert not (set(FIGURES) & {command}) or "json" in wanted


@pytest.mark.parametrize("command", sorted(APPLIES))
def test_a_command_that_shows_progress_can_turn_it_off(command):
    module = __import__(f"llmscaffold.core.cli.cmd_{command.replace('-', '_')}", fromlist=["run"])
    source = inspect.getsource(module)
    shows = "bar(" in source or "progress=" in source
    wanted = APPLIES[command].split()
    assert shows == ("no_progress" in wanted), command
    if "no_progress" in wanted:  # and quiet turns it off too
        assert "quiet" in wanted and "progress_on(args)" in source


@pytest.mark.parametrize("command", sorted(APPLIES))
def test_help_ends_with_two_or_three_examples(command):
    text = _commands()[command].format_help().rstrip()
    head, sep, tail = text.rpartition("\nexamples:\n")
    assert sep, f"{command} --help has no examples"
    lines = tail.splitlines()
    assert 2 <= len(lines) <= 3 and all(ln.startswith(f"  llmscaffold {command}") for ln in lines), lines
    for line in lines:  # each example is a command line the parser takes
        words = shlex.split(line)[1:]
        words = words[: min([words.index(w) for w in (">", "<") if w in words] or [len(words)])]
        assert build_parser().parse_args(words).command == command


def test_a_command_may_not_give_a_shared_flag_its_own_help():
    p = argparse.ArgumentParser()
    with pytest.raises(ValueError, match="only default, metavar, required"):
        add_shared(p, "db", db={"help": "mine"})
    with pytest.raises(ValueError, match="not a shared flag"):
        add_shared(p, "database")
    add_shared(p, "db", "seed", seed={"default": None})
    assert p.parse_args([]).seed is None and p.parse_args(["--seed", "3", "--db", "x.db"]).db == "x.db"


def test_quiet_keeps_the_result_and_json_moves_human_text_to_stderr(capsys):
    doc = '{\n  "x": null\n}\n'  # strict JSON: NaN as null
    for json_, quiet, out, err in ((False, False, "result\nnote\nprinted\n", "warn\n"),
                                   (False, True, "result\n", ""),
                                   (True, False, doc, "result\nnote\nprinted\nwarn\n"),
                                   (True, True, doc, "")):
        c = flags.Console(argparse.Namespace(json=json_, quiet=quiet))
        c.result("result")
        c.note("note")
        with c.human():
            print("printed")
        c.warn("warn")
        c.emit({"x": float("nan")})
        assert capsys.readouterr() == (out, err), (json_, quiet)
