"""Figures comparing a predicted scene graph with ground truth (``metrics.json``).

Matching, stated so the numbers can be reproduced:
- objects: Hungarian assignment on 3D AABB IoU; a pair counts when IoU >= 0.1;
- articulated parts: within matched objects, Hungarian assignment on the distance from
  the predicted joint line to the ground-truth one (revolute) or between joint origins
  (prismatic); a pair counts when that distance < 0.5 m;
- joint-type accuracy is over all ground-truth articulated parts (unmatched ones count
  as wrong); hinge distance (revolute) is the minimum line-to-line distance; the
  orientation error is ``min angle(a, +-a_gt)``;
- mass (over matched objects) as NeRF2Physics: ADE, ALDE, APE and MnRE.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from .pipeline.articulation import axis_angle, line_distance
from .types import ObjectNode, PartNode, SceneGraph

OBJECT_IOU = 0.1
JOINT_MATCH_M = 0.5


def match_objects(pred: list[ObjectNode], gt: list[ObjectNode]) -> list[tuple[int, int, float]]:
    """(pred index, gt index, IoU) of the matched object pairs."""
    if not pred or not gt:
        return []
    iou = np.array([[p.aabb.iou(g.aabb) for g in gt] for p in pred])
    rows, cols = linear_sum_assignment(-iou)
    return [(int(r), int(c), float(iou[r, c])) for r, c in zip(rows, cols) if iou[r, c] >= OBJECT_IOU]


def _joint_cost(p: PartNode, g: PartNode) -> float:
    assert p.joint is not None and g.joint is not None
    if g.joint.type == "revolute" and p.joint.type == "revolute":
        return line_distance(p.joint.origin, p.joint.axis, g.joint.origin, g.joint.axis)
    return float(np.linalg.norm(p.joint.origin - g.joint.origin))


def articulation_metrics(pred: SceneGraph, gt: SceneGraph,
                         pairs: list[tuple[int, int, float]]) -> dict[str, Any]:
    n_gt = sum(1 for o in gt.objects for p in o.parts if p.joint is not None)
    n_pred = sum(1 for o in pred.objects for p in o.parts if p.joint is not None)
    correct, dists, angles = 0, [], []
    for pi, gi, _ in pairs:
        pp = [p for p in pred.objects[pi].parts if p.joint is not None]
        gp = [p for p in gt.objects[gi].parts if p.joint is not None]
        if not pp or not gp:
            continue
        cost = np.array([[_joint_cost(p, g) for g in gp] for p in pp])
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols):
            if cost[r, c] >= JOINT_MATCH_M:
                continue
            p, g = pp[r].joint, gp[c].joint
            assert p is not None and g is not None
            if p.type == g.type:
                correct += 1
            angles.append(np.degrees(axis_angle(p.axis, g.axis)))
            if p.type == g.type == "revolute":
                dists.append(line_distance(p.origin, p.axis, g.origin, g.axis))
    return {
        "n_articulated_pred": n_pred,
        "n_articulated_gt": n_gt,
        "joint_type_accuracy": correct / n_gt if n_gt else None,
        "hinge_min_distance_m": float(np.mean(dists)) if dists else None,
        "orientation_error_deg": float(np.mean(angles)) if angles else None,
    }


def mass_metrics(pred: list[float], gt: list[float]) -> dict[str, Any]:
    """ADE, ALDE, APE, MnRE over positive (prediction, truth) pairs."""
    p = np.asarray(pred, dtype=np.float64)
    g = np.asarray(gt, dtype=np.float64)
    ok = (p > 0) & (g > 0)
    p, g = p[ok], g[ok]
    if len(p) == 0:
        return {"mass_ade": None, "mass_alde": None, "mass_ape": None, "mass_mnre": None}
    return {
        "mass_ade": float(np.mean(np.abs(p - g))),
        "mass_alde": float(np.mean(np.abs(np.log(p) - np.log(g)))),
        "mass_ape": float(np.mean(np.abs(p - g) / g)),
        "mass_mnre": float(np.mean(np.minimum(p / g, g / p))),
    }


def evaluate(pred: SceneGraph, gt: SceneGraph) -> dict[str, Any]:
    pairs = match_objects(pred.objects, gt.objects)
    out: dict[str, Any] = {
        "n_objects_pred": len(pred.objects),
        "n_objects_gt": len(gt.objects),
        "n_objects_matched": len(pairs),
        "object_mean_iou": float(np.mean([iou for _, _, iou in pairs])) if pairs else 0.0,
        "matches": [{"pred": pred.objects[p].id, "gt": gt.objects[g].id, "iou": iou}
                    for p, g, iou in pairs],
    }
    out.update(articulation_metrics(pred, gt, pairs))
    out.update(mass_metrics([pred.objects[p].mass_kg for p, _, _ in pairs],
                            [gt.objects[g].mass_kg for _, g, _ in pairs]))
    return out
