"""llmscaffold/Tabletop-v0: Gymnasium's checker, vector envs, and rollouts equal to `llmscaffold run`."""

import json
import subprocess
import sys
import warnings

import gymnasium as gym  # the dev extra brings it (extra gym): missing, the tests fail rather than skip
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from llmscaffold.core.base.types import UserError
from llmscaffold.core.cli.main import main
from llmscaffold.core.runtime.gym_env import ENV_ID, RENDER_SIZE, TabletopEnv
from llmscaffold.core.store import RunStore

SPHERE = dict(objects="4 cubes + 1 sphere", positions="top,next,front")
# Fields that time the step, not what it did
TIMING = {"policy_s", "exec_s", "run_id"}
# red, green, blue, purple, black by index: a tower of five, then a cube beside it
TOWER = [(1, 0, 0), (2, 1, 0), (3, 2, 0), (4, 3, 0), (0, 4, 1)]


@pytest.mark.parametrize("mode,actions", [("symbolic", "triples"), ("kinematic", "triples"), ("arm", "triples"),
                                          ("symbolic", "candidates")])
def test_check_env_passes_in_every_mode(mode, actions):
    env = gym.make(ENV_ID, mode=mode, actions=actions, render_mode="rgb_array", **SPHERE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any complaint of the checker fails the test
        check_env(env.unwrapped)
    env.reset(seed=1)
    picture = env.render()
    assert picture.shape == (RENDER_SIZE[1], RENDER_SIZE[0], 3) and picture.dtype == np.uint8
    assert picture.std() > 5  # a scene, not a blank frame
    env.close()


def _rows(records):
    return [r.model_dump(mode="json", exclude=TIMING) for r in records]


def _dump(rec):
    out = rec.model_dump(mode="json", exclude=TIMING)
    out["decision"] = {k: v for k, v in out["decision"].items() if k != "policy_s"}
    return out


def _run(db, mode, steps, sessions, seed, policy_args, **extra):
    argv = ["run", "--objects", SPHERE["objects"], "--positions", SPHERE["positions"], "--mode", mode,
            "--steps", str(steps), "--sessions", str(sessions), "--seed", str(seed), "--db", db,
            "--no-progress", "--json", *policy_args]
    assert main(argv) == 0
    with RunStore(db) as store:
        (run,) = store.runs()
        return list(store.steps(run.run_id))


@pytest.mark.parametrize("mode", ["symbolic", "kinematic", "arm"])
def test_a_rollout_is_the_run_of_a_scripted_policy_record_for_record(mode, capsys):
    steps = len(TOWER)
    scripted = ["--policy", "scripted", "--policy-option",
                "actions=" + json.dumps([[s, t, ["top", "next", "front"][p]] for s, t, p in TOWER])]
    sessions = 2 if mode != "arm" else 1
    recorded = _run("r.db", mode, steps, sessions, 7, scripted)
    capsys.readouterr()
    env = TabletopEnv(mode=mode, max_steps=steps, **SPHERE)
    mine = []
    for session in range(sessions):
        obs, info = env.reset(seed=7) if session == 0 else env.reset()  # later resets: the run's next session
        assert info["session"] == session
        for action in TOWER:
            obs, reward, terminated, truncated, info = env.step(np.array(action))
        assert truncated and not terminated
        mine += env.records()
    env.close()
    assert [_dump(r) for r in mine] == [_dump(r) for r in recorded]
    assert len(mine) == sessions * steps


def test_candidate_actions_and_prompts_are_the_llm_policys(capsys):
    # the scripted model always answers 1: the llm policy plays its first candidate, shown in its prompt
    llm = ["--policy", "llm", "--model", "scripted", "--policy-option",
           'client_options={"replies": ["Selected action is : 1"], "cycle": true}']
    recorded = _run("l.db", "symbolic", 10, 2, 3, llm)
    capsys.readouterr()
    env = TabletopEnv(mode="symbolic", actions="candidates", **SPHERE)
    assert env.action_space == gym.spaces.Discrete(10)
    prompts, systems, actions = [], [], []
    for session in range(2):
        obs, info = env.reset(seed=3) if session == 0 else env.reset()
        done = False
        while not done:
            prompts.append(info["prompt"])
            systems.append(info["system_prompt"])
            first = info["candidates"][0]
            obs, reward, terminated, truncated, info = env.step(0)
            actions.append(first.tolist())
            done = terminated or truncated
        for r in env.records():
            assert r.decision.candidates and r.decision.action == r.decision.candidates[0]
    assert prompts == [r.decision.messages[1]["content"] for r in recorded]
    assert systems == [r.decision.messages[0]["content"] for r in recorded]
    pos = ["top", "next", "front"]
    assert actions == [[r.decision.action.source, r.decision.action.target, pos.index(r.decision.action.position)]
                       for r in recorded]


def _rollout(vec, steps, seed):
    vec.action_space.seed(seed)
    obs, info = vec.reset(seed=seed)
    out = [(obs, None, None, None, list(info["prompt"]))]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = vec.step(vec.action_space.sample())
        out.append((obs, reward, terminated, truncated, list(info["prompt"])))
    return out


def _same(a, b):
    for (oa, ra, ta, ua, pa), (ob, rb, tb, ub, pb) in zip(a, b, strict=True):
        assert all(np.array_equal(oa[k], ob[k]) for k in oa)
        assert pa == pb
        if ra is not None:
            assert np.array_equal(ra, rb) and np.array_equal(ta, tb) and np.array_equal(ua, ub)


@pytest.mark.parametrize("mode,n,steps", [("symbolic", 3, 25), ("kinematic", 2, 12)])
def test_sync_and_async_vector_envs_give_identical_rollouts(mode, n, steps):
    make = [lambda: TabletopEnv(mode=mode, reward="novelty", **SPHERE) for _ in range(n)]
    sync = gym.vector.SyncVectorEnv(make)
    async_ = gym.vector.AsyncVectorEnv(make)
    try:
        a, b = _rollout(sync, steps, 11), _rollout(async_, steps, 11)
        _same(a, b)
        assert any(u.any() for _, _, _, u, _ in a[1:])  # the rollouts cross an episode's end (10 steps)
        # each sub-env got its own seed: their scenes differ
        assert not np.array_equal(a[0][0]["poses"][0], a[0][0]["poses"][1])
    finally:
        sync.close()
        async_.close()


def test_rewards_termination_and_truncation():
    fixed = dict(SPHERE, object_order="fixed")  # the black sphere is object 4
    env = TabletopEnv(mode="symbolic", terminate="tallest", max_steps=6, **fixed)
    obs, info = env.reset(seed=5)
    total, heights = 0.0, [int(obs["height"])]
    for i, action in enumerate(TOWER[:4]):
        obs, reward, terminated, truncated, info = env.step(np.array(action))
        total += reward
        heights.append(int(obs["height"]))
        assert info["status"] == "ok" and terminated == (i == 3) and not truncated
    # the height reward adds up to the gain; the sphere crowns the tower: the tallest possible
    assert heights == [1, 2, 3, 4, 5] and total == 4.0
    assert obs["relations"][0].sum() == 4 and obs["relations"][0, 4, 3] == 1  # black sphere on purple cube
    novelty = TabletopEnv(mode="symbolic", reward="novelty", max_steps=3, **fixed)
    novelty.reset(seed=5)
    out = [novelty.step(np.array(a)) for a in [(1, 0, 0), (1, 0, 1), (1, 0, 0)]]
    # green on red, green beside red, green on red again: the last graph was seen before
    assert [o[1] for o in out] == [1.0, 1.0, 0.0]
    assert [o[3] for o in out] == [False, False, True]  # truncated at max_steps


def test_without_prompts_the_same_rollout():
    full, bare = (TabletopEnv(mode="symbolic", prompt=p, **SPHERE) for p in (True, False))
    a, info_a = full.reset(seed=4)
    b, info_b = bare.reset(seed=4)
    assert "prompt" in info_a and "prompt" not in info_b and "candidates" not in info_b
    for action in TOWER:
        a, *rest_a = full.step(np.array(action))
        b, *rest_b = bare.step(np.array(action))
        assert all(np.array_equal(a[k], b[k]) for k in a) and rest_a[:3] == rest_b[:3]
    assert [_dump(r) for r in full.records()] == [_dump(r) for r in bare.records()]


def test_no_action_and_bad_input():
    env = TabletopEnv(mode="symbolic", **SPHERE)
    obs, _ = env.reset(seed=2)
    after, reward, *_, info = env.step(np.array((3, 3, 0)))  # source == target names no action
    assert info["status"] == "invalid" and reward == 0.0 and np.array_equal(after["poses"], obs["poses"])
    assert env.records()[0].decision.action is None
    with pytest.raises(UserError, match="triples action"):
        env.step(np.array((5, 0, 0)))
    for kwargs, what in [(dict(reward="fun"), "unknown reward 'fun'"), (dict(mode="fast"), "invalid experiment config"),
                         (dict(render_mode="human"), "unknown render_mode"), (dict(objects="0 cubes"), "at least two objects")]:
        with pytest.raises(UserError, match=what):
            TabletopEnv(**kwargs)
    with pytest.raises(UserError, match="unknown reset option"):
        env.reset(seed=1, options={"sesion": 1})
    # a session picked by number is that session of the run: the one a second reset() reaches
    picked, _ = env.reset(seed=9, options={"session": 1})
    env.reset(seed=9)
    second, info = env.reset()
    assert info["session"] == 1 and np.array_equal(picked["poses"], second["poses"])


def test_make_by_module_id_and_light_import():
    code = ("import sys, llmscaffold.core, llmscaffold.core.config; assert 'gymnasium' not in sys.modules;"
            "import gymnasium as gym;"
            "env = gym.make('llmscaffold.core.runtime.gym_env:llmscaffold/Tabletop-v0', objects='4 cubes', mode='symbolic');"
            "obs, info = env.reset(seed=0); print(obs['poses'].shape, env.action_space)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["(4,", "7)", "MultiDiscrete([4", "4", "2])"]
