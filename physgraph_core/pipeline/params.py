"""The method's own parameters (not a backend's): association, key frames, mass.

Defaults are the paper's (lambda = 0.3, delta_s = 0.25, N_v = 64, 3 key frames), except
the key frames' ``selection`` (see ``keyframes.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, get_type_hints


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


class KeyframeSelection(str, Enum):
    """How an object's key frames are chosen (``keyframes.py``). Members are named as the
    config spells them: OmegaConf matches an Enum value by its member's name."""

    coverage = "coverage"  # the largest mask, then the views adding the most unseen surface
    largest = "largest"  # the paper's largest masks


class MassModel(str, Enum):
    """Which mass model applies (``material_field.py``); named as the config spells it."""

    auto = "auto"  # shells (the reasoner gives a wall thickness) by surface, else voxels
    voxel = "voxel"  # always the paper's occupied voxel volume


KEYFRAME_SELECTIONS = tuple(e.value for e in KeyframeSelection)
MASS_MODELS = tuple(e.value for e in MassModel)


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
    selection: KeyframeSelection = KeyframeSelection.coverage
    coverage_voxel_m: float = 0.05  # voxel size the coverage counts surface in


@dataclass
class MassParams:
    n_voxels: int = 64  # N_v: voxels sampled inside each object's AABB
    knn: int = 8  # neighbours searched when propagating materials to hidden Gaussians
    visibility_tolerance: float = 0.03  # metres: depth test margin for visibility
    # auto: shell mass when the reasoner gives a wall thickness, else voxel mass;
    # voxel: always the paper's occupied voxel volume
    model: MassModel = MassModel.auto
    surface_cell_m: float = 0.02  # grid cell on which the seen surface area is measured
    thickness_range: tuple[float, float] = (0.5, 1.5)  # wall thickness uncertainty (factors)


@dataclass
class PipelineParams:
    association: AssociationParams = field(default_factory=AssociationParams)
    keyframes: KeyframeParams = field(default_factory=KeyframeParams)
    mass: MassParams = field(default_factory=MassParams)
    seed: int = 0


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _between(lo: float, hi: float, lo_open: bool = False) -> tuple[str, object]:
    left = "(" if lo_open else "["
    return (f"in {left}{_num(lo)}, {_num(hi)}]",
            lambda v: (lo < v if lo_open else lo <= v) and v <= hi)


def _at_least(lo: float, strict: bool = False) -> tuple[str, object]:
    return ((f"> {_num(lo)}", lambda v: v > lo) if strict
            else (f">= {_num(lo)}", lambda v: v >= lo))


# each parameter's valid range, by dotted key under ``pipeline``
RANGES: dict[str, tuple[str, object]] = {
    "association.lambda_geo": _between(0.0, 1.0),  # a weight of the two similarity terms
    "association.delta_s": _between(0.0, 1.0),
    "association.box_margin": _at_least(0.0),
    "association.min_points": _at_least(1),
    "association.min_detections": _at_least(1),
    "association.merge_overlap": _between(0.0, 1.0),
    "association.merge_cosine": _between(-1.0, 1.0),
    "association.index_cell_m": _at_least(0.0, strict=True),
    "association.pose_jump_m": _at_least(0.0, strict=True),
    "association.pose_jump_deg": _between(0.0, 180.0, lo_open=True),
    "keyframes.count": _at_least(1),
    "keyframes.min_score": _between(0.0, 1.0),
    "keyframes.min_view_change_m": _at_least(0.0),
    "keyframes.min_view_change_deg": _between(0.0, 180.0),
    "keyframes.candidates": _at_least(1),
    "keyframes.coverage_voxel_m": _at_least(0.0, strict=True),
    "mass.n_voxels": _between(1, 1_000_000),  # memory grows with it
    "mass.knn": _between(1, 1000),
    "mass.visibility_tolerance": _at_least(0.0),
    "mass.surface_cell_m": _at_least(0.0, strict=True),
    "seed": _between(0, 2**32 - 1),
}


def check_params(params: PipelineParams) -> None:
    """Every method parameter within its range, else a ``ConfigError`` naming the key: a
    value out of range silently changes results (``n_voxels=0`` doubled masses)."""
    from ..errors import ConfigError

    for key, (what, ok) in RANGES.items():
        node: object = params
        for part in key.split("."):
            node = getattr(node, part)
        if not ok(node):  # type: ignore[operator]
            raise ConfigError(f"pipeline.{key} must be {what}, got {node!r}")
    kf = params.keyframes
    if kf.candidates < kf.count:
        raise ConfigError(f"pipeline.keyframes.candidates ({kf.candidates}) must be >= "
                          f"pipeline.keyframes.count ({kf.count})")
    lo, hi = params.mass.thickness_range
    if not 0 < lo <= 1 <= hi:
        raise ConfigError("pipeline.mass.thickness_range must be [low, high] with "
                          f"0 < low <= 1 <= high, got {[lo, hi]}")
    # the string choices are Enums: Hydra refuses another value when it composes the
    # config (the ``pipeline_schema`` ConfigStore node); a params object built in Python
    # is checked here
    if params.keyframes.selection not in KEYFRAME_SELECTIONS:
        raise ConfigError(f"pipeline.keyframes.selection must be one of "
                          f"{list(KEYFRAME_SELECTIONS)}, got {params.keyframes.selection!r}")
    if params.mass.model not in MASS_MODELS:
        raise ConfigError(f"pipeline.mass.model must be one of {list(MASS_MODELS)}, "
                          f"got {params.mass.model!r}")


def unknown_key(node: Any, cls: type = PipelineParams, prefix: str = "pipeline") -> str | None:
    """The first key of a config ``node`` that ``cls`` (a params dataclass, nested) has no
    field for: Hydra's ``+pipeline.bogus=1`` adds one even to a schema node, and a key no
    code reads must be refused, not ignored."""
    types = get_type_hints(cls)  # the annotations resolved (this module defers them)
    for key in node.keys():
        if str(key) not in types:
            return f"{prefix}.{key}"
        sub, value = types[str(key)], node[key]
        if dataclasses.is_dataclass(sub) and hasattr(value, "keys"):
            found = unknown_key(value, sub, f"{prefix}.{key}")
            if found:
                return found
    return None


def store_schema() -> None:
    """``PipelineParams`` as Hydra's ``pipeline_schema`` (``conf/config.yaml`` lists it
    first), so Hydra checks every ``pipeline.*`` key's type and Enum value when it
    composes a run; ``check_params`` then checks the ranges."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="pipeline_schema", node=PipelineParams,
                                 package="pipeline")
