"""The method's own parameters (not a backend's): association, key frames, mass.

Defaults are the paper's (lambda = 0.3, delta_s = 0.25, N_v = 64, 3 key frames), except
the key frames' ``selection`` (see ``keyframes.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class AssociationParams:
    lambda_geo: float = 0.3  # weight of the geometric term S_geo (paper's lambda)
    delta_s: float = 0.25  # similarity threshold below which a new object starts
    box_margin: float = 0.01  # metres added around boxes for S_geo (flat patches)
    min_points: int = 30  # detections lifting to fewer valid points are dropped (counted)
    min_detections: int = 2  # objects seen fewer times are removed as noise
    merge_overlap: float = 0.7  # post-merge: AABB overlap ratio of the smaller object ...
    merge_cosine: float = 0.8  # ... and feature cosine above which duplicates merge
    index_cell_m: float = 0.5  # grid cell of the spatial index over object boxes (metres)
    pose_jump_m: float = 1.0  # camera steps larger than this between frames are counted ...
    pose_jump_deg: float = 45.0  # ... as are turns larger than this (perception.pose_jumps)


KEYFRAME_SELECTIONS = ("coverage", "largest")


@dataclass
class KeyframeParams:
    count: int = 3  # key frames per object
    min_score: float = 0.5  # detections below this confidence are never key frames
    # two key frames of one object come from views at least this different: the camera
    # moved >= min_view_change_m or turned >= min_view_change_deg (0 and 0: off)
    min_view_change_m: float = 0.25
    min_view_change_deg: float = 15.0
    # the largest-mask views kept per object while streaming, to choose ``count`` from
    # (at least ``count``); with no frame lookup the builder keeps their frames in memory
    candidates: int = 10
    # largest: the paper's largest masks; coverage: the largest, then the views that
    # add the most unseen surface (keyframes.py)
    selection: str = "coverage"
    coverage_voxel_m: float = 0.05  # voxel size the coverage counts surface in


MASS_MODELS = ("auto", "voxel")


@dataclass
class MassParams:
    n_voxels: int = 64  # N_v: voxels sampled inside each object's AABB
    knn: int = 8  # neighbours searched when propagating materials to hidden Gaussians
    visibility_tolerance: float = 0.03  # metres: depth test margin for visibility
    model: str = "auto"  # "auto": shell mass when the reasoner gives a wall thickness, else
    #                      voxel mass; "voxel": always the paper's occupied voxel volume
    surface_cell_m: float = 0.02  # grid cell on which the seen surface area is measured
    thickness_range: tuple[float, float] = (0.5, 1.5)  # wall thickness uncertainty (factors)


@dataclass
class PipelineParams:
    association: AssociationParams = field(default_factory=AssociationParams)
    keyframes: KeyframeParams = field(default_factory=KeyframeParams)
    mass: MassParams = field(default_factory=MassParams)
    seed: int = 0
