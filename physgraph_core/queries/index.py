"""The scene index task queries are matched against: a graph with its part geometry,
fronts, grid position words and object names; the candidates and the answer it gives."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import PhysGraphError
from ..grid_words import col_words, ranks, row_words
from ..point_sets import PointSets
from ..types import Joint, ObjectNode, PartNode, SceneGraph
from .text import CONTROLS, MOVERS, label_words

BAND_TOL = 0.08  # share of the object's extent that separates two rows/columns (as synth)


class NoMatchError(PhysGraphError):
    """A query that matches nothing in the graph (the CLI exits with code 2)."""


def unit(v: np.ndarray) -> np.ndarray:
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
class IndexedPart:
    node: PartNode
    points: np.ndarray | None
    centre: np.ndarray
    position: str | None = ""  # grid phrase among same-label parts; None: ambiguous
    mover: str | None = None  # for a control: the moving part it rides on
    handle: str | None = None  # for a mover: its handle


@dataclass
class IndexedObject:
    node: ObjectNode
    centre: np.ndarray
    front: np.ndarray
    right: np.ndarray
    names: list[str]
    parts: dict[str, IndexedPart]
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
        self.up = unit(np.asarray(up, float)) if up is not None and len(up) == 3 else \
            np.array([0.0, 0.0, 1.0])
        if not np.any(self.up):
            self.up = np.array([0.0, 0.0, 1.0])
        self.viewpoint = None if viewpoint is None else np.asarray(viewpoint, float)
        self.objects = [self._index(o) for o in graph.objects]
        self._names()
        self.by_id = {o.node.id: o for o in self.objects}

    # -- per object ----------------------------------------------------------------------
    def _index(self, obj: ObjectNode) -> IndexedObject:
        lo, hi = np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float)
        centre = (lo + hi) / 2
        parts: dict[str, IndexedPart] = {}
        for p in obj.parts:
            pts = self.part_points.get(p.id)
            if pts is not None:
                c = (pts.min(axis=0) + pts.max(axis=0)) / 2
            elif p.joint is not None:
                c = np.asarray(p.joint.origin, float)
            else:
                c = centre
            parts[p.id] = IndexedPart(p, pts, c)
        allpts = [v.points for v in parts.values() if v.points is not None]
        opts = np.concatenate(allpts) if allpts else None
        front = self._front(obj, parts, centre)
        right = unit(np.cross(self.up, front))
        out = IndexedObject(obj, centre, front, right, [label_words(obj.label)], parts, opts)
        self._links(out)
        self._grid(out, lo, hi)
        return out

    def _front(self, obj: ObjectNode, parts: dict[str, IndexedPart], centre: np.ndarray) -> np.ndarray:
        up = self.up
        v = np.zeros(3)
        for p in obj.parts:
            j = p.joint
            if j is None:
                continue
            axis = unit(np.asarray(j.axis, float))
            sign = open_sign(j)
            if j.type == "prismatic":
                v += sign * _horizontal(axis, up)
            else:
                r = parts[p.id].centre - np.asarray(j.origin, float)
                r = r - float(np.dot(r, axis)) * axis
                if np.linalg.norm(r) < 0.02:  # a knob: spins about its own centre
                    continue
                t = sign * np.cross(axis, unit(r))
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
        return unit(v)

    def _links(self, o: IndexedObject) -> None:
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
    def _gap(a: IndexedPart, b: IndexedPart) -> float:
        if a.points is not None and b.points is not None:
            from scipy.spatial import cKDTree

            d, _ = cKDTree(b.points).query(a.points[:: max(1, len(a.points) // 200)])
            return float(np.min(d))
        return float(np.linalg.norm(a.centre - b.centre))

    def _grid(self, o: IndexedObject, lo: np.ndarray, hi: np.ndarray) -> None:
        if o.points is not None:
            width = float(np.ptp(o.points @ o.right))
            height = float(np.ptp(o.points @ self.up))
        else:
            ext = hi - lo
            width, height = float(abs(ext) @ np.abs(o.right)), float(abs(ext) @ np.abs(self.up))
        groups: dict[str, list[IndexedPart]] = {}
        for p in o.parts.values():
            groups.setdefault(label_words(p.node.label), []).append(p)
        for ps in groups.values():
            centres = np.array([self._grid_centre(p, o) for p in ps])
            for p, w in zip(ps, grid_words(centres, o.right, self.up, width, height)):
                p.position = w

    def _grid_centre(self, p: IndexedPart, o: IndexedObject) -> np.ndarray:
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
            rel = label_words(e.relation)
            sl, tl = label_words(s.node.label), label_words(t.node.label)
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
                label = label_words(p.node.label)
                pname = f"{p.position} {label}".strip()
                descs = [f"{pname} of the {n}" for n in o.names]
                if p.mover is not None:
                    m = o.parts[p.mover]
                    if m.position is not None:
                        mname = f"{m.position} {label_words(m.node.label)}".strip()
                        descs = [f"{label} of the {mname} of the {n}" for n in o.names] + descs
                out.append((Candidate(oid, [p.node.id], p.node.id, descs[0], 0.0), descs, label))
            out.append((Candidate(oid, [p.id for p in o.node.parts], "", o.names[0], 0.0),
                        list(o.names), "object"))
        return out
