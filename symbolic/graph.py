"""SceneGraph: objects and their on/next/front relations, stacks and tower heights."""

from __future__ import annotations

from typing import TYPE_CHECKING

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, TABLE_TOP_Z, Relation, SceneState, UserError

from . import _fast
from .layout import off_table as _off_table
from .cache import read
from .scene import ON_DZ_TOL, Analysis, Layout

if TYPE_CHECKING:  # networkx is imported only when .graph is asked for
    import networkx as nx


class SceneGraph:
    """The relations of one scene; the networkx DiGraph is built on first use of `.graph`."""

    __slots__ = ("state", "_lay", "_ana", "_graph", "_relations")

    def __init__(self, state: SceneState, lay: Layout, ana: Analysis) -> None:
        self.state = state
        self._lay = lay
        self._ana = ana
        self._graph = None
        self._relations: list[Relation] | None = None

    @classmethod
    def from_state(cls, state: SceneState, displacement: float = DEFAULT_DISPLACEMENT) -> "SceneGraph":
        """Validate a state and read its relations; raises UserError for impossible scenes."""
        if not isinstance(state, SceneState):
            raise UserError(f"expected a SceneState, got {type(state).__name__}")
        lay, ana = read(state, displacement)
        return cls(state, lay, ana)

    @property
    def n(self) -> int:
        """Number of objects."""
        return self._lay.n

    @property
    def graph(self) -> "nx.DiGraph":
        """Nodes: object indices (shape, color, pose); edges subject -> object with `kind`."""
        if self._graph is None:
            import networkx as nx

            g = nx.DiGraph()
            for i, (obj, pose) in enumerate(zip(self.state.objects, self.state.poses)):
                g.add_node(i, shape=obj.shape, color=obj.color, pose=pose, level=self._ana.level[i])
            for code, s, o in self._ana.rels:
                g.add_edge(s, o, kind=_fast.KINDS[code])
            self._graph = g
        return self._graph

    def relations(self) -> list[Relation]:
        """All relations, sorted by kind (on, next, front), then subject, then object."""
        if self._relations is None:
            self._relations = [_fast.relation(*r) for r in self._ana.rels]
        return list(self._relations)

    def relation_triples(self) -> tuple[tuple[str, int, int], ...]:
        """Relations as (kind, subject, object) tuples, cheap to compare and hash."""
        kinds = _fast.KINDS
        return tuple((kinds[c], s, o) for c, s, o in self._ana.rels)

    def stacks(self) -> list[list[int]]:
        """Every object in exactly one stack, each listed bottom to top."""
        return self._ana.stacks()

    def tower_height(self) -> int:
        """Height of the tallest tower: 1 for lone objects, the longest on-chain otherwise."""
        return self._ana.height

    def metric_height(self) -> float:
        """Height in metres of the highest point above the table top (0 if all are on the floor);
        tower_height counts objects, this measures them (a tall box is 10 cm, a plank 5 cm flat)."""
        lay = self._lay
        gen = lay.gen
        tops = [z + (gen.ext[i][5] if gen is not None else lay.h[i]) for i, z in enumerate(lay.z) if z >= TABLE_TOP_Z]
        return max(0.0, max(tops, default=TABLE_TOP_Z) - TABLE_TOP_Z)

    def heights(self) -> dict[int, int]:
        """Level of each object: 1 on the table, 2 on one object, and so on."""
        return dict(enumerate(self._ana.level))

    def support_of(self, i: int) -> int | None:
        """The object i rests on, or None if it stands on the table."""
        self._check(i)
        s = self._ana.support[i]
        return None if s < 0 else s

    def top_of(self, i: int) -> int:
        """The top of the stack above i: what a grasp aimed at i picks up."""
        self._check(i)
        return self._ana.top_of(i)

    def base_of(self, i: int) -> int:
        """The object on the table at the bottom of i's stack."""
        self._check(i)
        return self._ana.base_of(i)

    def _check(self, i: int) -> None:
        if not (isinstance(i, int) and 0 <= i < self._lay.n):
            raise UserError(f"object index {i!r} is out of range for {self._lay.n} objects")

    def __repr__(self) -> str:
        return f"SceneGraph(n={self.n}, stacks={self.stacks()}, relations={self.relation_triples()})"


def relations(state: SceneState) -> list[Relation]:
    """The sorted relations of a state."""
    return SceneGraph.from_state(state).relations()


def tower_height(state: SceneState) -> int:
    """The height of the tallest tower standing in a state."""
    return SceneGraph.from_state(state).tower_height()


def off_table(state: SceneState) -> list[int]:
    """Objects pushed off the table (on the floor beside it): part of the scene, out of reach."""
    read(state)  # validated like any scene
    return [i for i, p in enumerate(state.poses) if _off_table(*p.position)]


def validate_state(state: SceneState) -> None:
    """Raise UserError if the state is physically impossible (NaN, inside the table or under the
    floor, interpenetration); objects on the floor beside the table are allowed."""
    SceneGraph.from_state(state)


CONTACT_TOL = 0.005  # m: slack of a side contact (a cube bridging two cubes touches their edges)


def unsupported(state: SceneState) -> list[tuple[int, str, str]]:
    """Objects that cannot stay where the state puts them: (index, 'floating' | 'falls', why).

    Floating: above the table with nothing under it (not on the table, not touching an object
    below, as a bridge does). Falls: resting on a sphere only (nothing rests on a sphere). Objects
    below the table top (on the floor) are not judged here.
    """
    lay, ana = read(state)
    if lay.gen is not None:
        return _unsupported_general(state, lay, ana)
    x, y, z, h, sph = lay.x, lay.y, lay.z, lay.h, lay.sph
    names = state.names()
    out = []
    for i in range(lay.n):
        if z[i] < TABLE_TOP_Z or z[i] - TABLE_TOP_Z < h[i] + ON_DZ_TOL * 2 * h[i]:
            continue  # on the floor (someone else's question) or on the table, tilted at most
        below = []
        for j in range(lay.n):
            e = h[i] + h[j]
            if (j != i and (1.0 - ON_DZ_TOL) * e < z[i] - z[j] < (1.0 + ON_DZ_TOL) * e
                    and abs(x[i] - x[j]) <= e + CONTACT_TOL and abs(y[i] - y[j]) <= e + CONTACT_TOL):
                below.append(j)
        if not below:
            out.append((i, "floating", f"the {names[i]} is floating: nothing is under it "
                                       f"(its bottom is {z[i] - h[i] - TABLE_TOP_Z:.3f} m above the table); it falls"))
        elif all(sph[j] for j in below):
            out.append((i, "falls", f"the {names[i]} rests on the {names[below[0]]}: nothing rests on a sphere; "
                                    "it falls"))
    return out


def _unsupported_general(state: SceneState, lay: Layout, ana: Analysis) -> list[tuple[int, str, str]]:
    """unsupported() for scenes with shapes beyond cubes and spheres: supports are the analysis'
    'on' relations; nothing rests on a sphere, a cone or a lying cylinder."""
    gen, z = lay.gen, lay.z
    names = state.names()
    out = []
    for i in range(lay.n):
        bottom = z[i] - gen.ext[i][4]
        if z[i] < TABLE_TOP_Z or bottom - TABLE_TOP_Z < ON_DZ_TOL * (gen.ext[i][4] + gen.ext[i][5]):
            continue  # on the floor, or on the table
        below = [o for c, s, o in ana.rels if c == 0 and s == i]
        if not below:
            out.append((i, "floating", f"the {names[i]} is floating: nothing is under it "
                                       f"(its bottom is {bottom - TABLE_TOP_Z:.3f} m above the table); it falls"))
        elif not any(gen.flat_top[j] for j in below):
            out.append((i, "falls", f"the {names[i]} rests on the {names[below[0]]}: nothing rests on a "
                                    f"{lay.objects[below[0]].name.split(' ', 1)[1]} like that; it falls"))
    return out
