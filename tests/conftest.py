"""Test isolation: every test runs in its own temporary working directory, without network."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

if "RAY_AUTH_TOKEN_PATH" not in os.environ:
    # Ray 2.5x starts clusters with token authentication: every node `ray start` makes here, every
    # driver and the in-process cluster share one token of this test session (not ~/.ray's).
    import atexit
    import secrets

    _token_dir = tempfile.mkdtemp(prefix="raytok")
    atexit.register(shutil.rmtree, _token_dir, True)
    _token = os.path.join(_token_dir, "auth_token")
    with open(_token, "w") as fh:
        fh.write(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = _token


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--runslow") or os.environ.get("LLMSCAFFOLD_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow (scripts/test.sh does)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def _local_model_problem(model: str | None = None) -> str | None:
    """Why the embedded model (SmolLM2 unless named) cannot run here, or None when it can."""
    from llmscaffold.evals.experiments.demo import local_model_problem

    return local_model_problem() if model is None else local_model_problem(model)


def pytest_runtest_setup(item: pytest.Item) -> None:
    # Tests marked local_model need llama-cpp-python and SmolLM2, or the model the marker names
    # (@pytest.mark.local_model("local/gemma3-270m")). Where the install should have them (CI, or
    # LLMSCAFFOLD_REQUIRE_MODEL=1), missing them is a failure, never a quiet skip.
    marker = item.get_closest_marker("local_model")
    if marker is None:
        return
    problem = _local_model_problem(*marker.args[:1])
    if problem is None:
        return
    if os.environ.get("LLMSCAFFOLD_REQUIRE_MODEL") == "1" or os.environ.get("CI") == "true":
        pytest.fail(f"the embedded model is required here but unavailable: {problem}", pytrace=False)
    pytest.skip(f"embedded model unavailable: {problem}; pip install 'llmscaffold[local]'")


@pytest.fixture(autouse=True)
def _isolated_home(tmp_path, monkeypatch):
    """Point the project home and the working directory at tmp_path; strip API keys."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LLMSCAFFOLD_HOME", str(tmp_path))
    for key in ("OPENAI_API_KEY", "ANTHROPIC_API_KEY", "GEMINI_API_KEY", "MISTRAL_API_KEY"):
        monkeypatch.delenv(key, raising=False)
    yield


@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray cluster for every Ray test of the session: 2 CPUs, no dashboard, loopback only."""
    ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        # The workers get the environment of the cluster started here: the loopback server's dummy
        # key is set for the start only (a runtime_env would not use the workers Ray prestarts).
        before = os.environ.get("OPENAI_API_KEY")
        os.environ["OPENAI_API_KEY"] = "sk-loopback-dummy"
        try:
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
        finally:
            if before is None:
                del os.environ["OPENAI_API_KEY"]
            else:
                os.environ["OPENAI_API_KEY"] = before
    yield ray
    ray.shutdown()


class RayNode:
    """One `ray start --block` node in a process group of its own, with its own temp dir."""

    def __init__(self, port: int, head: bool = True) -> None:
        self.port, self.address = port, f"127.0.0.1:{port}"
        self.temp = tempfile.mkdtemp(prefix="rayh" if head else "rayn")  # short: socket paths fit 107 chars
        where = ["--head", f"--port={port}", "--include-dashboard=false"] if head else [f"--address={self.address}"]
        self.proc = subprocess.Popen(
            [os.path.join(os.path.dirname(sys.executable), "ray"), "start", *where, "--num-cpus=1",
             "--disable-usage-stats", "--block", f"--temp-dir={self.temp}"],
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=dict(os.environ, OPENAI_API_KEY="sk-loopback-dummy", RAY_USAGE_STATS_ENABLED="0"))
        if head:
            deadline = time.monotonic() + 60
            while True:
                try:
                    socket.create_connection(("127.0.0.1", port), timeout=1).close()
                    break
                except OSError:
                    assert self.proc.poll() is None and time.monotonic() < deadline, "the head node did not start"
                    time.sleep(0.1)

    def stop(self) -> None:
        """SIGKILL the node and every process it started; remove its temp dir."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        shutil.rmtree(self.temp, ignore_errors=True)


def free_port() -> int:
    """A loopback TCP port nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def head_node():
    """A head node of its own (`ray start --head --block` in a new process group), and its address."""
    node = RayNode(free_port())
    try:
        yield node.proc, node.address
    finally:
        node.stop()
