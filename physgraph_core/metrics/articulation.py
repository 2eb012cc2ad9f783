"""Articulation metrics (MultiScan protocol as the paper reports them).

Matching: a joint is scored on the part it moves. Inside each matched object pair the
parts that have a joint are matched one-to-one as parts are (``parts.match_parts``:
point overlap, else location). MultiScan and OPD score motion the same way: predicted
movable parts matched to GT movable parts by their segmentation. (The first version
assigned the joints themselves by Hungarian on axis line distance. That cost is what MD
measures, so it lowered MD by construction, and it paired a knob's axis with a door's
hinge when the two skew lines passed near each other.)
- Pred # / Total #: articulated parts predicted / in ground truth (whole scene);
- joint-type accuracy: matched pairs with the same type over the *predicted* joints
  (Pred #): a joint on a part that is not articulated counts as wrong. This is the
  paper's figure; every row of its table is an integer over its Pred # (URDFormer
  55.33 % = 135/244, ours 96.04 % = 412/429) and none is one over its Total # (501);
- joint-type recall: the same count over the GT joints (an unmatched GT joint counts
  as wrong), what the precision-like figure above cannot show;
- minimum distance (MD), revolute pairs only (a prismatic origin is arbitrary): the
  minimum distance between the predicted and GT joint lines, mean over pairs (m);
- orientation error (OE), every matched pair: ``min angle(a, +-a_gt)``, mean (deg).
- with the GT's part visibility, the same recall over the observable GT joints only
  (``PartVisibility.observable``): a door the camera never saw is a miss no reasoning
  can mend, and this figure says how much of the gap that is.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..pipeline.articulation import axis_angle, line_distance
from ..point_sets import PointSets
from ..types import ObjectNode, PartNode
from .parts import PART_MATCH_M, PART_OVERLAP_MIN, PART_OVERLAP_RADIUS_M, match_parts

OBSERVABLE_MIN_SHARE = 0.001  # of the image: a part shown smaller in every frame is unseen
OBSERVABLE_MIN_FRAMES = 3  # ... as is one shown in fewer frames


@dataclass(frozen=True)
class PartVisibility:
    """How much of each GT part the frames show: part id -> (frames, largest pixel count)."""

    image_px: int
    parts: dict[str, tuple[int, int]]

    def observable(self, min_share: float = OBSERVABLE_MIN_SHARE,
                   min_frames: int = OBSERVABLE_MIN_FRAMES) -> set[str]:
        """Part ids shown in at least ``min_frames`` frames and, in one of them, over
        ``min_share`` of the image: what any perception could find."""
        return {pid for pid, (frames, px) in self.parts.items()
                if frames >= min_frames and px >= min_share * self.image_px}


def _unit(v: np.ndarray) -> np.ndarray:
    """Axes read from JSON need not be unit length; the line metrics assume they are."""
    return np.asarray(v, dtype=np.float64) / float(np.linalg.norm(v))


@dataclass(frozen=True)
class PartMatchRule:
    """The part-matching thresholds (``parts.match_parts``) the joints are matched by."""

    max_m: float = PART_MATCH_M
    overlap_radius_m: float = PART_OVERLAP_RADIUS_M
    overlap_min: float = PART_OVERLAP_MIN


@dataclass(frozen=True)
class JointMatch:
    """A matched part pair where both parts have a joint (part ids), and the joint's
    distance (m): axis line distance when both are revolute, else origin distance."""

    pred: str
    gt: str
    cost_m: float


def joint_cost(p: PartNode, g: PartNode) -> float:
    """Axis line distance (both revolute) or origin distance (otherwise), metres."""
    assert p.joint is not None and g.joint is not None
    if p.joint.type == g.joint.type == "revolute":
        return line_distance(p.joint.origin, _unit(p.joint.axis), g.joint.origin,
                             _unit(g.joint.axis))
    return float(np.linalg.norm(p.joint.origin - g.joint.origin))


def joint_pairs(pred: ObjectNode, gt: ObjectNode, pred_points: PointSets | None,
                gt_points: PointSets | None, rule: PartMatchRule = PartMatchRule()
                ) -> list[JointMatch]:
    """The articulated parts of one object pair, matched as parts are
    (``parts.match_parts``) but among the parts with a joint only: a fixed fragment of a
    drawer's front cannot take the drawer's match."""
    pp = {p.id: p for p in pred.parts if p.joint is not None}
    gp = {g.id: g for g in gt.parts if g.joint is not None}
    if not pp or not gp:
        return []
    ms = match_parts(replace(pred, parts=list(pp.values())), replace(gt, parts=list(gp.values())),
                     pred_points, gt_points, rule.max_m, rule.overlap_radius_m, rule.overlap_min)
    return [JointMatch(m.pred, m.gt, joint_cost(pp[m.pred], gp[m.gt])) for m in ms]


def articulation_metrics(pred_objects: list[ObjectNode], gt_objects: list[ObjectNode],
                         pairs: list[tuple[ObjectNode, ObjectNode]],
                         pred_points: PointSets | None = None,
                         gt_points: PointSets | None = None,
                         observable: set[str] | None = None,
                         rule: PartMatchRule = PartMatchRule(),
                         ) -> tuple[dict[str, Any], list[JointMatch]]:
    """The ``articulation`` section and the joint pairs it was computed on; with
    ``observable`` (GT part ids the frames show) also the recall over those."""
    n_gt = sum(1 for o in gt_objects for p in o.parts if p.joint is not None)
    n_pred = sum(1 for o in pred_objects for p in o.parts if p.joint is not None)
    correct, dists, angles = 0, [], []
    correct_seen = 0
    matches: list[JointMatch] = []
    for po, go in pairs:
        parts_p = {p.id: p for p in po.parts}
        parts_g = {g.id: g for g in go.parts}
        for m in joint_pairs(po, go, pred_points, gt_points, rule):
            p, g = parts_p[m.pred].joint, parts_g[m.gt].joint
            assert p is not None and g is not None
            matches.append(m)
            correct += int(p.type == g.type)
            correct_seen += int(p.type == g.type and observable is not None
                                and m.gt in observable)
            angles.append(float(np.degrees(axis_angle(_unit(p.axis), _unit(g.axis)))))
            if p.type == g.type == "revolute":
                dists.append(line_distance(p.origin, _unit(p.axis), g.origin, _unit(g.axis)))
    seen: dict[str, Any] = {}
    if observable is not None:
        n_seen = sum(1 for o in gt_objects for p in o.parts
                     if p.joint is not None and p.id in observable)
        seen = {"n_gt_observable": n_seen, "n_type_correct_observable": correct_seen,
                "joint_type_recall_observable": correct_seen / n_seen if n_seen else None}
    return {
        "n_pred": n_pred,
        "n_gt": n_gt,
        "n_matched": len(matches),
        "n_type_correct": correct,
        "n_revolute_pairs": len(dists),
        "joint_type_accuracy": correct / n_pred if n_pred else None,
        "joint_type_recall": correct / n_gt if n_gt else None,
        "hinge_min_distance_m": float(np.mean(dists)) if dists else None,
        "orientation_error_deg": float(np.mean(angles)) if angles else None,
        **seen,
    }, matches
