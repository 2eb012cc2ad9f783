"""Every threshold the metrics use, in one place, so ``metrics.json`` can state them."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .affordance import AFFORDANCE_IOU_MIN
from .articulation import OBSERVABLE_MIN_FRAMES, OBSERVABLE_MIN_SHARE
from .objects import OBJECT_IOU_MIN
from .parts import PART_MATCH_M, PART_OVERLAP_MIN, PART_OVERLAP_RADIUS_M
from .segmentation import IGNORED_CLASSES, SEG_MAX_DISTANCE_M
from .voxels import DEFAULT_VOXEL_M


@dataclass(frozen=True)
class MetricParams:
    """Thresholds of the matching rules (defaults are the documented ones)."""

    object_iou_min: float = OBJECT_IOU_MIN
    part_overlap_radius_m: float = PART_OVERLAP_RADIUS_M
    part_overlap_min: float = PART_OVERLAP_MIN
    part_match_max_m: float = PART_MATCH_M
    segmentation_max_distance_m: float | None = SEG_MAX_DISTANCE_M
    voxel_size_m: float = DEFAULT_VOXEL_M
    affordance_iou_min: float = AFFORDANCE_IOU_MIN
    observable_min_share: float = OBSERVABLE_MIN_SHARE
    observable_min_frames: int = OBSERVABLE_MIN_FRAMES


def describe(params: MetricParams, similarity_name: str) -> dict[str, Any]:
    """The rules as ``metrics.json`` records them: thresholds plus one line per rule."""
    return {
        **asdict(params),
        "label_similarity": similarity_name,
        "objects": "Hungarian on 3D AABB IoU; a pair counts when IoU >= object_iou_min",
        "parts": ("inside matched objects; stage 1, parts with points on both sides: "
                  "Hungarian on the fraction of predicted points within "
                  "part_overlap_radius_m of the GT part, kept when >= part_overlap_min; "
                  "stage 2, the rest: Hungarian on joint-origin (both articulated) or "
                  "centroid/origin distance, kept when <= part_match_max_m"),
        "joints": ("inside matched objects, the parts with a joint matched as parts are, "
                   "among themselves"),
        "observable_joints": ("with gt/part_visibility.json: GT joints of parts shown in "
                              ">= observable_min_frames frames, in one of them over "
                              "observable_min_share of the image"),
        "segmentation": ("each GT point takes the label of its nearest predicted point; "
                         "farther than segmentation_max_distance_m or a non-GT label = "
                         f"unlabelled; ignored GT classes {sorted(IGNORED_CLASSES)}"),
        "top_k": ("GT label within the top K of the GT vocabulary by similarity to the "
                  "predicted label; ties count against; similarity <= 0 never recalls"),
        "affordance": "voxel IoU of answered vs GT part points >= affordance_iou_min",
    }
