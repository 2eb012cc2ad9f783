"""Object matching: which predicted object stands for which ground-truth object.

Rule (kept from the first metrics module, used by every section that needs pairs):
one-to-one Hungarian assignment maximising the 3D axis-aligned bounding-box IoU; an
assigned pair counts as matched only when its IoU >= ``OBJECT_IOU_MIN`` (0.1). Labels
play no part in the matching; the scene-graph recall judges them afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..types import ObjectNode

OBJECT_IOU_MIN = 0.1


@dataclass(frozen=True)
class ObjectMatch:
    """One matched pair, by index into the predicted and ground-truth object lists."""

    pred: int
    gt: int
    iou: float


def match_objects(pred: list[ObjectNode], gt: list[ObjectNode],
                  iou_min: float = OBJECT_IOU_MIN) -> list[ObjectMatch]:
    """Hungarian on AABB IoU; pairs with IoU >= ``iou_min``, in ground-truth order."""
    if not pred or not gt:
        return []
    iou = np.array([[p.aabb.iou(g.aabb) for g in gt] for p in pred])
    rows, cols = linear_sum_assignment(-iou)
    pairs = [ObjectMatch(int(r), int(c), float(iou[r, c]))
             for r, c in zip(rows, cols) if iou[r, c] >= iou_min]
    return sorted(pairs, key=lambda m: m.gt)


def object_metrics(pred: list[ObjectNode], gt: list[ObjectNode],
                   pairs: list[ObjectMatch]) -> dict[str, Any]:
    """Counts, precision/recall of the matching and the mean IoU of matched pairs."""
    n = len(pairs)
    return {
        "n_pred": len(pred),
        "n_gt": len(gt),
        "n_matched": n,
        "precision": n / len(pred) if pred else None,
        "recall": n / len(gt) if gt else None,
        "mean_iou": float(np.mean([m.iou for m in pairs])) if pairs else None,
    }
