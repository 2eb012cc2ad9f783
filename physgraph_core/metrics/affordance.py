"""Task-driven 3D affordance success, as the paper's Table (SceneFun3D protocol).

Each GT query names the GT part(s) that solve it; the method answers with predicted part
ids. The answer's region is the union of those predicted parts' points, the truth the
union of the GT parts' points; both are voxelised (``voxel_size_m``, 2 cm) and compared
by voxel IoU. A query succeeds when IoU >= ``AFFORDANCE_IOU_MIN`` (0.25, "at least 25%").
A query with no answer, an empty answer, or answered parts without points scores IoU 0
and fails. Success rate and mean IoU are over all GT queries.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .voxels import DEFAULT_VOXEL_M, voxel_iou

AFFORDANCE_IOU_MIN = 0.25


@dataclass(frozen=True)
class AffordanceQuery:
    """One GT query: the task text and the GT part ids that solve it."""

    id: str
    query: str
    part_ids: tuple[str, ...]
    object_id: str = ""
    action: str = ""


def _union(ids: Sequence[str], points: Mapping[str, np.ndarray]) -> np.ndarray:
    found = [points[i] for i in ids if i in points and len(points[i])]
    return np.concatenate(found) if found else np.zeros((0, 3))


def affordance_metrics(queries: Sequence[AffordanceQuery],
                       answers: Mapping[str, Sequence[str]] | None,
                       pred_part_points: Mapping[str, np.ndarray],
                       gt_part_points: Mapping[str, np.ndarray],
                       iou_min: float = AFFORDANCE_IOU_MIN,
                       voxel_size_m: float = DEFAULT_VOXEL_M) -> dict[str, Any]:
    """The ``affordance`` section: success rate, mean IoU and each query's outcome."""
    answers = answers or {}
    per_query = []
    for q in queries:
        ids = list(answers.get(q.id, []))
        iou = voxel_iou(_union(ids, pred_part_points), _union(q.part_ids, gt_part_points),
                        voxel_size_m) if ids else 0.0
        per_query.append({"query_id": q.id, "answered": q.id in answers, "part_ids": ids,
                          "iou": iou, "success": iou >= iou_min})
    n = len(per_query)
    return {
        "n_queries": n,
        "n_answered": sum(1 for r in per_query if r["answered"]),
        "success_rate": sum(r["success"] for r in per_query) / n if n else None,
        "mean_iou": float(np.mean([r["iou"] for r in per_query])) if n else None,
        "queries": per_query,
    }
