"""A Gymnasium environment over the session runner's scenes, prompts and physics: llmscaffold/Tabletop-v0.

Importing this module registers the id (Gymnasium 1.x has no plugin entry points), and
`gymnasium.make("llmscaffold.core.runtime.gym_env:llmscaffold/Tabletop-v0", ...)` imports it itself.
An episode is a session: `reset(seed=s)` starts session 0 of a run with seed s (the scene
`llmscaffold run --seed s` starts from), and each later `reset()` the next session of that run
(`options={"session": i}` picks one). Step t draws its candidates from the session's step seed
and its physics from its action seed, and in arm and kinematic modes runs in a world rebuilt
from the state before it, as core.runtime.stepping does, so a rollout is, record for record, the run of
a scripted policy playing the same actions (`records()`). Spaces: core.runtime.gym_spaces.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from llmscaffold.core.base.records import Decision, Observation, StepRecord
from llmscaffold.core.base.types import Action, OutcomeStatus, SceneState, UserError
from llmscaffold.core.config import ExperimentConfig, make_config
from llmscaffold.core.runtime import gym_spaces as gs
from llmscaffold.core.runtime.stepping import action_seed, session_seed, step_seed

ENV_ID = "llmscaffold/Tabletop-v0"
"""The registered id."""
RENDER_SIZE = (640, 480)
"""Width and height of render()'s picture."""


class TabletopEnv(gym.Env):
    """The paper's tabletop as a Gymnasium env: objects, positions and fidelity as `llmscaffold run` takes them.

    Options (None: the value `llmscaffold run` uses, or the preset's): objects ('4 cubes + 1 sphere'),
    mode (arm, kinematic, symbolic), positions, render_mode (None or 'rgb_array'), preset (exp1..),
    max_steps (truncation; 10), reward (gym_spaces.REWARDS: height, novelty), terminate
    (gym_spaces.TERMINATIONS: never, tallest), actions (gym_spaces.ACTION_TYPES: triples,
    candidates), k and candidate_mode (the prompt's candidates), variant and notes (its system
    prompt), object_order, position_weights, displacement, prompt (True: every info holds
    'prompt', 'system_prompt' and 'candidates'; False leaves them out, for agents that read only
    the observation; the candidates action type still gets 'candidates').
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, objects: Any = None, mode: str | None = None, positions: Any = None,
                 render_mode: str | None = None, *, preset: str | None = None, max_steps: int | None = None,
                 reward: str = "height", terminate: str = "never", actions: str = "triples",
                 k: int | None = None, candidate_mode: str | None = None, variant: str | None = None,
                 notes: Sequence[str] | None = None, object_order: str | None = None,
                 position_weights: Any = None, displacement: float | None = None, prompt: bool = True) -> None:
        base = None
        if preset is not None:
            from llmscaffold.core.presets import get_preset

            base = get_preset(preset).config
        self.config: ExperimentConfig = make_config(
            base, name=preset or "gym", objects=objects, mode=mode, positions=positions, steps=max_steps,
            candidates=k, candidate_mode=candidate_mode, variant=variant,
            notes=tuple(notes) if notes is not None else None, object_order=object_order,
            position_weights=position_weights, displacement=displacement)
        """The run config this env's episodes follow (objects, positions, mode, steps, candidates, prompt)."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UserError(f"unknown render_mode {render_mode!r}; use rgb_array or None")
        self.render_mode = render_mode
        self.reward_rule = gs.check_choice("reward", reward, gs.REWARDS)
        """How a step is paid (gym_spaces.REWARDS)."""
        self.terminate_rule = gs.check_choice("termination", terminate, gs.TERMINATIONS)
        """When an episode ends before max_steps (gym_spaces.TERMINATIONS)."""
        self.action_type = gs.check_choice("action type", actions, gs.ACTION_TYPES)
        """triples or candidates (gym_spaces.ACTION_TYPES)."""
        if not isinstance(prompt, bool):
            raise UserError(f"prompt is True or False, got {prompt!r}")
        self.prompt = prompt
        """Whether every info holds the paper's prompt and its candidates (drawing them is most of a symbolic step)."""
        cfg = self.config
        n, self.positions = len(cfg.objects), tuple(cfg.positions)
        from llmscaffold.core.prompts import system_prompt
        from llmscaffold.core.runtime.policy_llm import LLMPolicy

        # the llm policy draws the candidates, never asks a model: the prompt is the one it would send
        self._offer = LLMPolicy(positions=self.positions, weights=cfg.weights(), k=cfg.candidates,
                                candidate_mode=cfg.candidate_mode, variant=cfg.variant, notes=list(cfg.notes))
        self.system_prompt = system_prompt(cfg.variant, cfg.notes)
        """The paper's system prompt for the variant (the same every step)."""
        k_max = cfg.candidates if cfg.candidate_mode != "all" else n * (n - 1) * len(self.positions)
        self.observation_space = gs.observation_space(n)
        self.action_space = gs.action_space(self.action_type, n, len(self.positions), k_max)
        self._nvec = (n, n, len(self.positions))
        self._actions = {(s, t, i): Action(source=s, target=t, position=p)
                         for s in range(n) for t in range(n) if s != t for i, p in enumerate(self.positions)}
        self._world: Any = None
        self._effect: Any = None
        self._tallest = 0
        self._run_seed: int | None = None
        self.session = -1
        """The session index of the current episode within its run."""
        self.state: SceneState | None = None
        """The scene now."""

    # -- episodes ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Start session 0 of run `seed` (None: the next session of the current run); options: {'session': i}."""
        super().reset(seed=seed)
        opts = dict(options or {})
        session = opts.pop("session", None)
        if opts:
            raise UserError(f"unknown reset option(s) {sorted(opts)}; the env takes 'session'")
        if session is not None and (isinstance(session, bool) or not isinstance(session, (int, np.integer))
                                    or session < 0):
            raise UserError(f"the session option is a non-negative integer, got {session!r}")
        if seed is not None:
            self._run_seed, self.session = int(seed), -1
        elif self._run_seed is None:  # never seeded: a run seed from Gymnasium's own generator
            self._run_seed, self.session = int(self.np_random.integers(2**63 - 1)), -1
        self.session = int(session) if session is not None else self.session + 1
        self._seed = session_seed(self._run_seed, self.session)
        from llmscaffold.physics.scene import initial_state
        from llmscaffold.symbolic import tallest_possible

        self.state = initial_state(self.config.world_config(), self._seed)
        self._tallest = tallest_possible(self.state.objects)
        self.step_index = 0
        self.history: list[Action] = []
        self._steps: list[tuple] = []
        triples, height = self._read(self.state)
        self._seen = {triples}
        self._height = height
        return gs.observe(self.state, triples, height), self._info()

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Play one action: (observation, reward, terminated, truncated, info)."""
        if self.state is None:
            raise UserError("call reset() before step()")
        state, t = self.state, self.step_index
        chosen, offered = self._decide(action)
        status, after, moved, fell, wall = self._execute(state, chosen, t)
        self._steps.append((t, state, chosen, offered, status, after, moved, fell, wall))
        if chosen is not None:
            self.history.append(chosen)
        triples, height = self._read(after)
        if self.reward_rule == "height":
            reward = float(height - self._height)
        else:
            reward = 0.0 if triples in self._seen else 1.0
        self._seen.add(triples)
        self.state, self._height, self.step_index = after, height, t + 1
        terminated = self.terminate_rule == "tallest" and height >= self._tallest
        truncated = not terminated and self.step_index >= self.config.steps
        info = self._info()
        info.update(status=status.value, moved=moved, fell=fell)
        return gs.observe(after, triples, height), reward, terminated, truncated, info

    def _decide(self, action: Any) -> tuple[Action | None, tuple[Action, ...]]:
        """The Action an env action names (None: no action, as source == target) and the candidates it chose among."""
        # plain integer checks: Space.contains costs more than a symbolic step
        try:
            a = tuple(int(x) for x in np.asarray(action).reshape(-1))
        except (TypeError, ValueError):
            a = ()
        if self.action_type == "candidates":
            if len(a) != 1 or not 0 <= a[0] < self.action_space.n:
                raise UserError(f"a candidates action is one number 0..{self.action_space.n - 1}, got {action!r}")
            chosen = self._candidates[a[0]] if a[0] < len(self._candidates) else None
            return chosen, tuple(self._candidates)
        if len(a) != 3 or not all(0 <= x < m for x, m in zip(a, self._nvec)):
            raise UserError(f"a triples action is (source, target, position index) within {list(self._nvec)}, "
                            f"got {action!r}")
        chosen = self._actions.get(a)  # source == target: None
        return chosen, ()

    def _execute(self, state: SceneState, action: Action | None, t: int) -> tuple:
        """(status, state_after, moved, fell, wall_s) of one action, as core.runtime.stepping executes it."""
        mode = self.config.mode
        if action is None:
            return OutcomeStatus.invalid, state, [], False, 0.0
        if mode == "symbolic":
            if self._effect is None:
                from llmscaffold.symbolic import EffectModel

                self._effect = EffectModel(displacement=self.config.displacement)
            try:
                pred = self._effect.predict(state, action)
            except UserError:  # a scene the symbolic reading rejects, as World.execute answers it
                return OutcomeStatus.invalid, state, [], False, 0.0
            return OutcomeStatus(pred.status), pred.state_after, list(pred.moved), bool(pred.fell), 0.0
        world = self._physics()
        world.load(state)  # rebuilt from the state before, as core.runtime.stepping does
        out = world.execute(action, mode=mode, seed=action_seed(self._seed, t))
        return out.status, out.state_after, list(out.moved), out.fell, out.wall_s

    def _physics(self) -> Any:
        if self._world is None:
            from llmscaffold.physics import World

            self._world = World(self.config.world_config())
        return self._world

    def _read(self, state: SceneState) -> tuple[tuple, int]:
        from llmscaffold.symbolic import SceneGraph

        graph = SceneGraph.from_state(state)
        return graph.relation_triples(), graph.tower_height()

    def _info(self) -> dict[str, Any]:
        """The step and session, and (with prompt) the prompt the paper's model would get now, with its candidates."""
        info: dict[str, Any] = {"step": self.step_index, "session": self.session}
        if not (self.prompt or self.action_type == "candidates"):
            return info
        obs = Observation(state=self.state, history=list(self.history), step=self.step_index,
                          seed=step_seed(self._seed, self.step_index))
        order, self._candidates = self._offer.offer(obs)
        info["candidates"] = gs.encode_actions(self._candidates, self.positions)
        if self.prompt:
            from llmscaffold.core.prompts import user_prompt
            from llmscaffold.symbolic import relations

            info["prompt"] = user_prompt(self.state, self.history, self._candidates, order, relations(self.state))
            info["system_prompt"] = self.system_prompt
        return info

    # -- records and pictures ----------------------------------------------------------
    def records(self, run_id: str = "gym") -> list[StepRecord]:
        """This episode's steps as the run store records them (timings aside, those of `llmscaffold run`)."""
        from llmscaffold.symbolic import relations, tower_height

        return [StepRecord(run_id=run_id, session_index=self.session, step=t, state_before=before,
                           relations_before=relations(before), height_before=tower_height(before),
                           decision=Decision(action=chosen, candidates=list(offered)), status=status, state_after=after, relations_after=relations(after),
                           height_after=tower_height(after), fell=fell, moved=moved, mode=self.config.mode,
                           exec_s=wall)
                for t, before, chosen, offered, status, after, moved, fell, wall in self._steps]

    def render(self) -> np.ndarray | None:
        """The scene now as an (h, w, 3) uint8 picture (render_mode rgb_array), the arm at home; else None."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self.state is None:
            raise UserError("call reset() before render()")
        world = self._physics()
        world.load(self.state)  # a rebuild: the picture depends on the state alone
        world.show_arm()
        return world.rgb(*RENDER_SIZE)

    def close(self) -> None:
        """Release the physics client (if one was started)."""
        if self._world is not None:
            self._world.close()
            self._world = None


def register() -> None:
    """Register ENV_ID with Gymnasium (again is harmless)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="llmscaffold.core.runtime.gym_env:TabletopEnv")


register()
