"""Image observation in the llm policy and `llmscaffold run`: what the model gets, what the store keeps."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from llmscaffold.backends import LLMClient, LoopbackServer, MemoryCache, ScriptedBackend
from llmscaffold.core.base.records import Observation
from llmscaffold.core.base.types import SceneState, WorldConfig, make_objects
from llmscaffold.core.cli.main import main
from llmscaffold.core.observation import SceneImager
from llmscaffold.core.prompts import IMAGE_LINE
from llmscaffold.core.runtime.policy_llm import LLMPolicy
from llmscaffold.core.store import RunStore


@pytest.fixture(scope="module")
def server():
    with LoopbackServer(reply="<reasoning>up</reasoning> Selected action is : 1") as srv:
        yield srv


@pytest.fixture(scope="module")
def state() -> SceneState:
    from llmscaffold.physics import World

    with World(WorldConfig(objects=make_objects(["cube"] * 3 + ["sphere"]))) as world:
        return world.reset(5)


def _vision_policy(server, observation: str) -> LLMPolicy:
    return LLMPolicy(model="openai/vlm", client_options={"api_base": server.url}, cache=MemoryCache(),
                     observation=observation)


@pytest.mark.parametrize("observation", ["text+image", "image"])
def test_the_model_gets_the_picture_of_the_state_the_prompt_describes(server, state, observation):
    before = len(server.requests)
    decision = _vision_policy(server, observation).choose(Observation(state=state, seed=7))
    assert len(server.requests) == before + 1
    (received,) = server.images[-1]
    with SceneImager() as fresh:  # an independent render of the observed state
        expected = fresh.image(state)
    assert (received.width, received.height) == (512, 384)
    assert received.sha256 == expected.sha256 == decision.image.sha256
    assert decision.observation == observation and (decision.image.width, decision.image.height) == (512, 384)
    text = server.requests[-1]["messages"][1]["content"][0]["text"]
    assert "Possible actions:" in text and "1 ) " in text
    if observation == "image":  # no state description: the picture stands for it
        assert text.startswith(IMAGE_LINE) and "There is a" not in text
    else:
        assert text.startswith("There is a") and IMAGE_LINE not in text
    recorded = json.dumps(decision.messages)
    assert f"sha256:{expected.sha256}" in recorded and "base64" not in recorded and len(recorded) < 4000


def test_text_observation_renders_nothing_and_sends_strings(monkeypatch, state):
    def refuse(*a, **k):
        raise AssertionError("a text observation must not render")

    monkeypatch.setattr("llmscaffold.core.observation.SceneImager", refuse)
    backend = ScriptedBackend(["Selected action is : 2"])
    policy = LLMPolicy(client=LLMClient("scripted", backend=backend), model="scripted")
    decision = policy.choose(Observation(state=state, seed=7))
    assert decision.observation == "text" and decision.image is None
    assert all(isinstance(m["content"], str) for m in backend.calls[0][0])


def test_a_run_records_each_steps_image_hash_not_its_bytes(server):
    db = "vision.db"
    before = len(server.requests)
    argv = ["run", "--model", "openai/vlm", "--api-base", server.url, "--observation", "text+image",
            "--steps", "2", "--sessions", "1", "--objects", "3 cubes", "--db", db, "--no-progress"]
    assert main(argv) == 0
    sent = [imgs[0] for imgs in server.images[before:]]
    with RunStore(db) as store:
        (run,) = store.runs()
        steps = list(store.steps(run.run_id))
    assert run.config["policy_options"]["observation"] == "text+image"
    assert len(steps) == 2 == len(sent)
    with SceneImager() as fresh:
        for rec, got in zip(steps, sent):
            assert rec.decision.image.sha256 == got.sha256 == fresh.image(rec.state_before).sha256
            assert len(rec.model_dump_json()) < 20_000  # hashes, never megabytes of base64
    from llmscaffold.evals.viewer.build import step_view
    from llmscaffold.symbolic import EffectModel

    prompt = step_view(steps[0], EffectModel(), {})["prompt"]  # the viewer shows text and names the picture
    assert f"[image sha256:{sent[0].sha256}]" in prompt and "'type'" not in prompt and "There is a" in prompt
    assert main(["run", "--run", run.run_id, "--db", db, "--observation", "image"]) == 2  # a resume keeps it


def test_text_only_models_and_bad_flags_are_one_line_and_exit_2(capsys):
    cases = [
        (["--model", "local/smollm2", "--observation", "image"], "model 'local/smollm2' cannot take images"),
        (["--model", "echo", "--observation", "video"], "unknown observation 'video'"),
        (["--model", "echo", "--observation", "image", "--image-size", "512"], "WIDTHxHEIGHT"),
        (["--model", "echo", "--image-size", "512x384"], "applies to an image observation"),
        (["--policy", "random", "--observation", "image"], "apply to the llm"),
    ]
    for flags, why in cases:
        assert main(["run", *flags, "--steps", "1", "--sessions", "1", "--db", "refused.db", "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert why in err and len(err.splitlines()) == 1, err
    assert not any(Path(".").glob("refused.db*"))  # refused before anything was created


def test_scene_image_hash_is_the_sha256_of_its_png(state):
    with SceneImager((320, 240)) as imager:
        img = imager.image(state)
        assert imager.image(state) is img and imager.rendered == 1  # kept: a re-ask renders nothing
    assert img.sha256 == hashlib.sha256(img.png).hexdigest() and (img.width, img.height) == (320, 240)
