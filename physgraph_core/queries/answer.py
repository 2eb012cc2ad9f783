"""The answer to a task query: where to interact, which joint to actuate.

Interaction point: a handle's or knob's point centroid; for a door/drawer/lid with a
handle (part edge, else the nearest handle), the handle's centroid; a hinged part without
one: the mean of its points farthest from the hinge (the free edge); a drawer without
one: the mean of its front-most points; a whole object: its points' centroid (else the
box centre). Joint: the target's joint, a handle's moving part's joint; the direction to
open is the sign whose limit lies farther from the joint state (``close`` reverses it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .index import Candidate, IndexedPart, QueryAnswer, SceneIndex, open_sign, unit
from .safety import safety_warnings
from .text import CONTROLS, label_words

def _mean(points: np.ndarray | None) -> np.ndarray | None:
    return None if points is None or not len(points) else points.mean(axis=0)


def interaction(index: SceneIndex, cand: Candidate) -> tuple[np.ndarray, IndexedPart | None]:
    """(the 3D point to interact at, the part whose joint to actuate or None)."""
    o = index.by_id[cand.object_id]
    if not cand.target:
        c = _mean(o.points)
        return (c if c is not None else o.centre), None
    p = o.parts[cand.target]
    label = label_words(p.node.label)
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
        axis = unit(np.asarray(j.axis, float))
        rel = p.points - np.asarray(j.origin, float)
        if j.type == "revolute":
            key = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        else:
            key = rel @ (open_sign(j) * axis)
        keep = key >= np.quantile(key, 0.9)
        return p.points[keep].mean(axis=0), p
    pt = _mean(p.points)
    return (pt if pt is not None else p.centre), (p if j is not None else None)


def joint_info(part: IndexedPart, point: np.ndarray, close: bool = False) -> dict[str, Any]:
    j = part.node.joint
    assert j is not None
    axis = unit(np.asarray(j.axis, float))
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
                            unit(sign * np.cross(axis, point - np.asarray(j.origin, float)))]
    out["direction_note"] = ("move the interaction point along 'direction' (joint value "
                             f"{'increasing' if sign > 0 else 'decreasing'})")
    return out


# Safety rules: (name, task words, check, reason). A check gets (index, answer candidates)
# and returns the object ids it flags with a detail per object.


def build_answer(index: SceneIndex, query: str, action: str, ranked: list[Candidate],
                 reasoner: str, provenance: dict[str, Any]) -> QueryAnswer:
    """Interaction point, joint and warnings for ranked candidates (any reasoner)."""
    point, mover = interaction(index, ranked[0])
    joint = joint_info(mover, point, close=action in ("close", "shut")) \
        if mover is not None and mover.node.joint is not None else None
    return QueryAnswer(query, action, ranked, [float(x) for x in point], joint,
                       safety_warnings(index, query, ranked), reasoner, provenance)
