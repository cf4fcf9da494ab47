"""`llmscaffold experiments`: every preset names the source of its mode, weights, re-asks and object order."""

from llmscaffold.core.cli.main import main
from llmscaffold.core.presets import PRESETS


def test_every_preset_names_its_sources(capsys):
    assert main(["experiments"]) == 0
    out = capsys.readouterr().out
    blocks = out.split("\n\n")[0].split("\nexp")
    assert len(blocks) == len(PRESETS)
    for block in blocks:
        for label in ("mode", "weights", "re-asks", "object order"):
            assert f"source of {label}: " in block
    assert "mode arm" in out and "20 re-asks" in out and "object order random" in out
