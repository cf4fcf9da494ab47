"""Stepping a session: seed -> initial scene -> N policy steps -> StepRecords in the run store.

The ground the executors stand on (core.runtime.experiment runs a config's sessions through
them and resumes an interrupted run from its last committed steps). Seeds derive from (run seed, session index)
and (session seed, step), and in physics modes every step runs in a world rebuilt from its
recorded state_before, so the records do not depend on the worker count or on resuming.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any, Callable, Iterator, Protocol

import numpy as np

from llmscaffold.core.base.records import Decision, Observation, Seen, StepRecord, seen_of
from llmscaffold.core.base.types import Action, Outcome, OutcomeStatus, SceneState, UserError
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.store import RunStore
from llmscaffold.core.store.errors import StoreError

PolicyFactory = Callable[[ExperimentConfig, RunStore], Any]
"""Builds a policy (an object with choose(Observation) -> Decision) for a config."""


class World(Protocol):
    """What the runner needs of a world (llmscaffold.physics.World provides it)."""

    def reset(self, seed: int) -> SceneState: ...
    def execute(self, action: Action, mode: str = ..., seed: int | None = None) -> Outcome: ...
    def load(self, state: SceneState) -> SceneState: ...
    def close(self) -> None: ...


WorldFactory = Callable[[ExperimentConfig, "SceneState | None"], World]
"""Builds a world for a config: fresh (state None) or rebuilt from a recorded state."""


class SessionFailed(Exception):
    """A session stopped on an error; the message names the session, the step and the cause."""

    def __init__(self, message: str, user_error: bool) -> None:
        super().__init__(message)
        self.user_error = user_error

    def __reduce__(self) -> tuple:  # picklable across the process pool
        return (SessionFailed, (str(self), self.user_error))


def session_seed(run_seed: int, session_index: int) -> int:
    """The seed of session i of a run (independent streams via SeedSequence)."""
    return int(np.random.SeedSequence([run_seed, session_index]).generate_state(1)[0])


def step_seed(session_seed_: int, step: int) -> int:
    """The seed of one step of a session (candidates, random choices)."""
    return int(np.random.SeedSequence([session_seed_, step]).generate_state(1)[0])


def action_seed(session_seed_: int, step: int) -> int:
    """The seed of one step's physics randomness (release jitter): apart from the policy's stream."""
    return int(np.random.SeedSequence([session_seed_, step, 1]).generate_state(1)[0])


def default_world(config: ExperimentConfig, state: SceneState | None = None) -> World:
    """A physics World for the config, or one rebuilt from a recorded state."""
    from llmscaffold.physics import World as PhysicsWorld

    if state is None:
        return PhysicsWorld(config.world_config())
    return PhysicsWorld.from_state(state, config.world_config())


class WorldCache:
    """A WorldFactory that reuses one world for every fresh session (a PyBullet client costs ~30 ms)."""

    def __init__(self, factory: WorldFactory = default_world) -> None:
        self.factory = factory
        self._world: World | None = None

    def __call__(self, config: ExperimentConfig, state: SceneState | None = None) -> World:
        if state is not None:  # a rebuilt world is the session's own; run_session closes it
            return self.factory(config, state)
        if self._world is None:
            self._world = self.factory(config, None)
        return _Kept(self._world)

    def close(self) -> None:
        """Close the kept world."""
        if self._world is not None:
            self._world.close()
            self._world = None


class _Kept:
    """A world whose close() is deferred to its WorldCache; reset() starts every session afresh."""

    def __init__(self, world: World) -> None:
        self._world = world

    def reset(self, seed: int) -> SceneState:
        return self._world.reset(seed)

    def execute(self, action: Action, mode: str = "kinematic", seed: int | None = None) -> Outcome:
        # Symbolic steps pass no seed: a user's world for that mode need not take one.
        if seed is None:
            return self._world.execute(action, mode=mode)
        return self._world.execute(action, mode=mode, seed=seed)

    def load(self, state: SceneState) -> SceneState:
        return self._world.load(state)

    def close(self) -> None:
        pass


MODEL_POLICIES = ("llm", "saycan")
"""The built-in policies that ask a model (they take the llm policy's options and the response cache)."""


def policy_options(config: ExperimentConfig) -> dict[str, Any]:
    """The keyword options make_policy gets for the config's policy (built-ins take different ones)."""
    from llmscaffold.core.runtime.policies import CURIOUS_POLICIES, reference_policies

    opts: dict[str, Any]
    if config.policy in MODEL_POLICIES:
        opts = dict(
            model=config.model, variant=config.variant, notes=list(config.notes),
            positions=tuple(config.positions), weights=config.weights(), k=config.candidates,
            candidate_mode=config.candidate_mode, temperature=config.temperature,
            max_tokens=config.max_tokens, max_reasks=config.max_reasks,
        )
    elif config.policy == "random":
        opts = dict(positions=tuple(config.positions), weights=config.weights())
    elif config.policy == "oracle":
        opts = dict(positions=tuple(config.positions))
    elif config.policy in (*reference_policies(), *CURIOUS_POLICIES):  # the candidates the llm would be shown
        opts = dict(positions=tuple(config.positions), weights=config.weights(), k=config.candidates,
                    candidate_mode=config.candidate_mode)
    else:  # scripted or a user's own policy: only what the config says explicitly
        opts = {}
    opts.update(config.policy_options)
    return opts


def default_policy(config: ExperimentConfig, store: RunStore | None = None) -> Any:
    """The config's policy via core.runtime.policies.make_policy (the llm policy gets the store's response cache)."""
    from llmscaffold.core.runtime.policies import make_policy

    opts = policy_options(config)
    if config.policy in MODEL_POLICIES and store is not None and "cache" not in opts:
        opts["cache"] = store.response_cache()
    policy = make_policy(config.policy, **opts)
    if config.policy in MODEL_POLICIES:
        # build the client now: an unknown model or a missing API key fails before anything is recorded
        getattr(policy, "client", None)
    return policy


def run_session(
    config: ExperimentConfig,
    store: RunStore,
    run_id: str,
    session_index: int,
    policy: Any,
    world_factory: WorldFactory = default_world,
    on_step: Callable[[], None] | None = None,
) -> int:
    """Run (or continue) one session, committing each step; return the number of steps run now."""
    store.start_session(run_id, session_index, session_seed(config.seed, session_index))
    done = list(store.steps(run_id, session_index))
    ran = 0
    prior = earlier_sessions(store, run_id, session_index) if learns_from_run(policy) else None
    steps = session_steps(config, run_id, session_index, done, policy, world_factory, prior)
    try:
        with contextlib.closing(steps):
            for record in steps:
                store.add_step(record)
                ran += 1
                if on_step is not None:
                    on_step()
    except StoreError:  # the store cannot be written (full, damaged, taken over): write nothing more
        raise
    except UserError as exc:  # a backend down, a missing key: fixable, then --resume
        store.finish_session(run_id, session_index, "failed", str(exc))
        raise session_failed(session_index, len(done) + ran, exc) from exc
    except Exception as exc:
        store.finish_session(run_id, session_index, "failed", f"{type(exc).__name__}: {exc}")
        raise
    store.finish_session(run_id, session_index, "done")
    return ran


def learns_from_run(policy: Any) -> bool:
    """True for a policy that learns from every step of its run (its sessions then run in order)."""
    return bool(getattr(policy, "learns_from_run", False))


def earlier_sessions(store: RunStore, run_id: str, session_index: int) -> list[Seen]:
    """What the run's sessions before session_index showed the robot, in session and step order."""
    out = []
    for j in range(session_index):
        out.extend(s for s in map(seen_of, store.steps(run_id, j)) if s is not None)
    return out


def session_failed(session_index: int, step: int, exc: BaseException) -> SessionFailed:
    """The SessionFailed naming where a session stopped on a UserError."""
    return SessionFailed(f"session {session_index} failed at step {step}: {exc}", user_error=True)


def session_steps(
    config: ExperimentConfig,
    run_id: str,
    session_index: int,
    done: list[StepRecord],
    policy: Any,
    world_factory: WorldFactory = default_world,
    prior: list[Seen] | None = None,
) -> Iterator[StepRecord]:
    """The StepRecords of one session after its committed steps `done`, one per step as it ends.

    Writes nothing: the caller commits each record (run_session here, a remote executor's driver).
    prior: the earlier sessions' transitions, for a policy that learns from its run (None: it does not).
    """
    from llmscaffold.symbolic import relations, tower_height

    seed = session_seed(config.seed, session_index)
    if done:  # continue after the last committed step, from its recorded outcome
        state = done[-1].state_after
        history = [r.decision.action for r in done if r.decision.action is not None]
        world = world_factory(config, state)
    else:
        history = []
        world = world_factory(config, None)
        state = world.reset(seed)
    seen = None if prior is None else [*prior, *(s for s in map(seen_of, done) if s is not None)]
    try:
        rel_before, h_before = relations(state), tower_height(state)
        for step in range(len(done), config.steps):
            obs = Observation(state=state, history=list(history), step=step, seed=step_seed(seed, step),
                              seen=list(seen or ()))
            t0 = time.perf_counter()
            decision: Decision = policy.choose(obs)
            if not decision.policy_s:
                decision = decision.model_copy(update={"policy_s": time.perf_counter() - t0})
            outcome = _execute(world, state, decision.action, config.mode, action_seed(seed, step))
            rel_after, h_after = relations(outcome.state_after), tower_height(outcome.state_after)
            yield StepRecord(
                run_id=run_id, session_index=session_index, step=step, state_before=state,
                relations_before=rel_before, height_before=h_before, decision=decision,
                status=outcome.status, state_after=outcome.state_after, relations_after=rel_after,
                height_after=h_after, fell=outcome.fell, moved=list(outcome.moved), mode=config.mode,
                exec_s=outcome.wall_s,
            )
            if decision.action is not None:
                history.append(decision.action)
                if seen is not None:
                    seen.append(Seen(state_before=state, relations_before=rel_before, action=decision.action,
                                     status=outcome.status, fell=outcome.fell, state_after=outcome.state_after,
                                     relations_after=rel_after, height_before=h_before, height_after=h_after))
            state, rel_before, h_before = outcome.state_after, rel_after, h_after
    finally:
        world.close()


def _execute(world: World, state: SceneState, action: Action | None, mode: str, seed: int) -> Outcome:
    if action is None:  # the policy could not choose (every answer unparsable): nothing moves
        return Outcome(status=OutcomeStatus.invalid, state_after=state, mode=mode,  # type: ignore[arg-type]
                       detail="no action chosen")
    if mode == "symbolic":  # no randomness and no physics state to carry: any world will do
        return world.execute(action, mode=mode)
    # Rebuild from the recorded state_before: residual velocities, contacts and the arm's pose
    # would otherwise carry over, and a resumed session (rebuilt from its last record) would
    # drift from an uninterrupted one. Each step then depends on (state_before, action, seed)
    # only: World.load(state_before).execute(action, mode, action_seed(session seed, step)) replays it.
    world.load(state)
    return world.execute(action, mode=mode, seed=seed)
