"""Prediction: what the effect model expects one action to do, its state and analysis built on first use."""

from __future__ import annotations

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, Outcome, OutcomeStatus, Relation, SceneState

from . import _fast
from .cache import remember, remember_moved
from .layout import Layout
from .scene import Analysis, analyse_moved


class Prediction:
    """What the effect model expects one action to do (read-only; the predicted state, heights
    and relations are built on first access)."""

    __slots__ = ("_state", "moved", "fell", "status", "grasped", "_before", "_after", "_lay", "_poses", "_d")

    def __init__(self, state_after: SceneState | None, moved: tuple[int, ...], fell: bool, status: OutcomeStatus,
                 grasped: int, before: Analysis, after, lay: Layout | None = None, poses=None,
                 displacement: float = DEFAULT_DISPLACEMENT) -> None:
        # state_after None: only `grasped` moved, to its place in `lay` (whose poses are None if it
        # moved: they are the old `poses` with its own replaced), and `after` is None (analysed on
        # first use, from `before`) or that analysis; state_after() builds the state then.
        self._state = state_after
        self.moved = moved
        """Objects that changed place (by more than 1 cm), ascending."""
        self.fell = fell
        """True if a placed (or toppled) object did not stay where it was released."""
        self.status = status
        """ok, or off_table when the release point is beyond the table top."""
        self.grasped = grasped
        """The object actually picked up (the top of the source's stack)."""
        self._before = before
        self._after = after
        self._lay = lay
        self._poses = poses
        self._d = displacement

    @property
    def state_after(self) -> SceneState:
        """The predicted settled scene."""
        state = self._state
        if state is None:
            state = self._build_state()
        return state

    def _build_state(self) -> SceneState:
        # the state of the common case (only `grasped` moved), and its cache entry, as predict
        # built them before they were made lazy: the same poses, the same analysis
        lay = self._lay
        poses = lay.poses
        if poses is None:
            g = self.grasped
            poses = list(self._poses)
            poses[g] = _fast.pose((lay.x[g], lay.y[g], lay.z[g]))
            poses = lay.poses = tuple(poses)
            self._poses = None
        state = self._state = _fast.state(lay.objects, poses)
        after = self._after
        if after is None:
            self._after = remember_moved(state, lay, self._before, self.grasped, self._d)
        else:  # analysed already
            remember(state, lay, after, self._d)
        return state

    def _analyse(self) -> Analysis:
        after = self._after
        if after is None:  # only `grasped` moved, with nothing on it: no cache entry yet
            after = analyse_moved(self._lay, self._before, self.grasped, self._d, True)
        else:  # a Pending or a cache entry
            after = after.get()
        self._after = after
        return after

    @property
    def analysis(self) -> Analysis:
        """Supports, levels and relations of the predicted state."""
        after = self._after
        if after.__class__ is not Analysis:
            after = self._analyse()
        return after

    @property
    def tower_height(self) -> int:
        """Height of the tallest tower standing afterwards."""
        after = self._after  # self.analysis, inlined: read for every candidate action
        if after.__class__ is not Analysis:
            after = self._analyse()
        return after.height

    @property
    def heights(self) -> int:
        """The tower height afterwards (the contract's name for `tower_height`)."""
        return self.analysis.height

    @property
    def levels(self) -> tuple[int, ...]:
        """Level of each object afterwards (1 = on the table)."""
        return tuple(self.analysis.level)

    @property
    def noop(self) -> bool:
        """True if the relations afterwards equal the relations before."""
        after = self._after  # self.analysis, inlined: read for every candidate action
        if after.__class__ is not Analysis:
            after = self._analyse()
        return after.rels == self._before.rels

    @property
    def rels(self) -> tuple[tuple[int, int, int], ...]:
        """Relations afterwards as (kind code 0 on / 1 next / 2 front, subject, object), sorted."""
        return self.analysis.rels

    def relations(self) -> list[Relation]:
        """Relations of the predicted state, sorted as SceneGraph.relations()."""
        return [_fast.relation(*r) for r in self.analysis.rels]

    def to_outcome(self, wall_s: float = 0.0) -> Outcome:
        """The prediction as an Outcome of World.execute(mode='symbolic')."""
        detail = {OutcomeStatus.off_table: "release point is off the table",
                  OutcomeStatus.too_wide: "too wide for the gripper"}.get(self.status, "")
        return Outcome(
            status=self.status, state_after=self.state_after, moved=self.moved, fell=self.fell,
            sim_steps=0, wall_s=wall_s, mode="symbolic", detail=detail,
        )

    def __repr__(self) -> str:
        return (f"Prediction(status={self.status.value}, grasped={self.grasped}, moved={self.moved}, "
                f"fell={self.fell}, tower_height={self.tower_height}, noop={self.noop})")
