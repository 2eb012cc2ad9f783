"""Articulation metrics (MultiScan protocol as the paper reports them).

Matching: inside each matched object pair, the articulated parts (parts with a joint)
are assigned one-to-one by Hungarian on a joint cost: the line-to-line distance of the
two joint axes when both are revolute, else the distance between joint origins; a pair
counts when the cost < ``JOINT_MATCH_M`` (0.5 m).
- Pred # / Total #: articulated parts predicted / in ground truth (whole scene);
- joint-type accuracy: matched pairs with the same type over *all* ground-truth
  articulated parts (an unmatched GT joint counts as wrong);
- minimum distance (MD), revolute pairs only (a prismatic origin is arbitrary): the
  minimum distance between the predicted and GT joint lines, mean over pairs (m);
- orientation error (OE), every matched pair: ``min angle(a, +-a_gt)``, mean (deg).
- with the GT's part visibility, the same accuracy over the observable GT joints only
  (``PartVisibility.observable``): a door the camera never saw is a miss no reasoning
  can mend, and this figure says how much of the gap that is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..pipeline.articulation import axis_angle, line_distance
from ..types import ObjectNode, PartNode

JOINT_MATCH_M = 0.5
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
class JointMatch:
    """A matched articulated part pair (part ids) and its joint cost (m)."""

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


def match_joints(pred: ObjectNode, gt: ObjectNode,
                 max_m: float = JOINT_MATCH_M) -> list[JointMatch]:
    """Hungarian on ``joint_cost`` between the articulated parts of one object pair."""
    pp = [p for p in pred.parts if p.joint is not None]
    gp = [g for g in gt.parts if g.joint is not None]
    if not pp or not gp:
        return []
    cost = np.array([[joint_cost(p, g) for g in gp] for p in pp])
    rows, cols = linear_sum_assignment(cost)
    return [JointMatch(pp[r].id, gp[c].id, float(cost[r, c]))
            for r, c in zip(rows, cols) if cost[r, c] < max_m]


def articulation_metrics(pred_objects: list[ObjectNode], gt_objects: list[ObjectNode],
                         pairs: list[tuple[ObjectNode, ObjectNode]],
                         max_m: float = JOINT_MATCH_M, observable: set[str] | None = None,
                         ) -> tuple[dict[str, Any], list[JointMatch]]:
    """The ``articulation`` section and the joint pairs it was computed on; with
    ``observable`` (GT part ids the frames show) also the counts over those."""
    n_gt = sum(1 for o in gt_objects for p in o.parts if p.joint is not None)
    n_pred = sum(1 for o in pred_objects for p in o.parts if p.joint is not None)
    correct, dists, angles = 0, [], []
    correct_seen = 0
    matches: list[JointMatch] = []
    for po, go in pairs:
        parts_p = {p.id: p for p in po.parts}
        parts_g = {g.id: g for g in go.parts}
        for m in match_joints(po, go, max_m):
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
                "joint_type_accuracy_observable": correct_seen / n_seen if n_seen else None}
    return {
        "n_pred": n_pred,
        "n_gt": n_gt,
        "n_matched": len(matches),
        "n_type_correct": correct,
        "n_revolute_pairs": len(dists),
        "joint_type_accuracy": correct / n_gt if n_gt else None,
        "hinge_min_distance_m": float(np.mean(dists)) if dists else None,
        "orientation_error_deg": float(np.mean(angles)) if angles else None,
        **seen,
    }, matches
