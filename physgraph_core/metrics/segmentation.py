"""3D semantic segmentation (mIoU, fIoU, mAcc, fAcc) and class-agnostic instance IoU.

Semantic, on the ground-truth points with a nearest-neighbour label transfer (HOV-SG's
``evaluate_sem_seg.py`` carries predicted labels onto the GT cloud; the metric formulas
are ConceptGraphs' ``utils/eval.py``, its class rules ``scripts/eval_replica_semseg.py``):
- GT points carry the normalised label of their GT object; classes are the distinct GT
  labels, less ``IGNORED_CLASSES`` ("other", dropped as ConceptGraphs' default
  ``n_exclude=1`` does);
- each GT point takes the label of its nearest predicted point (``cKDTree``). It counts
  as *unlabelled* (a miss for its class, no false positive for any class) when that
  nearest point is farther than ``max_distance_m`` (default 0.05 m; ConceptGraphs uses no
  limit, i.e. ``None``) or its label is not a GT class (ConceptGraphs cannot produce one:
  it argmaxes over the GT classes only);
- confusion matrix ``C[gt class, predicted class]`` with one extra "unlabelled" column;
  ``IoU_c = C_cc / (row_c + col_c - C_cc)``, ``recall_c = C_cc / row_c``;
  mIoU = mean IoU over the classes present in GT; fIoU (ConceptGraphs' ``fmiou``) =
  sum_c (row_c / N) IoU_c; mAcc = mean recall_c; fAcc = trace / N.
Instances: each GT and predicted object's points voxelised (``voxel_size_m``, 2 cm),
Hungarian on voxel IoU, mean over GT instances with unmatched ones scoring 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from ..point_sets import PointSets
from ..types import SceneGraph
from .labels import normalise_label
from .voxels import DEFAULT_VOXEL_M, voxel_iou_matrix

SEG_MAX_DISTANCE_M = 0.05
IGNORED_CLASSES = frozenset({"other"})
UNLABELLED = "<unlabelled>"


def labelled_points(graph: SceneGraph, points: PointSets) -> tuple[np.ndarray, list[str]]:
    """All object points of ``graph`` with each point's normalised object label."""
    xyz, labels = [], []
    for obj in graph.objects:
        pts = points.objects.get(obj.id)
        if pts is None or len(pts) == 0:
            continue
        xyz.append(np.asarray(pts, dtype=np.float64).reshape(-1, 3))
        labels.extend([normalise_label(obj.label)] * len(pts))
    return (np.concatenate(xyz) if xyz else np.zeros((0, 3))), labels


def confusion_matrix(gt_xyz: np.ndarray, gt_labels: list[str], pred_xyz: np.ndarray,
                     pred_labels: list[str], max_distance_m: float | None = SEG_MAX_DISTANCE_M,
                     ignored: frozenset[str] = IGNORED_CLASSES,
                     ) -> tuple[list[str], np.ndarray]:
    """Classes and the (C, C + 1) GT-point confusion matrix; last column = unlabelled.

    Labels are normalised here (``labels.normalise_label``), so callers may pass raw ones.
    """
    gt_labels = [normalise_label(x) for x in gt_labels]
    pred_labels = [normalise_label(x) for x in pred_labels]
    classes = sorted({x for x in gt_labels if x not in ignored})
    index = {c: i for i, c in enumerate(classes)}
    n_cls = len(classes)
    gt_ok = np.array([x in index for x in gt_labels], dtype=bool)
    rows = np.array([index[x] for x, ok in zip(gt_labels, gt_ok) if ok], dtype=np.int64)
    xyz = np.asarray(gt_xyz, dtype=np.float64).reshape(-1, 3)[gt_ok]
    cols = np.full(len(rows), n_cls, dtype=np.int64)
    if len(pred_xyz) and len(rows):
        pred_col = np.array([index.get(x, n_cls) for x in pred_labels], dtype=np.int64)
        bound = np.inf if max_distance_m is None else float(max_distance_m)
        dist, nn = cKDTree(np.asarray(pred_xyz, dtype=np.float64)).query(
            xyz, k=1, distance_upper_bound=bound)
        near = np.isfinite(dist) & (dist <= bound)
        cols[near] = pred_col[nn[near]]
    conf = np.bincount(rows * (n_cls + 1) + cols, minlength=n_cls * (n_cls + 1))
    return classes, conf.reshape(n_cls, n_cls + 1)


def scores_from_confusion(conf: np.ndarray) -> dict[str, Any]:
    """mIoU, fIoU, mAcc, fAcc and per-class IoU/recall of a (C, C + 1) confusion matrix."""
    n_cls = conf.shape[0]
    if n_cls == 0 or conf.sum() == 0:
        return {"miou": None, "fmiou": None, "macc": None, "facc": None,
                "iou": [], "recall": []}
    tp = np.diag(conf[:, :n_cls]).astype(np.float64)
    row = conf.sum(axis=1).astype(np.float64)  # GT points per class (incl. unlabelled)
    col = conf[:, :n_cls].sum(axis=0).astype(np.float64)  # points predicted as class
    union = row + col - tp
    iou = np.divide(tp, union, out=np.zeros(n_cls), where=union > 0)
    recall = np.divide(tp, row, out=np.zeros(n_cls), where=row > 0)
    present = row > 0
    return {
        "miou": float(iou[present].mean()),
        "fmiou": float((iou * row / row.sum()).sum()),
        "macc": float(recall[present].mean()),
        "facc": float(tp.sum() / row.sum()),
        "iou": iou.tolist(),
        "recall": recall.tolist(),
    }


def instance_iou(pred: SceneGraph, gt: SceneGraph, pred_points: PointSets,
                 gt_points: PointSets, voxel_size_m: float = DEFAULT_VOXEL_M) -> dict[str, Any]:
    """Class-agnostic instance IoU: Hungarian on voxel IoU, mean over GT instances."""
    gt_sets = [np.asarray(gt_points.objects[o.id]) for o in gt.objects
               if o.id in gt_points.objects]
    pred_sets = [np.asarray(pred_points.objects[o.id]) for o in pred.objects
                 if o.id in pred_points.objects]
    if not gt_sets:
        return {"instance_mean_iou": None, "n_instances_gt": 0,
                "n_instances_pred": len(pred_sets)}
    iou = voxel_iou_matrix(gt_sets, pred_sets, voxel_size_m)
    total = 0.0
    if pred_sets:
        rows, cols = linear_sum_assignment(-iou)
        total = float(iou[rows, cols].sum())
    return {"instance_mean_iou": total / len(gt_sets), "n_instances_gt": len(gt_sets),
            "n_instances_pred": len(pred_sets)}


def segmentation_metrics(pred: SceneGraph, gt: SceneGraph, pred_points: PointSets,
                         gt_points: PointSets,
                         max_distance_m: float | None = SEG_MAX_DISTANCE_M,
                         voxel_size_m: float = DEFAULT_VOXEL_M) -> dict[str, Any]:
    """The ``segmentation`` section: semantic scores, confusion matrix, instance IoU."""
    gt_xyz, gt_labels = labelled_points(gt, gt_points)
    pred_xyz, pred_labels = labelled_points(pred, pred_points)
    classes, conf = confusion_matrix(gt_xyz, gt_labels, pred_xyz, pred_labels, max_distance_m)
    out = scores_from_confusion(conf)
    out["classes"] = classes
    out["confusion"] = {"rows": "gt class", "columns": [*classes, UNLABELLED],
                        "counts": conf.tolist()}
    out["n_points_gt"] = int(conf.sum())
    out["n_points_pred"] = int(len(pred_xyz))
    out.update(instance_iou(pred, gt, pred_points, gt_points, voxel_size_m))
    return out
