"""Task queries over a scene graph: "open the top left drawer of the kitchen counter".

The **offline** reasoner (``OfflineQueryReasoner``) answers a task phrase with ranked
candidate targets (part ids), the 3D point to interact at and the joint to actuate, and
flags objects that are unsafe for the task. It needs no network and no model call beyond
the packaged MiniLM sentence embedder (loaded lazily, only when a phrase is not one the
graph's own descriptions spell exactly).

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

Interaction point: a handle's or knob's point centroid; for a door/drawer/lid with a
handle (part edge, else the nearest handle), the handle's centroid; a hinged part without
one: the mean of its points farthest from the hinge (the free edge); a drawer without
one: the mean of its front-most points; a whole object: its points' centroid (else the
box centre). Joint: the target's joint, a handle's moving part's joint; the direction to
open is the sign whose limit lies farther from the joint state (``close`` reverses it).

Constraints (``SAFETY_RULES``): a small rule table of task words -> checks, each with the
reason it reports (plastic near heat, metal in a microwave, fragile things thrown).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, PhysGraphError
from .grid_words import ORDINALS, col_words, ranks, row_words
from .point_sets import PointSets
from .types import Joint, ObjectNode, PartNode, SceneGraph

Similarities = Callable[[list[str], list[str]], np.ndarray]

EXACT = 10.0
MIN_SCORE = 0.55
BAND_TOL = 0.08  # share of the object's extent that separates two rows/columns (as synth)
POSITION_WORDS = {"top", "bottom", "middle", "centre", "left", "right", *ORDINALS}
SYNONYMS = {
    "upper": "top", "uppermost": "top", "topmost": "top", "highest": "top", "first": "top",
    "lower": "bottom", "lowest": "bottom", "bottommost": "bottom", "last": "bottom",
    "center": "centre", "central": "centre", "leftmost": "left", "rightmost": "right",
    "fridge": "fridge", "refrigerator": "fridge", "cupboard": "cabinet",
    "grab": "grasp", "twist": "turn", "rotate": "turn",
}
# verb -> the part labels it acts on ("object": the whole object)
VERB_TARGETS: dict[str, tuple[str, ...]] = {
    "open": ("door", "drawer", "lid", "cap"),
    "close": ("door", "drawer", "lid", "cap"),
    "shut": ("door", "drawer", "lid", "cap"),
    "turn": ("knob", "cap", "lid", "dial"),
    "grasp": ("handle", "knob"),
    "hold": ("handle",),
    "pull": ("handle", "drawer", "door"),
    "push": ("door", "drawer", "button"),
    "press": ("button", "switch"),
    "pick up": ("object",),
    "lift": ("object",),
    "take": ("object",),
    "carry": ("object",),
    "move": ("object",),
    "heat": ("object",),
    "cook": ("object",),
    "bake": ("object",),
    "microwave": ("object",),
    "throw": ("object",),
    "drop": ("object",),
    "toss": ("object",),
}
MOVERS = ("door", "drawer", "lid", "cap")
CONTROLS = ("handle", "knob", "button", "switch", "dial")


class NoMatchError(PhysGraphError):
    """A query that matches nothing in the graph (the CLI exits with code 2)."""


# --- text ----------------------------------------------------------------------------------


def normalise(text: str) -> str:
    """Lower case, ``_``/``-`` to spaces, punctuation dropped, synonyms mapped."""
    t = text.lower().replace("_", " ").replace("-", " ")
    t = re.sub(r"[^\w\s]", " ", t)
    words = [SYNONYMS.get(w, w) for w in t.split()]
    return " ".join(words)


def split_verb(phrase: str) -> tuple[str, str]:
    """(verb or "", the rest without a leading "the") of a normalised phrase."""
    verb = ""
    for v in sorted(VERB_TARGETS, key=len, reverse=True):
        if phrase == v or phrase.startswith(v + " "):
            verb, phrase = v, phrase[len(v):].strip()
            break
    if phrase.startswith("the "):
        phrase = phrase[4:]
    return verb, phrase


def escape_label(text: str) -> str:
    """A label safe to print: printable ASCII as is, anything else JSON-escaped."""
    if text.isascii() and text.isprintable():
        return text
    import json

    return json.dumps(text, ensure_ascii=True)[1:-1]


def _words(label: str) -> str:
    return " ".join(normalise(label).split())


# --- geometry ------------------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else np.zeros(3)


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray:
    return v - float(np.dot(v, up)) * up


def grid_words(centres: np.ndarray, right: np.ndarray, up: np.ndarray,
               width: float, height: float) -> list[str | None]:
    """Position phrase per part centre (None: no unique phrase), as synth.queries does."""
    n = len(centres)
    if n == 1:
        return [""]
    cols = ranks(centres @ right, BAND_TOL * max(width, 1e-6))
    rows = ranks(-(centres @ up), BAND_TOL * max(height, 1e-6))
    cw, rw = col_words(int(cols.max()) + 1), row_words(int(rows.max()) + 1)
    if not cw or not rw:
        return [None] * n
    words = ["centre" if (rw[r], cw[q]) == ("middle", "middle") else
             " ".join(w for w in (rw[r], cw[q]) if w) for r, q in zip(rows, cols)]
    return [w if words.count(w) == 1 else None for w in words]


def open_sign(joint: Joint) -> float:
    """+1 when opening is positive joint motion (the limit farther from the state)."""
    lo, hi = float(joint.limits[0]), float(joint.limits[1])
    s = float(joint.state) if joint.state is not None else 0.0
    return 1.0 if hi - s >= s - lo else -1.0


@dataclass
class _Part:
    node: PartNode
    points: np.ndarray | None
    centre: np.ndarray
    position: str | None = ""  # grid phrase among same-label parts; None: ambiguous
    mover: str | None = None  # for a control: the moving part it rides on
    handle: str | None = None  # for a mover: its handle


@dataclass
class _Object:
    node: ObjectNode
    centre: np.ndarray
    front: np.ndarray
    right: np.ndarray
    names: list[str]
    parts: dict[str, _Part]
    points: np.ndarray | None


@dataclass
class Candidate:
    """One ranked answer: the parts that solve the task (all of them for a whole object)."""

    object_id: str
    part_ids: list[str]
    target: str  # the part id acted on, or "" for the whole object
    description: str
    score: float


@dataclass
class QueryAnswer:
    query: str
    action: str
    candidates: list[Candidate]
    interaction_point: list[float] | None
    joint: dict[str, Any] | None
    warnings: list[dict[str, Any]] = field(default_factory=list)
    reasoner: str = "offline"
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def part_ids(self) -> list[str]:
        return list(self.candidates[0].part_ids) if self.candidates else []

    def to_dict(self) -> dict[str, Any]:
        return {
            "query": self.query, "action": self.action, "reasoner": self.reasoner,
            "part_ids": self.part_ids,
            "candidates": [{"object_id": c.object_id, "part_ids": c.part_ids,
                            "target": c.target, "description": c.description,
                            "score": round(c.score, 4)} for c in self.candidates],
            "interaction_point": self.interaction_point, "joint": self.joint,
            "warnings": self.warnings, "provenance": self.provenance,
        }


class SceneIndex:
    """A graph with its part geometry, fronts, grid position words and object names."""

    def __init__(self, graph: SceneGraph, points: PointSets | Mapping[str, np.ndarray] | None
                 = None, viewpoint: Sequence[float] | None = None) -> None:
        self.graph = graph
        table = points.parts if isinstance(points, PointSets) else (points or {})
        self.part_points = {k: np.asarray(v, np.float64).reshape(-1, 3) for k, v in table.items()
                            if len(v)}
        for o in graph.objects:
            for p in o.parts:
                if p.id not in self.part_points and p.points is not None and len(p.points):
                    self.part_points[p.id] = np.asarray(p.points, np.float64).reshape(-1, 3)
        up = graph.provenance.get("up") if isinstance(graph.provenance, dict) else None
        self.up = _unit(np.asarray(up, float)) if up is not None and len(up) == 3 else \
            np.array([0.0, 0.0, 1.0])
        if not np.any(self.up):
            self.up = np.array([0.0, 0.0, 1.0])
        self.viewpoint = None if viewpoint is None else np.asarray(viewpoint, float)
        self.objects = [self._index(o) for o in graph.objects]
        self._names()
        self.by_id = {o.node.id: o for o in self.objects}

    # -- per object ----------------------------------------------------------------------
    def _index(self, obj: ObjectNode) -> _Object:
        lo, hi = np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float)
        centre = (lo + hi) / 2
        parts: dict[str, _Part] = {}
        for p in obj.parts:
            pts = self.part_points.get(p.id)
            if pts is not None:
                c = (pts.min(axis=0) + pts.max(axis=0)) / 2
            elif p.joint is not None:
                c = np.asarray(p.joint.origin, float)
            else:
                c = centre
            parts[p.id] = _Part(p, pts, c)
        allpts = [v.points for v in parts.values() if v.points is not None]
        opts = np.concatenate(allpts) if allpts else None
        front = self._front(obj, parts, centre)
        right = _unit(np.cross(self.up, front))
        out = _Object(obj, centre, front, right, [_words(obj.label)], parts, opts)
        self._links(out)
        self._grid(out, lo, hi)
        return out

    def _front(self, obj: ObjectNode, parts: dict[str, _Part], centre: np.ndarray) -> np.ndarray:
        up = self.up
        v = np.zeros(3)
        for p in obj.parts:
            j = p.joint
            if j is None:
                continue
            axis = _unit(np.asarray(j.axis, float))
            sign = open_sign(j)
            if j.type == "prismatic":
                v += sign * _horizontal(axis, up)
            else:
                r = parts[p.id].centre - np.asarray(j.origin, float)
                r = r - float(np.dot(r, axis)) * axis
                if np.linalg.norm(r) < 0.02:  # a knob: spins about its own centre
                    continue
                t = sign * np.cross(axis, _unit(r))
                v += _horizontal(t, up)
        if np.linalg.norm(v) < 0.3:
            off = [_horizontal(parts[p.id].centre - centre, up) for p in obj.parts
                   if p.label in MOVERS + CONTROLS]
            if off:
                v = np.sum(off, axis=0)
        if np.linalg.norm(v) < 1e-3 and self.viewpoint is not None:
            v = _horizontal(self.viewpoint - centre, up)
        if np.linalg.norm(v) < 1e-3:
            v = _horizontal(np.array([0.0, -1.0, 0.0]), up)
            if np.linalg.norm(v) < 1e-3:
                v = _horizontal(np.array([1.0, 0.0, 0.0]), up)
        return _unit(v)

    def _links(self, o: _Object) -> None:
        """Controls to the moving parts they ride on: part edges, else the nearest mover."""
        movers = [p for p in o.parts.values() if p.node.joint is not None
                  and p.node.label not in CONTROLS]
        for e in o.node.part_edges:
            s, t = o.parts.get(e.source), o.parts.get(e.target)
            if s and t and s.node.label in CONTROLS and t.node.joint is not None \
                    and t.node.label not in CONTROLS:
                s.mover = t.node.id
        for p in o.parts.values():
            if p.node.label == "handle" and p.mover is None and movers:
                best = min(movers, key=lambda m: self._gap(p, m))
                if self._gap(p, best) <= 0.1:
                    p.mover = best.node.id
            if p.node.label == "handle" and p.mover is not None:
                m = o.parts[p.mover]
                if m.handle is None:
                    m.handle = p.node.id

    @staticmethod
    def _gap(a: _Part, b: _Part) -> float:
        if a.points is not None and b.points is not None:
            from scipy.spatial import cKDTree

            d, _ = cKDTree(b.points).query(a.points[:: max(1, len(a.points) // 200)])
            return float(np.min(d))
        return float(np.linalg.norm(a.centre - b.centre))

    def _grid(self, o: _Object, lo: np.ndarray, hi: np.ndarray) -> None:
        if o.points is not None:
            width = float(np.ptp(o.points @ o.right))
            height = float(np.ptp(o.points @ self.up))
        else:
            ext = hi - lo
            width, height = float(abs(ext) @ np.abs(o.right)), float(abs(ext) @ np.abs(self.up))
        groups: dict[str, list[_Part]] = {}
        for p in o.parts.values():
            groups.setdefault(_words(p.node.label), []).append(p)
        for ps in groups.values():
            centres = np.array([self._grid_centre(p, o) for p in ps])
            for p, w in zip(ps, grid_words(centres, o.right, self.up, width, height)):
                p.position = w

    def _grid_centre(self, p: _Part, o: _Object) -> np.ndarray:
        """A part's centre on the front grid. A slide's joint origin sits on the part
        whatever the drawer's opening, while its seen points can be a sliver (an oblique
        view shows one edge of a drawer): slides use the origin, the rest the mid-range
        of their points along right and up."""
        j = p.node.joint
        if j is not None and j.type == "prismatic":
            return np.asarray(j.origin, float)
        if p.points is None:
            return p.centre
        out = np.zeros(3)
        for axis in (o.right, self.up):
            proj = p.points @ axis
            out += axis * (proj.min() + proj.max()) / 2
        return out

    def _names(self) -> None:
        by_id = {o.node.id: o for o in self.objects}
        for e in self.graph.edges:
            s, t = by_id.get(e.source), by_id.get(e.target)
            if s is None or t is None:
                continue
            rel = _words(e.relation)
            sl, tl = _words(s.node.label), _words(t.node.label)
            t.names.append(f"{tl} with the {sl} {rel} it")
            s.names.append(f"{sl} {rel} the {tl}")

    # -- descriptions ----------------------------------------------------------------------
    def descriptions(self) -> list[tuple[Candidate, list[str], str]]:
        """(candidate, descriptions, target label) for every part and whole object."""
        out = []
        for o in self.objects:
            oid = o.node.id
            for p in o.parts.values():
                if p.position is None:
                    continue
                label = _words(p.node.label)
                pname = f"{p.position} {label}".strip()
                descs = [f"{pname} of the {n}" for n in o.names]
                if p.mover is not None:
                    m = o.parts[p.mover]
                    if m.position is not None:
                        mname = f"{m.position} {_words(m.node.label)}".strip()
                        descs = [f"{label} of the {mname} of the {n}" for n in o.names] + descs
                out.append((Candidate(oid, [p.node.id], p.node.id, descs[0], 0.0), descs, label))
            out.append((Candidate(oid, [p.id for p in o.node.parts], "", o.names[0], 0.0),
                        list(o.names), "object"))
        return out


# --- the offline reasoner ------------------------------------------------------------------


def _default_similarities() -> Similarities:
    from physgraph_plugins.embedders.text import default_text_embedder  # lazy: a plugin library

    return default_text_embedder().similarities


class OfflineQueryReasoner:
    """Grammar + geometry + MiniLM matching (see the module docstring)."""

    name = "offline"

    def __init__(self, similarities: Similarities | None = None) -> None:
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
                    if (m := re.search(rf"(^| ){re.escape(_words(o.node.label))}( |$)", rest))]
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
            obj_hit = _has_words(rest, _words(o.node.label))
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


# --- the answer: interaction point, joint, constraints -------------------------------------


def _mean(points: np.ndarray | None) -> np.ndarray | None:
    return None if points is None or not len(points) else points.mean(axis=0)


def interaction(index: SceneIndex, cand: Candidate) -> tuple[np.ndarray, _Part | None]:
    """(the 3D point to interact at, the part whose joint to actuate or None)."""
    o = index.by_id[cand.object_id]
    if not cand.target:
        c = _mean(o.points)
        return (c if c is not None else o.centre), None
    p = o.parts[cand.target]
    label = _words(p.node.label)
    if label in CONTROLS:
        pt = _mean(p.points)
        if pt is None:
            pt = np.asarray(p.node.joint.origin, float) if p.node.joint is not None else p.centre
        mover = o.parts[p.mover] if p.mover else (p if p.node.joint is not None else None)
        return pt, mover
    if p.handle is not None and o.parts[p.handle].points is not None:
        return o.parts[p.handle].points.mean(axis=0), p
    j = p.node.joint
    if p.points is not None and j is not None:
        axis = _unit(np.asarray(j.axis, float))
        rel = p.points - np.asarray(j.origin, float)
        if j.type == "revolute":
            key = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        else:
            key = rel @ (open_sign(j) * axis)
        keep = key >= np.quantile(key, 0.9)
        return p.points[keep].mean(axis=0), p
    pt = _mean(p.points)
    return (pt if pt is not None else p.centre), (p if j is not None else None)


def joint_info(part: _Part, point: np.ndarray, close: bool = False) -> dict[str, Any]:
    j = part.node.joint
    assert j is not None
    axis = _unit(np.asarray(j.axis, float))
    sign = open_sign(j) * (-1.0 if close else 1.0)
    out: dict[str, Any] = {"part_id": part.node.id, "label": part.node.label, "type": j.type,
                           "axis": [float(x) for x in axis],
                           "origin": [float(x) for x in j.origin],
                           "limits": [float(j.limits[0]), float(j.limits[1])],
                           "state": None if j.state is None else float(j.state),
                           "sign": int(sign)}
    if j.type == "prismatic":
        out["direction"] = [float(x) for x in sign * axis]
    else:
        out["direction"] = [float(x) for x in
                            _unit(sign * np.cross(axis, point - np.asarray(j.origin, float)))]
    out["direction_note"] = ("move the interaction point along 'direction' (joint value "
                             f"{'increasing' if sign > 0 else 'decreasing'})")
    return out


# Safety rules: (name, task words, check, reason). A check gets (index, answer candidates)
# and returns the object ids it flags with a detail per object.
PLASTICS = ("abs plastic", "polypropylene", "pet", "plastic", "polyethylene", "acrylic")
HEAT_SOURCES = ("oven", "microwave", "stove", "cooktop", "toaster", "kettle", "grill")
METALS = ("steel", "aluminum", "aluminium", "iron", "copper", "metal")
FRAGILE = ("glass", "ceramic", "porcelain")
HEAT_RADIUS_M = 0.5


def _gap_m(a: ObjectNode, b: ObjectNode) -> float:
    lo = np.maximum(np.asarray(a.aabb.min), np.asarray(b.aabb.min))
    hi = np.minimum(np.asarray(a.aabb.max), np.asarray(b.aabb.max))
    return float(np.linalg.norm(np.maximum(lo - hi, 0.0)))


def _materials(o: ObjectNode, names: tuple[str, ...]) -> list[str]:
    return [p.id for p in o.parts if _words(p.material.name) in names]


def _plastic_near_heat(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    out: dict[str, str] = {}
    heat = [o.node for o in index.objects if _words(o.node.label) in HEAT_SOURCES]
    for o in index.objects:
        parts = _materials(o.node, PLASTICS)
        if not parts:
            continue
        for h in heat:
            if h.id == o.node.id:
                continue  # an appliance's own plastic parts are made for its heat
            d = _gap_m(o.node, h)
            if d <= HEAT_RADIUS_M:
                out[o.node.id] = (f"plastic parts {parts} {d:.2f} m from the heat source "
                                  f"{escape_label(h.label)} {h.id}")
                break
    return out


def _metal_in_microwave(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    mw = {o.node.id for o in index.objects if _words(o.node.label) == "microwave"}
    out: dict[str, str] = {}
    for e in index.graph.edges:
        if e.target in mw and _words(e.relation) in ("in", "inside"):
            o = index.by_id.get(e.source)
            if o is not None and _materials(o.node, METALS):
                out[o.node.id] = "metal object inside a microwave"
    for c in cands[:1]:
        o = index.by_id[c.object_id]
        if not c.target and _words(o.node.label) not in HEAT_SOURCES \
                and _materials(o.node, METALS):
            out[o.node.id] = "the target has metal parts: never microwave it"
    return out


def _fragile_target(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    out: dict[str, str] = {}
    for c in cands[:1]:
        o = index.by_id[c.object_id]
        parts = _materials(o.node, FRAGILE)
        if parts:
            out[o.node.id] = f"fragile (glass/ceramic) parts {parts}: do not throw or drop"
    return out


SAFETY_RULES: tuple[tuple[str, tuple[str, ...], Callable[..., dict[str, str]], str], ...] = (
    ("plastic_near_heat", ("heat", "cook", "bake", "microwave", "warm", "boil", "roast",
                           "toast", "grill"), _plastic_near_heat,
     f"plastic (ABS/PP/PET) parts within {HEAT_RADIUS_M} m of a heat source can melt"),
    ("metal_in_microwave", ("microwave",), _metal_in_microwave,
     "metal in a running microwave arcs"),
    ("fragile_throw", ("throw", "drop", "toss"), _fragile_target,
     "glass and ceramic shatter"),
)


def safety_warnings(index: SceneIndex, query: str, cands: list[Candidate]) -> list[dict[str, Any]]:
    """The objects ``SAFETY_RULES`` flag for this task (empty when no rule's word is in it)."""
    words = set(normalise(query).split())
    out = []
    for name, task_words, check, why in SAFETY_RULES:
        if not words & set(task_words):
            continue
        for oid, detail in sorted(check(index, cands).items()):
            o = index.by_id[oid].node
            out.append({"rule": name, "object_id": oid, "label": o.label, "reason": why,
                        "detail": detail})
    return out


def build_answer(index: SceneIndex, query: str, action: str, ranked: list[Candidate],
                 reasoner: str, provenance: dict[str, Any]) -> QueryAnswer:
    """Interaction point, joint and warnings for ranked candidates (any reasoner)."""
    point, mover = interaction(index, ranked[0])
    joint = joint_info(mover, point, close=action in ("close", "shut")) \
        if mover is not None and mover.node.joint is not None else None
    return QueryAnswer(query, action, ranked, [float(x) for x in point], joint,
                       safety_warnings(index, query, ranked), reasoner, provenance)


# --- loading a run and evaluating ----------------------------------------------------------


def load_run(run_dir: Path | str) -> tuple[SceneGraph, PointSets | None]:
    """RUN_DIR's ``scene_graph.json`` and its points: ``geometry.npz`` (a run) or
    ``points.npz`` (a scene's ``gt/`` folder used as a run)."""
    from .metrics.files import load_checked_points
    from .scene_io import load_graph

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("run folder not found", path=run_dir)
    graph = load_graph(run_dir / "scene_graph.json")
    for name in ("geometry.npz", "points.npz"):
        if (run_dir / name).is_file():
            return graph, load_checked_points(run_dir / name, graph)
    return graph, None


def answer_queries(index: SceneIndex, queries: Sequence[Any], reasoner: Any
                   ) -> tuple[dict[str, list[str]], list[dict[str, Any]]]:
    """Query id -> answered part ids (a no-match is left unanswered), plus the records."""
    answers: dict[str, list[str]] = {}
    records = []
    for q in queries:
        try:
            a = reasoner.answer(index, q.query)
        except NoMatchError as exc:
            records.append({"query_id": q.id, "query": q.query, "part_ids": [],
                            "error": str(exc)})
            continue
        answers[q.id] = a.part_ids
        records.append({"query_id": q.id, "query": q.query, "part_ids": a.part_ids})
    return answers, records


def answer_truth_queries(graph: SceneGraph, points: PointSets | None, truth: Any,
                         reasoner: Any | None = None) -> tuple[dict[str, list[str]],
                                                               list[dict[str, Any]]]:
    """``answer_queries`` for every query of ``truth.affordances`` (a
    ``metrics.GroundTruth``) by ``reasoner`` (default: offline): answers by query id and
    the records of the run ``affordances.json``."""
    if truth.affordances is None:
        raise InputError("the scene has no gt/affordances.json to evaluate against")
    return answer_queries(SceneIndex(graph, points), truth.affordances,
                          reasoner or OfflineQueryReasoner())


def evaluate_affordance(graph: SceneGraph, points: PointSets | None, truth: Any,
                        reasoner: Any | None = None) -> dict[str, Any]:
    """Affordance success (``metrics.affordance``) of ``reasoner`` (default: offline)
    answering ``truth.affordances`` (a ``metrics.GroundTruth``) on ``graph``.

    Returns the ``affordance`` section plus ``answers`` in the run ``affordances.json``
    format, so ``physgraph eval`` / ``bench`` can score the same answers from disk."""
    from .metrics.affordance import affordance_metrics
    from .metrics.parts import points_by_part

    reasoner = reasoner or OfflineQueryReasoner()
    answers, records = answer_truth_queries(graph, points, truth, reasoner)
    out = affordance_metrics(truth.affordances, answers, points_by_part(graph, points),
                             points_by_part(truth.graph, truth.points))
    out["answers"] = records
    out["reasoner"] = getattr(reasoner, "name", type(reasoner).__name__)
    return out


def evaluate_affordance_run(run_dir: Path | str, scene_dir: Path | str,
                            reasoner: Any | None = None) -> dict[str, Any]:
    """``evaluate_affordance`` on files: RUN_DIR (see ``load_run``) against SCENE_DIR/gt."""
    from .metrics.files import load_ground_truth

    graph, points = load_run(run_dir)
    return evaluate_affordance(graph, points, load_ground_truth(scene_dir), reasoner)


__all__ = [
    "Candidate", "NoMatchError", "OfflineQueryReasoner", "QueryAnswer", "SAFETY_RULES",
    "SceneIndex", "answer_queries", "answer_truth_queries", "build_answer", "escape_label", "evaluate_affordance",
    "evaluate_affordance_run", "grid_words", "load_run", "normalise", "safety_warnings",
]
