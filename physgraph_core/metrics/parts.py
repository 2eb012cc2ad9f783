"""Where a part is, and which predicted part stands for which ground-truth part.

Parts are matched only inside a matched object pair, in two one-to-one Hungarian stages:
1. parts with points on both sides, by *point overlap*: the fraction of the predicted
   part's points that have a GT part point within ``PART_OVERLAP_RADIUS_M`` (2 cm; the
   spatial overlap ConceptGraphs associates by). A pair counts when it is >=
   ``PART_OVERLAP_MIN`` (0.5: most of the prediction lies on that GT part);
2. the parts left where at least one side has no points, by *location distance*: joint
   origins when both have joints, else point centroid or joint origin, whichever each
   has; a pair counts when the distance <= ``PART_MATCH_M`` (0.15 m).
Why not centroids for everything: a reconstruction sees a part's visible faces while GT
points may cover it all, so a drawer's observed front has its centroid nearer the GT
handle on that front than the GT drawer's own centroid. A part with neither points nor
a joint has no location and is never matched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from ..point_sets import PointSets
from ..types import ObjectNode, PartNode, SceneGraph

PART_OVERLAP_RADIUS_M = 0.02
PART_OVERLAP_MIN = 0.5
PART_MATCH_M = 0.15
_NO_PAIR = 1e9  # cost of a forbidden pair (the solver needs finite costs)


@dataclass(frozen=True)
class PartMatch:
    """A matched part pair (part ids), the stage that matched it and its score there."""

    pred: str
    gt: str
    by: str  # "point_overlap" (score: fraction) or "location" (score: metres)
    score: float


def part_points(part: PartNode, points: PointSets | None) -> np.ndarray | None:
    """The part's points: the point-set file's entry, else the in-memory points."""
    if points is not None and part.id in points.parts and len(points.parts[part.id]):
        return np.asarray(points.parts[part.id], dtype=np.float64)
    if part.points is not None and len(part.points):
        return np.asarray(part.points, dtype=np.float64).reshape(-1, 3)
    return None


def part_centroid(part: PartNode, points: PointSets | None) -> np.ndarray | None:
    """Mean of the part's points, else its joint origin, else None (not locatable)."""
    pts = part_points(part, points)
    if pts is not None:
        return pts.mean(axis=0)
    if part.joint is not None:
        return np.asarray(part.joint.origin, dtype=np.float64)
    return None


def overlap_fraction(pred: np.ndarray, gt_tree: cKDTree, radius: float) -> float:
    """Fraction of ``pred`` points with a GT point within ``radius``."""
    dist, _ = gt_tree.query(pred, k=1, distance_upper_bound=radius)
    return float(np.mean(np.isfinite(dist)))


def _location_distance(p: PartNode, g: PartNode, pred_points: PointSets | None,
                       gt_points: PointSets | None) -> float:
    """Origin distance when both have joints, else centroid-or-origin distance (m)."""
    if p.joint is not None and g.joint is not None:
        return float(np.linalg.norm(np.asarray(p.joint.origin) - np.asarray(g.joint.origin)))
    cp, cg = part_centroid(p, pred_points), part_centroid(g, gt_points)
    return float(np.linalg.norm(cp - cg)) if cp is not None and cg is not None else np.inf


def _assign(score: np.ndarray, keep: np.ndarray, maximise: bool) -> list[tuple[int, int]]:
    """Hungarian on ``score`` where ``keep``; the assigned pairs that are kept."""
    if score.size == 0 or not keep.any():
        return []
    cost = np.where(keep, -score if maximise else score, _NO_PAIR)
    rows, cols = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, cols) if keep[r, c]]


def match_parts(pred: ObjectNode, gt: ObjectNode, pred_points: PointSets | None,
                gt_points: PointSets | None, max_m: float = PART_MATCH_M,
                overlap_radius_m: float = PART_OVERLAP_RADIUS_M,
                overlap_min: float = PART_OVERLAP_MIN) -> list[PartMatch]:
    """The two-stage part matching of one object pair (see the module docstring)."""
    p_pts = [part_points(p, pred_points) for p in pred.parts]
    g_pts = [part_points(g, gt_points) for g in gt.parts]
    g_trees = [cKDTree(x) if x is not None else None for x in g_pts]
    overlap = np.zeros((len(p_pts), len(g_pts)))
    both = np.zeros_like(overlap, dtype=bool)
    for i, pp in enumerate(p_pts):
        for j, tree in enumerate(g_trees):
            if pp is not None and tree is not None:
                both[i, j] = True
                overlap[i, j] = overlap_fraction(pp, tree, overlap_radius_m)
    out = [PartMatch(pred.parts[i].id, gt.parts[j].id, "point_overlap", float(overlap[i, j]))
           for i, j in _assign(overlap, both & (overlap >= overlap_min), maximise=True)]
    used_p = {m.pred for m in out}
    used_g = {m.gt for m in out}
    rest_p = [i for i, p in enumerate(pred.parts) if p.id not in used_p]
    rest_g = [j for j, g in enumerate(gt.parts) if g.id not in used_g]
    dist = np.array([[np.inf if both[i, j] else
                      _location_distance(pred.parts[i], gt.parts[j], pred_points, gt_points)
                      for j in rest_g] for i in rest_p]).reshape(len(rest_p), len(rest_g))
    for r, c in _assign(dist, np.isfinite(dist) & (dist <= max_m), maximise=False):
        out.append(PartMatch(pred.parts[rest_p[r]].id, gt.parts[rest_g[c]].id, "location",
                             float(dist[r, c])))
    return out


def points_by_part(graph: SceneGraph, points: PointSets | None) -> dict[str, np.ndarray]:
    """Part id -> points: every entry of the point-set file, then in-memory part points."""
    out = {k: np.asarray(v, dtype=np.float64) for k, v in (points.parts if points else {}).items()}
    for obj in graph.objects:
        for part in obj.parts:
            if part.id not in out and (pts := part_points(part, None)) is not None:
                out[part.id] = pts
    return out
