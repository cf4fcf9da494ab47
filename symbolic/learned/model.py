"""Effect predictors scored on one footing: the learner (scikit-learn gradient boosting), a
majority-class baseline, and the hand-written symbolic effect model (the ceiling)."""

from __future__ import annotations

from collections import Counter
from typing import Sequence

import numpy as np

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, UserError

from .features import KINDS, Effect, Transition, encode, levels, on_maps, pair_labels, true_effect

TARGETS = ("status", "fell", "height_after", "level_change")
DIRECT = ("status", "fell")  # learned as such; the others follow from the predicted relations
METRICS = ("all", *TARGETS, "relations", "relations_f1")
METRIC_LABELS = {
    "all": "whole effect right (every target)",
    "status": "status accuracy", "fell": "fell accuracy", "height_after": "tower height accuracy",
    "level_change": "grasped object's level change accuracy", "relations": "next relations exactly right",
    "relations_f1": "next relations F1 (micro)",
}


def _sklearn():
    try:
        from sklearn.ensemble import HistGradientBoostingClassifier
    except ImportError:
        raise UserError("learning needs scikit-learn: pip install 'llmscaffold[learn]'") from None
    return HistGradientBoostingClassifier


def one_thread():
    """A context limiting OpenMP and BLAS to one thread."""
    # on data this small more threads only wait for each other (40x slower on a loaded 2-core
    # machine), and one thread gives the same trees every time
    _sklearn()  # threadpoolctl limits only the libraries already loaded
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


class _Constant:
    """A classifier that always answers one value (a target with a single class in training)."""

    def __init__(self, value) -> None:
        self.value = value

    def predict(self, x: np.ndarray) -> np.ndarray:
        return np.array([self.value] * len(x), dtype=object)

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        return np.ones((len(x), 1))


L2 = 1.0
"""The trees' L2 penalty on leaf values. At 0 (scikit-learn's default) a class seen a handful of times
(an incidental 'front' relation among 4,000 pairs) has near-zero hessians, its leaf values blow up and
training accuracy falls: whole-effect accuracy dropped from 0.87 at N=100 to 0.03 at N=200."""
LEARNER_ID = "effect-gbt-v2"
"""Names this learner and its features in stored learn results: change what it learns, bump the version."""


class EffectLearner:
    """Gradient-boosted trees for status and fell, and one over ordered object pairs for the next relations."""

    # The tower height and the grasped object's level change are read off the predicted 'on'
    # chains, so the targets agree and reach heights no training row had (a classifier of the
    # height itself never answers a class it has not seen, and did worse with more data).

    def __init__(self, seed: int = 0, max_iter: int = 60, displacement: float = DEFAULT_DISPLACEMENT) -> None:
        self.seed, self.max_iter, self.displacement = seed, max_iter, displacement
        self._models: dict[str, object] = {}

    def _fit_one(self, x: np.ndarray, y: Sequence) -> object:
        values = list(y)
        if len(set(values)) < 2:
            return _Constant(values[0])
        cls = _sklearn()
        # no early stopping: it would hold out a random part of small training sets
        model = cls(max_iter=self.max_iter, learning_rate=0.15, max_leaf_nodes=15, min_samples_leaf=3,
                    l2_regularization=L2, early_stopping=False, random_state=self.seed)
        return model.fit(x, np.array(values, dtype=object if isinstance(values[0], str) else None))

    def fit(self, ts: Sequence[Transition]) -> "EffectLearner":
        """Train on the transitions (at least one)."""
        if not ts:
            raise UserError("cannot train on no transitions")
        x, p, owner, pairs, _ = encode(ts, self.displacement)
        effects = [true_effect(t) for t in ts]
        with one_thread():
            for name in DIRECT:
                self._models[name] = self._fit_one(x, [getattr(e, name) for e in effects])
            self._models["pairs"] = self._fit_one(p, pair_labels(ts, pairs, owner).tolist())
        return self

    def predict(self, ts: Sequence[Transition]) -> list[Effect]:
        """Predicted effects of the transitions' (state, action) pairs."""
        x, p, owner, pairs, ctxs = encode(ts, self.displacement)
        with one_thread():
            out = {name: self._models[name].predict(x) for name in DIRECT}
            codes = self._models["pairs"].predict(p) if len(p) else []
        rels: list[set] = [set() for _ in ts]
        for k, (i, j), c in zip(owner, pairs, codes):
            if int(c):
                rels[k].add((KINDS[int(c) - 1], i, j))
        effects = []
        for k, c in enumerate(ctxs):
            after = levels(on_maps(c.scene.n, sorted(rels[k]))[0])
            effects.append(Effect(str(out["status"][k]), bool(out["fell"][k]), max(after),
                                  after[c.g] - c.scene.level[c.g], frozenset(rels[k])))
        return effects


    def entropy(self, ts: Sequence[Transition]) -> np.ndarray:
        """Predictive entropy (nats) of each transition's effect: status + fell + every pair's next relation."""
        # the targets are taken as independent: the sum is what uncertainty sampling ranks by
        x, p, owner, _, _ = encode(ts, self.displacement)
        with one_thread():
            out = sum(_entropy(self._models[name].predict_proba(x)) for name in DIRECT)
            if len(p):
                np.add.at(out, owner, _entropy(self._models["pairs"].predict_proba(p)))
        return np.asarray(out, dtype=float)


def _entropy(proba: np.ndarray) -> np.ndarray:
    """Row-wise entropy in nats."""
    q = np.clip(proba, 1e-12, 1.0)
    return -(proba * np.log(q)).sum(axis=1)


class Majority:
    """The most common value of each target in training; relations: the most common next set."""

    def fit(self, ts: Sequence[Transition]) -> "Majority":
        """Count the training targets."""
        effects = [true_effect(t) for t in ts]
        self._best = {n: Counter(getattr(e, n) for e in effects).most_common(1)[0][0] for n in (*TARGETS, "relations")}
        return self

    def predict(self, ts: Sequence[Transition]) -> list[Effect]:
        """The same effect for every transition."""
        b = self._best
        return [Effect(b["status"], b["fell"], b["height_after"], b["level_change"], b["relations"]) for _ in ts]


class SymbolicCeiling:
    """The hand-written symbolic effect model, asked the same questions as the learner."""

    def __init__(self, displacement: float = DEFAULT_DISPLACEMENT) -> None:
        self.displacement = displacement

    def predict(self, ts: Sequence[Transition]) -> list[Effect]:
        """What llmscaffold.symbolic.EffectModel predicts for each (state, action)."""
        from llmscaffold.symbolic import EffectModel, SceneGraph

        model = EffectModel(self.displacement)
        out = []
        for t in ts:
            pred = model.predict(t.state, t.action)
            graph = SceneGraph.from_state(t.state)
            g = graph.top_of(t.action.source)
            change = pred.levels[g] - graph.heights()[g]
            rels = frozenset((r.kind, r.subject, r.object) for r in pred.relations())
            out.append(Effect(pred.status.value, bool(pred.fell), int(pred.tower_height), int(change), rels))
        return out


def correct(truth: Sequence[Effect], pred: Sequence[Effect]) -> dict[str, np.ndarray]:
    """Per item, whether each target was predicted right (relations: the whole set)."""
    return {n: np.array([getattr(a, n) == getattr(b, n) for a, b in zip(truth, pred)], dtype=bool)
            for n in (*TARGETS, "relations")}


def all_right(truth: Sequence[Effect], pred: Sequence[Effect]) -> np.ndarray:
    """Per item, whether every target was predicted right."""
    return np.logical_and.reduce(list(correct(truth, pred).values()))


def score(truth: Sequence[Effect], pred: Sequence[Effect], mask: np.ndarray | None = None) -> dict[str, float]:
    """Accuracy per target and the micro F1 of the predicted relation triples (over mask's items)."""
    idx = range(len(truth)) if mask is None else np.flatnonzero(mask)
    truth = [truth[i] for i in idx]
    pred = [pred[i] for i in idx]
    if not truth:
        return {m: float("nan") for m in METRICS}
    right = correct(truth, pred)
    out = {"all": float(all_right(truth, pred).mean())}
    out.update({n: float(v.mean()) for n, v in right.items()})
    tp = sum(len(a.relations & b.relations) for a, b in zip(truth, pred))
    n_true = sum(len(a.relations) for a in truth)
    n_pred = sum(len(b.relations) for b in pred)
    out["relations_f1"] = 2 * tp / (n_true + n_pred) if n_true + n_pred else 1.0
    return out
