"""bench/tabletop_picture.py: the README's picture is an 800x600 PNG, the same bytes every time."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import tabletop_picture  # noqa: E402


def test_the_readme_picture_is_written_the_same_twice(tmp_path, capsys):
    a, b = tmp_path / "a" / "tabletop.png", tmp_path / "b.png"
    assert tabletop_picture.main(["--out", str(a)]) == 0
    assert tabletop_picture.main(["--out", str(b)]) == 0
    data = a.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == 800
    assert int.from_bytes(data[20:24], "big") == 600
    assert data == b.read_bytes()
    assert "rendered in" in capsys.readouterr().out
