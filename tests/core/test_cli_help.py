"""The CLI starts fast: --help imports none of the heavy libraries."""

import subprocess
import sys
import time


def test_help_is_fast_and_light():
    code = (
        "import sys, time; t=time.perf_counter();"
        "from llmscaffold.core.cli.main import build_parser; build_parser().format_help();"
        "heavy=[m for m in ('pybullet','litellm','llama_cpp','matplotlib','networkx','ray','sklearn','trimesh','scipy') if m in sys.modules];"
        "print(heavy, time.perf_counter()-t)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    heavy, seconds = out.rsplit(" ", 1)
    assert heavy.strip() == "[]"
    assert float(seconds) < 1.0


def test_cli_help_exit_zero():
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "llmscaffold" in r.stdout
    assert time.perf_counter() - t < 5


def test_version_names_the_parts_that_decide_results():
    from importlib.metadata import version

    r = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "--version"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip()
    assert line.startswith(f"llmscaffold {version('llmscaffold')} (")
    assert f"pybullet {version('pybullet')}" in line and f"litellm {version('litellm')}" in line
    from llmscaffold.evals.suites.generated import VERSIONS

    assert "llama-cpp-python " in line and "suite generators v1, " in line
    # every category past v1 is named with its version (the suites' ids follow them)
    assert all(f"{c} v{v}" in line for c, v in VERSIONS.items() if v != 1)
