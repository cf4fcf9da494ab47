"""ExperimentConfig rules: weights follow positions, no credentials in stored options, no workers."""

import json

import numpy as np
import pytest

from llmscaffold.core.base.types import Pose, SceneState, UserError, make_objects
from llmscaffold.core.candidates import ActionSampler, make_candidates
from llmscaffold.core.config import ExperimentConfig, load_config, make_config
from llmscaffold.core.presets import get_preset


def test_new_positions_without_weights_get_the_defaults():
    exp1 = get_preset("exp1").config  # weights top 2 : next 1
    c = make_config(exp1, positions="top,next,front")
    assert c.position_weights is None and c.weights() == {"top": 1.0, "next": 1.0, "front": 1.0}
    exp3 = get_preset("exp3").config  # the default three-position weights: uniform
    c = make_config(exp3, positions=("top", "next"))
    assert c.position_weights is None and c.weights() == {"top": 2.0, "next": 1.0}
    assert make_config(exp3, positions="top").weights() == {"top": 1.0}


def test_front_added_to_a_preset_is_sampled_and_offered():
    c = make_config(get_preset("exp1").config, positions="top,next,front")
    sampler = ActionSampler(positions=c.positions, weights=c.weights())
    rng = np.random.default_rng(0)
    drawn = [sampler.sample(rng, 4).position for _ in range(300)]
    assert 60 < drawn.count("front") < 140  # a third of 300, within about 5 sd
    state = SceneState(objects=make_objects(["cube"] * 4),
                       poses=tuple(Pose(position=(0.5 + 0.1 * i, 0.0, 0.425)) for i in range(4)))
    cands = make_candidates(np.random.default_rng(1), state, sampler, k=10, mode="unique")
    assert "front" in {a.position for a in cands}


def test_same_positions_keep_the_base_weights_and_given_weights_win():
    exp3 = make_config(get_preset("exp3").config, position_weights="top=2,next=1,front=1")
    assert make_config(exp3, positions="top,next,front").weights() == {"top": 2.0, "next": 1.0, "front": 1.0}
    c = make_config(get_preset("exp1").config, positions="top,front", position_weights="top=3,front=1")
    assert c.weights() == {"top": 3.0, "front": 1.0}


def test_presets_and_ad_hoc_flags_follow_one_weights_rule():
    for name in ("exp1", "exp3", "exp5"):
        preset = get_preset(name).config
        adhoc = make_config(None, objects=preset.objects_text(), positions=",".join(preset.positions))
        assert preset.position_weights is None and preset.weights() == adhoc.weights()
    assert get_preset("exp1").config.weights() == {"top": 2.0, "next": 1.0}  # the released sampler
    assert get_preset("exp3").config.weights() == {"top": 1.0, "next": 1.0, "front": 1.0}


def test_stored_configs_of_before_keep_their_reasks_and_object_order():
    stored = ExperimentConfig().model_dump(mode="json")
    for field in ("max_reasks", "object_order"):
        stored.pop(field)
    old = load_config(stored)
    assert (old.max_reasks, old.object_order) == (3, "fixed")
    new = make_config(None, steps=2)
    assert (new.max_reasks, new.object_order) == (20, "random")


@pytest.mark.parametrize("weights, match", [
    ("top=2,next=1", r"no weight for \['front'\]"),
    ("top=2,next=1,front=0", "'front' must be a finite number > 0"),
])
def test_given_weights_must_weight_every_position(weights, match):
    with pytest.raises(UserError, match=match) as info:
        make_config(get_preset("exp1").config, positions="top,next,front", position_weights=weights)
    assert "\n" not in str(info.value) and str(info.value).startswith("invalid experiment config")
    with pytest.raises(UserError, match=match):  # the same rule for a stored or written config
        load_config({"positions": ["top", "next", "front"], "position_weights": weights})


@pytest.mark.parametrize("options, where", [
    ({"api_key": "sk-123"}, "api_key"),
    ({"client_options": {"api_key": "sk-123"}}, "client_options.api_key"),
    ({"client_options": {"extra_headers": {"X": "1"}}}, "client_options.extra_headers"),
    ({"client_options": {"azure_ad_token": "t"}}, "client_options.azure_ad_token"),
    ({"steps": [{"aws_secret_access_key": "k"}]}, "steps[0].aws_secret_access_key"),
    ({"Api-Key": "x"}, "Api-Key"),
])
def test_credentials_in_policy_options_are_refused(options, where):
    with pytest.raises(UserError) as info:
        make_config(None, policy_options=options)
    msg = str(info.value)
    assert f"policy_options: {where!r} looks like a credential" in msg and "environment variable" in msg
    assert "sk-123" not in msg and "\n" not in msg
    with pytest.raises(UserError, match="credential"):
        load_config({"policy_options": options})


def test_ordinary_policy_options_pass():
    opts = {"max_tokens": 5, "max_reasks": 0, "client_options": {"api_base": "http://127.0.0.1:1/v1",
                                                                 "replies": ["a"], "tokenizer": "x"}}
    assert make_config(None, policy_options=opts).policy_options == opts


def test_workers_is_not_part_of_the_config():
    assert "workers" not in ExperimentConfig.model_fields
    with pytest.raises(UserError, match="workers is not part of an experiment config.*--workers"):
        make_config(None, workers=2)


def test_stored_configs_with_workers_still_load():
    stored = json.loads(ExperimentConfig(policy="random").model_dump_json())
    old = load_config({**stored, "workers": 4}, "stored config")
    assert old == ExperimentConfig(policy="random") and "workers" not in old.model_dump()
