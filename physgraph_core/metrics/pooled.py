"""Suite-level metrics: one table over many scenes, every GT item counted once.

Why: a paper table is pooled over a benchmark's scenes, not averaged per scene (a scene
with 3 joints must not weigh as much as one with 30). ``physgraph bench`` and a
dataset-level ``physgraph run`` (``dataset=suite``) pool the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

SECTIONS = ("objects", "segmentation", "articulation", "mass", "scene_graph", "affordance")


def _weighted(rows: list[dict[str, Any]], key: str, weight: str) -> float | None:
    pairs = [(r[key], r[weight]) for r in rows if r.get(key) is not None and r.get(weight)]
    total = sum(w for _, w in pairs)
    return sum(v * w for v, w in pairs) / total if total else None


def pooled_articulation(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The suite's articulation table: every joint of every scene counts once (type
    accuracy over all predicted joints, recall over all GT joints; MD over all revolute
    pairs; OE over all matched pairs)."""
    n_gt = sum(r["n_gt"] for r in rows)
    n_pred = sum(r["n_pred"] for r in rows)
    correct = sum(r.get("n_type_correct", 0) for r in rows)
    return {
        "n_pred": n_pred, "n_gt": n_gt,
        "n_matched": sum(r["n_matched"] for r in rows),
        "n_type_correct": correct,
        "joint_type_accuracy": correct / n_pred if n_pred else None,
        "joint_type_recall": correct / n_gt if n_gt else None,
        "hinge_min_distance_m": _weighted(rows, "hinge_min_distance_m", "n_revolute_pairs"),
        "orientation_error_deg": _weighted(rows, "orientation_error_deg", "n_matched"),
        **_pooled_observable(rows),
    }


def _pooled_observable(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Recall over the observable GT joints, when every scene has part visibility."""
    if not rows or any("n_gt_observable" not in r for r in rows):
        return {}
    n = sum(r["n_gt_observable"] for r in rows)
    correct = sum(r["n_type_correct_observable"] for r in rows)
    return {"n_gt_observable": n, "n_type_correct_observable": correct,
            "joint_type_recall_observable": correct / n if n else None}


def pooled_recall(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Scene-graph top-k recall over the suite: every GT node or edge counts once."""
    out: dict[str, Any] = {"top_k": sorted({int(k) for r in rows for k in r.get("top_k", [])})}
    for section in ("objects", "functional", "nodes", "edges", "triplets"):
        parts = [r[section] for r in rows if section in r]
        if not parts:
            continue
        ks = sorted({k for p in parts for k in p["recall"]}, key=int)
        n = sum(p["n_gt"] for p in parts)
        out[section] = {"n_gt": n, "recall": {
            k: (sum((p["recall"].get(k) or 0.0) * p["n_gt"] for p in parts) / n if n else None)
            for k in ks}}
    return out


def pooled_mass(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The suite's mass errors: per-scene means weighted by the objects evaluated."""
    out: dict[str, Any] = {k: _weighted(rows, k, "n_evaluated") for k in ("ade", "alde", "ape",
                                                                           "mnre")}
    out["n_evaluated"] = sum(r.get("n_evaluated", 0) for r in rows)
    parts = [r["parts"] for r in rows if "parts" in r]
    if parts:
        n = sum(p["n_evaluated"] for p in parts)
        within = sum(p["n_within_2x"] for p in parts)
        scored = [p for p in parts if p["alde"] is not None]
        weights = [p["n_evaluated"] - p["n_missing_pred"] for p in scored]
        out["parts"] = {
            "n_evaluated": n, "n_missing_pred": sum(p["n_missing_pred"] for p in parts),
            "n_within_2x": within, "within_2x": within / n if n else None,
            "alde": (float(np.average([p["alde"] for p in scored], weights=weights))
                     if scored and sum(weights) > 0 else None)}
    return out


def pooled_objects(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Object matching over the suite: precision and recall from the summed counts."""
    n_pred, n_gt = sum(r["n_pred"] for r in rows), sum(r["n_gt"] for r in rows)
    matched = sum(r["n_matched"] for r in rows)
    return {"n_pred": n_pred, "n_gt": n_gt, "n_matched": matched,
            "precision": matched / n_pred if n_pred else None,
            "recall": matched / n_gt if n_gt else None,
            "mean_iou": _weighted(rows, "mean_iou", "n_matched")}


def pooled_segmentation(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Segmentation scores averaged over the scenes (each scene's classes differ)."""
    out: dict[str, Any] = {}
    for key in ("miou", "fmiou", "macc", "facc", "instance_mean_iou"):
        values = [r[key] for r in rows if r.get(key) is not None]
        out[key] = float(np.mean(values)) if values else None
    return out


def pooled_affordance(rows: list[dict[str, Any]]) -> dict[str, Any]:
    return {"n_queries": sum(r["n_queries"] for r in rows),
            "n_answered": sum(r.get("n_answered", 0) for r in rows),
            "success_rate": _weighted(rows, "success_rate", "n_queries"),
            "mean_iou": _weighted(rows, "mean_iou", "n_queries")}


POOLERS = {"objects": pooled_objects, "segmentation": pooled_segmentation,
           "articulation": pooled_articulation, "mass": pooled_mass,
           "scene_graph": pooled_recall, "affordance": pooled_affordance}


def pool_metrics(rows: Sequence[dict[str, Any]],
                 sections: Sequence[str] = SECTIONS) -> dict[str, Any]:
    """Per-scene ``metrics.json`` dicts -> one dict of the same sections, pooled."""
    out: dict[str, Any] = {}
    for section in sections:
        present = [r[section] for r in rows if isinstance(r.get(section), dict)]
        if present:
            out[section] = POOLERS[section](present)
    return out
