"""The paper's figures: a predicted scene graph scored against ground truth.

``evaluate`` returns the nested ``metrics.json`` dict; each section lives in its own
module, which states its definitions and the source it follows (``docs/metrics.md``
gathers them): ``objects`` (matching), ``segmentation`` (mIoU, fIoU, mAcc, fAcc,
instance IoU; only with both point sets), ``mass`` (ADE, ALDE, APE, MnRE; part masses within 2x),
``articulation`` (Pred #, joint accuracy, MD, OE), ``scene_graph`` (top-K recall),
``affordance`` (success rate; only with GT queries) and ``matching`` (the rules, their
thresholds and the matched pairs). Values are raw: fractions, metres, degrees, kilograms.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..point_sets import PointSets
from ..types import SceneGraph
from .affordance import AffordanceQuery, affordance_metrics
from .articulation import PartMatchRule, PartVisibility, articulation_metrics
from .files import GroundTruth, Prediction, load_ground_truth, load_prediction
from .labels import LabelSimilarity, lexical_similarity, normalise_label
from .mass import mass_metrics
from .objects import match_objects, object_metrics
from .parts import match_parts, points_by_part
from .rules import MetricParams, describe
from .scene_graph import DEFAULT_TOP_K, scene_graph_recall
from .segmentation import segmentation_metrics


def evaluate(pred: SceneGraph, gt: SceneGraph, pred_points: PointSets | None = None,
             gt_points: PointSets | None = None,
             pred_affordances: Mapping[str, Sequence[str]] | None = None,
             gt_affordances: Sequence[AffordanceQuery] | None = None,
             top_k: Sequence[int] = DEFAULT_TOP_K, *, params: MetricParams = MetricParams(),
             similarity: LabelSimilarity = lexical_similarity,
             gt_visibility: PartVisibility | None = None) -> dict[str, Any]:
    """Every metric section for one scene (see the module docstring for the sections).

    ``pred_affordances`` maps a query id to the answered part ids; a GT query without an
    answer fails. Raises ``ValueError`` when a GT query's parts have no points.
    ``gt_visibility`` adds the articulation figures over the observable GT joints.
    """
    pairs = match_objects(pred.objects, gt.objects, params.object_iou_min)
    obj_pairs = [(pred.objects[m.pred], gt.objects[m.gt]) for m in pairs]
    part_pairs = {g.id: match_parts(p, g, pred_points, gt_points, params.part_match_max_m,
                                    params.part_overlap_radius_m, params.part_overlap_min)
                  for p, g in obj_pairs}
    observable = None if gt_visibility is None else gt_visibility.observable(
        params.observable_min_share, params.observable_min_frames)
    articulation, joints = articulation_metrics(
        pred.objects, gt.objects, obj_pairs, pred_points, gt_points, observable,
        PartMatchRule(params.part_match_max_m, params.part_overlap_radius_m,
                      params.part_overlap_min))
    out: dict[str, Any] = {"objects": object_metrics(pred.objects, gt.objects, pairs)}
    if pred_points is not None and gt_points is not None:
        out["segmentation"] = segmentation_metrics(
            pred, gt, pred_points, gt_points, params.segmentation_max_distance_m,
            params.voxel_size_m)
    out["mass"] = mass_metrics(obj_pairs, part_pairs)
    out["articulation"] = articulation
    out["scene_graph"] = scene_graph_recall(pred, gt, [(m.pred, m.gt) for m in pairs],
                                            part_pairs, top_k, similarity)
    if gt_affordances is not None:
        gt_parts = points_by_part(gt, gt_points)
        for q in gt_affordances:
            if not any(len(gt_parts.get(i, ())) for i in q.part_ids):
                raise ValueError(f"affordance query {q.id!r}: its GT parts have no points")
        out["affordance"] = affordance_metrics(
            gt_affordances, pred_affordances, points_by_part(pred, pred_points), gt_parts,
            params.affordance_iou_min, params.voxel_size_m)
    out["matching"] = {
        "rules": describe(params, getattr(similarity, "__name__", type(similarity).__name__)),
        "objects": [{"pred": pred.objects[m.pred].id, "gt": gt.objects[m.gt].id, "iou": m.iou}
                    for m in pairs],
        "parts": [{"gt_object": gid, "pred": m.pred, "gt": m.gt, "by": m.by, "score": m.score}
                  for gid, ms in part_pairs.items() for m in ms],
        "joints": [{"pred": m.pred, "gt": m.gt, "cost_m": m.cost_m} for m in joints],
    }
    return out


def evaluate_loaded(prediction: Prediction, truth: GroundTruth,
                    top_k: Sequence[int] = DEFAULT_TOP_K, **kwargs: Any) -> dict[str, Any]:
    """``evaluate`` on what the loaders read."""
    return evaluate(prediction.graph, truth.graph, prediction.points, truth.points,
                    prediction.affordances, truth.affordances, top_k,
                    gt_visibility=truth.visibility, **kwargs)


def evaluate_run(run_dir: Path | str, scene_dir: Path | str,
                 top_k: Sequence[int] = DEFAULT_TOP_K, **kwargs: Any) -> dict[str, Any]:
    """Score RUN_DIR against SCENE_DIR's ground truth (the files ``physgraph eval`` reads)."""
    return evaluate_loaded(load_prediction(run_dir), load_ground_truth(scene_dir), top_k,
                           **kwargs)


def evaluate_job(graph: SceneGraph, truth: GroundTruth, run_dir: Path,
                 **kwargs: Any) -> dict[str, Any]:
    """Score an in-memory run against ground truth loaded before it ran
    (``load_ground_truth``), with whatever point and affordance files lie in ``run_dir``."""
    return evaluate_loaded(load_prediction(run_dir, graph), truth, **kwargs)


__all__ = [
    "AffordanceQuery", "GroundTruth", "LabelSimilarity", "MetricParams", "PartVisibility",
    "Prediction",
    "evaluate", "evaluate_job", "evaluate_loaded", "evaluate_run", "lexical_similarity",
    "load_ground_truth", "load_prediction", "normalise_label",
]
