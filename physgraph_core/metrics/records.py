"""Per-object and per-joint records of one scene: the evidence behind the pooled figures.

Why: a pooled figure (objects R3, joint-type accuracy, false joints per scene) says how
much is wrong, not what. These records say it object by object, joint by joint, so a
closing note can name the failure (a fridge called a table, a drawer axis 90 deg off, a
hinge on a wall) from a dump rather than a guess. ``physgraph bench`` keeps them per scene
(``scenes[].records``) and ``scripts/reasoning_dev.py`` prints them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..pipeline.articulation import axis_angle
from ..point_sets import PointSets
from ..types import ObjectNode
from .articulation import joint_pairs
from .objects import OBJECT_IOU_MIN, match_objects
from .parts import PART_OVERLAP_RADIUS_M, overlap_fraction

Pairs = list[tuple[ObjectNode, ObjectNode]]


def object_pairs(pred: list[ObjectNode], gt: list[ObjectNode]) -> Pairs:
    """(predicted, ground-truth) object pairs, matched as the object metrics match them."""
    return [(pred[m.pred], gt[m.gt]) for m in match_objects(pred, gt, OBJECT_IOU_MIN)]


def object_records(scene: str, gt: list[ObjectNode], pairs: Pairs) -> list[dict[str, Any]]:
    """One record per ground-truth object: its label, the matched object's label (None:
    missed) and their box IoU."""
    matched = {id(g): p for p, g in pairs}
    out = []
    for g in gt:
        p = matched.get(id(g))
        out.append({"scene": scene, "gt": g.id, "gt_label": g.label,
                    "pred": None if p is None else p.id,
                    "pred_label": None if p is None else p.label,
                    "iou": None if p is None else float(p.aabb.iou(g.aabb))})
    return out


def joint_records(scene: str, pairs: Pairs, gt_points: PointSets | None,
                  pred_points: PointSets | None = None) -> list[dict[str, Any]]:
    """One record per GT joint of a matched object: matched part, types, angle, cost."""
    out = []
    for po, go in pairs:
        matches = {m.gt: m for m in joint_pairs(po, go, pred_points, gt_points)}
        parts = {p.id: p for p in po.parts}
        for g in go.parts:
            if g.joint is None:
                continue
            r: dict[str, Any] = {"scene": scene, "object": go.label, "gt": g.id,
                                 "gt_label": g.label, "gt_type": g.joint.type}
            m = matches.get(g.id)
            if m is not None:
                p = parts[m.pred]
                assert p.joint is not None
                a = np.asarray(p.joint.axis, float) / np.linalg.norm(p.joint.axis)
                b = np.asarray(g.joint.axis, float) / np.linalg.norm(g.joint.axis)
                r.update(pred=p.id, pred_label=p.label, pred_type=p.joint.type,
                         cost_m=m.cost_m, oe_deg=float(np.degrees(axis_angle(a, b))))
            out.append(r)
    return out


def false_joint_records(scene: str, pred: list[ObjectNode], pairs: Pairs,
                        gt_points: PointSets | None, pred_points: PointSets | None = None
                        ) -> list[dict[str, Any]]:
    """One record per predicted joint that matches no GT joint (what lowers the paper's
    accuracy), with the GT part most of its points lie on (2 cm overlap)."""
    out = []
    for po in pred:
        go = next((g for p, g in pairs if p is po), None)
        got = (set() if go is None else
               {m.pred for m in joint_pairs(po, go, pred_points, gt_points)})
        trees = {} if go is None or gt_points is None else {
            g.id: cKDTree(gt_points.parts[g.id]) for g in go.parts if g.id in gt_points.parts}
        labels = {} if go is None else {g.id: g.label for g in go.parts}
        for p in po.parts:
            if p.joint is None or p.id in got:
                continue
            r: dict[str, Any] = {"scene": scene, "object": po.label, "pred": p.id,
                                 "pred_label": p.label, "pred_type": p.joint.type}
            pts = p.points
            if pred_points is not None and p.id in pred_points.parts:
                pts = pred_points.parts[p.id]
            if go is None:
                r["on"] = "no matched object"
            elif pts is not None and len(pts) and trees:
                pts = np.asarray(pts, float).reshape(-1, 3)
                share, gid = max((overlap_fraction(pts, t, PART_OVERLAP_RADIUS_M), gid)
                                 for gid, t in trees.items())
                r["on"] = f"{gid} {labels[gid]} ({share:.2f})"
            out.append(r)
    return out


def scene_records(scene: str, pred: list[ObjectNode], gt: list[ObjectNode],
                  gt_points: PointSets | None, pred_points: PointSets | None = None
                  ) -> dict[str, list[dict[str, Any]]]:
    """All three record lists of one scene (``objects``, ``joints``, ``false_joints``)."""
    pairs = object_pairs(pred, gt)
    return {"objects": object_records(scene, gt, pairs),
            "joints": joint_records(scene, pairs, gt_points, pred_points),
            "false_joints": false_joint_records(scene, pred, pairs, gt_points, pred_points)}


__all__ = ["false_joint_records", "joint_records", "object_pairs", "object_records",
           "scene_records"]
