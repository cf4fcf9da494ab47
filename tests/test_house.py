"""The house rules, read from the source: no import circle among the project's modules, and
arrows between rooms point down (docs/architecture.md). Every import counts, lazy ones inside
functions and TYPE_CHECKING blocks included."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROOMS = ("core", "physics", "symbolic", "backends", "evals")


def module_files() -> dict[str, Path]:
    """llmscaffold.X.Y -> its file, for every module of the five rooms."""
    out = {}
    for room in ROOMS:
        for path in (ROOT / room).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(["llmscaffold", *parts])] = path
    return out


def _known(name: str, mods: dict[str, Path]) -> str | None:
    """The project module an imported name lives in (the longest known prefix), or None."""
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(mod: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """Every project module `mod` imports, anywhere in its file."""
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            # `from pkg import module` imports the module; `from module import name`, the module
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
        else:
            continue
        found |= {t for t in (_known(n, mods) for n in names) if t and t != mod}
    return found


def graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports."""
    mods = module_files()
    return {m: imports_of(m, p, mods) for m, p in mods.items()}


def circles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []
    for start in sorted(g):
        if start in index:
            continue
        work = [(start, iter(sorted(g[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def room(mod: str) -> str:
    """The room a module lives in: core.base, core.runtime, core.cli, core, physics, ..."""
    parts = mod.split(".")[1:]
    if parts[0] == "core" and len(parts) > 1 and parts[1] in ("base", "runtime", "cli"):
        return f"core.{parts[1]}"
    return parts[0]


# Which rooms each room may import (besides itself): the arrows of docs/architecture.md.
ALLOWED = {
    "core.base": set(),
    "symbolic": {"core.base"},
    "physics": {"core.base", "symbolic"},
    "backends": {"core.base"},
    "core": {"core.base", "symbolic", "physics", "backends"},
    "core.runtime": {"core.base", "core", "symbolic", "physics", "backends"},
    "evals": {"core.base", "core", "core.runtime", "symbolic", "physics", "backends"},
    "core.cli": {"core.base", "core", "core.runtime", "symbolic", "physics", "backends", "evals"},
}


def test_the_checker_sees_a_circle_and_a_lazy_import(tmp_path):
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(g) == [["a", "b", "c"]]
    mods = {"llmscaffold.x.one": tmp_path / "one.py", "llmscaffold.x.two": tmp_path / "two.py"}
    (tmp_path / "one.py").write_text("def f():\n    from llmscaffold.x import two\n")
    assert imports_of("llmscaffold.x.one", tmp_path / "one.py", mods) == {"llmscaffold.x.two"}


def test_no_import_circle():
    found = circles(graph())
    assert not found, "import circles (one side should own the shared names): " + "; ".join(
        " -> ".join(c) for c in found)


def test_arrows_point_down():
    wrong = sorted(f"{m} -> {t}" for m, targets in graph().items() for t in targets
                   if room(t) != room(m) and room(t) not in ALLOWED[room(m)])
    assert not wrong, "imports that point up the house (docs/architecture.md):\n" + "\n".join(wrong)


def test_evals_keeps_its_modules_in_rooms():
    loose = sorted(p.name for p in (ROOT / "evals").glob("*.py") if p.name != "__init__.py")
    assert len(loose) <= 12, loose
