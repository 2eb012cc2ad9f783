"""The offline query reasoner: grammar + geometry + MiniLM matching, no network.

It answers a task phrase with ranked candidate targets (part ids), the 3D point to
interact at and the joint to actuate (``physgraph_core.queries.answer``), and flags
objects that are unsafe for the task (``physgraph_core.queries.safety``). It needs no
model call beyond the packaged MiniLM sentence embedder (loaded lazily, only when a
phrase is not one the graph's own descriptions spell exactly).

How a phrase is resolved
------------------------
1. The phrase is normalised (lower case, ``_``/``-`` to spaces, punctuation dropped,
   synonyms: upper -> top, lower -> bottom, center -> centre, first -> top, ...). A leading
   verb is split off (``VERB_TARGETS``: open/close -> door, drawer, lid, cap; turn/rotate/
   twist -> knob, cap, lid; grasp/grab/pull/hold -> handle; pick up/lift/take -> the whole
   object), then a leading "the".
2. Every candidate target gets descriptions in the grammar of the benchmark's queries
   (``physgraph_bench.synth.queries``): ``"<position> <label> of the <object name>"`` for a
   part, ``"handle of the <position> <label of its moving part> of the <object name>"``
   for a handle, ``"<object name>"`` for a whole object (pick up). Object names are the
   label and, through the graph's relations, ``"<label> with the <other> <rel> it"`` /
   ``"<label> <rel> the <other>"``.
3. **Position words** are computed geometrically exactly as the benchmark computes them:
   same-label parts of one object are put on a front grid, rows by height along *up*
   (``provenance.up``, else +z), columns along the object's *right*; bands split where
   consecutive part centres differ by more than 8 % of the object's extent; rows are
   top/middle/bottom (two rows: top/bottom; four or more: top, second, third, ...,
   bottom), columns left/middle/right; both when both vary ("top left"), "centre" for
   middle-middle. **Left/right are relative to the object's front** (as seen by someone
   facing it), not to the camera of the run: a graph has no privileged camera and the
   benchmark's words are defined in the asset frame (front -y, viewer's right +x). The
   front is estimated from the joints: a drawer's opening direction, and for hinged
   parts the direction their centroid starts to move when opened (axis x (centroid -
   origin)); else the horizontal offset of the functional parts from the object centre;
   else towards the viewpoint (when given); else -y.
4. Scoring: a description equal to the phrase scores ``EXACT``; otherwise the MiniLM
   cosine of phrase and description, plus agreement of the spatial words (each query
   word the candidate has +0.6, lacks -0.6), the part label word in the phrase (+0.4),
   the object label word (+0.4) and the verb's part types (+0.3, pick up: object +0.6,
   part -0.3). "nearest"/"closest" add up to +0.3 for candidates near the viewpoint
   (none given: ignored). Candidates are ranked by score; below ``MIN_SCORE`` with no
   label word in common the query has no match (``NoMatchError``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from physgraph_core.interfaces import PluginConfig, QueryReasoner
from physgraph_core.queries import (EXACT, MIN_SCORE, POSITION_WORDS, VERB_TARGETS, Candidate,
                                    NoMatchError, QueryAnswer, SceneIndex, Similarities,
                                    build_answer, escape_label, label_words, normalise,
                                    split_verb)


@dataclass
class OfflineQueryReasonerConfig(PluginConfig):
    """The offline query reasoner has no knobs beyond its name."""


def _default_similarities() -> Similarities:
    from physgraph_plugins.embedders.text import default_text_embedder  # lazy: a plugin library

    return default_text_embedder().similarities


class OfflineQueryReasoner(QueryReasoner):
    """Grammar + geometry + MiniLM matching (see the module docstring)."""

    name = "offline"

    def __init__(self, config: OfflineQueryReasonerConfig | None = None,
                 similarities: Similarities | None = None) -> None:
        self.config = config or OfflineQueryReasonerConfig(name="offline")
        self._similarities = similarities

    def similarities(self, queries: list[str], texts: list[str]) -> np.ndarray:
        if self._similarities is None:
            self._similarities = _default_similarities()
        return np.asarray(self._similarities(queries, texts), dtype=np.float64)

    def answer(self, index: SceneIndex, query: str, top_k: int = 3) -> QueryAnswer:
        phrase = normalise(query)
        if not phrase:
            raise NoMatchError(f"empty query {escape_label(query)!r}")
        verb, rest = split_verb(phrase)
        entries = index.descriptions()
        if not entries:
            raise NoMatchError("the scene graph has no objects to match the query against")
        exact = [any(d == rest for d in descs) for _, descs, _ in entries]
        q_words = set(rest.split())
        q_pos = {w for w in q_words if w in POSITION_WORDS}
        targets = VERB_TARGETS.get(verb, ())
        sims = np.zeros(len(entries))
        used_model = False
        if not any(exact):
            flat = [d for _, descs, _ in entries for d in descs]
            m = self.similarities([rest or phrase], flat)[0]
            used_model = True
            k = 0
            for i, (_, descs, _) in enumerate(entries):
                sims[i] = float(np.max(m[k:k + len(descs)]))
                k += len(descs)
        scored: list[Candidate] = []
        anchored = False
        mentions = [(m.start(), o.node.label) for o in index.objects
                    if (m := re.search(rf"(^| ){re.escape(label_words(o.node.label))}( |$)", rest))]
        first_object = min(mentions)[1] if mentions else None
        for i, (cand, descs, label) in enumerate(entries):
            if exact[i]:
                scored.append(_with(cand, EXACT))
                continue
            o = index.by_id[cand.object_id]
            c_pos = set(w for d in descs[:1] for w in d.split() if w in POSITION_WORDS)
            s = sims[i]
            s += 0.6 * len(q_pos & c_pos) - 0.6 * len(q_pos - c_pos)
            label_hit = label != "object" and _has_words(rest, label)
            obj_hit = _has_words(rest, label_words(o.node.label))
            if label == "object" and obj_hit and first_object not in (None, o.node.label):
                obj_hit = 0.25  # "heat the mug in the microwave": the first object named
            s += 0.4 * label_hit + 0.4 * obj_hit
            anchored |= bool(label_hit or obj_hit)
            if targets:
                if label == "object":
                    s += 0.6 if targets == ("object",) else -0.3
                else:
                    s += 0.3 if label in targets else (-0.3 if targets == ("object",) else 0.0)
            scored.append(_with(cand, s))
        near = {"nearest", "closest"} & q_words
        if near and index.viewpoint is not None:
            d = np.array([np.linalg.norm(_centre_of(index, c) - index.viewpoint) for c in scored])
            if len(d) and np.ptp(d) > 0:
                for c, di in zip(scored, d):
                    c.score += 0.3 * (1 - (di - d.min()) / np.ptp(d))
        order = sorted(range(len(scored)), key=lambda i: (-scored[i].score, i))
        ranked = [scored[i] for i in order]
        best = ranked[0]
        if best.score < EXACT and (best.score < MIN_SCORE or not anchored):
            raise NoMatchError(f"no part or object of the scene graph matches the query "
                               f"{escape_label(query)!r} (best: {escape_label(best.description)!r}"
                               f", score {best.score:.2f})")
        action = verb or ("pick up" if best.target == "" else "")
        return build_answer(index, query, action, ranked[:max(1, top_k)], "offline",
                            {"embedder": "minilm" if used_model else "none (exact match)",
                             "nearest_ignored": bool(near and index.viewpoint is None)})


def _with(c: Candidate, score: float) -> Candidate:
    return Candidate(c.object_id, list(c.part_ids), c.target, c.description, float(score))


def _has_words(text: str, words: str) -> bool:
    return bool(words) and re.search(rf"(^| ){re.escape(words)}( |$)", text) is not None


def _centre_of(index: SceneIndex, c: Candidate) -> np.ndarray:
    o = index.by_id[c.object_id]
    return o.parts[c.target].centre if c.target else o.centre


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(kind="query_reasoner", name="offline", factory=OfflineQueryReasoner,
                      config=OfflineQueryReasonerConfig, requires=(),
                      description="task queries by grammar, geometry and MiniLM (lexical "
                                  "without the text extra); no network")
