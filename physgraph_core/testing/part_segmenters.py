"""The conformance check of a ``PartSegmenter`` (``physgraph_core.testing``)."""

from __future__ import annotations


import numpy as np

from ..interfaces import PartSegmenter
from ..types import Frame
from .common import (
    backend_name,
    call_checked,
    check_frame_input,
    copy_frame,
    frame_unchanged,
    require,
)
from .synthetic import synthetic_detections, synthetic_frame


def _check_part_masks(parts: object, object_mask: np.ndarray, where: str) -> list[np.ndarray]:
    require(isinstance(parts, list), where,
            f"must return a list of masks, got {type(parts).__name__}")
    assert isinstance(parts, list)
    covered = np.zeros(object_mask.shape, np.int32)
    for i, m in enumerate(parts):
        at = f"{where}: part {i}"
        require(isinstance(m, np.ndarray), at, f"is a {type(m).__name__}, not a numpy array")
        require(m.shape == object_mask.shape, at,
                f"has shape {m.shape}, the object mask has {object_mask.shape}")
        require(m.dtype == np.bool_, at, f"dtype is {m.dtype}, expected bool")
        require(m.any(), at, "is empty (drop parts with no pixels)")
        outside = int((m & ~object_mask).sum())
        require(outside == 0, at, f"has {outside} pixels outside the object mask")
        covered += m
    overlap = int((covered > 1).sum())
    require(overlap == 0, where, f"part masks overlap on {overlap} pixels (must be disjoint)")
    return parts


def check_part_segmenter(segmenter: PartSegmenter, frame: Frame | None = None,
                         object_mask: np.ndarray | None = None, *,
                         min_parts: int = 0) -> list[np.ndarray]:
    """Check a ``PartSegmenter`` on one object mask (default: the synthetic cabinet's).

    Asserts: a list of bool masks of the frame's shape, each non-empty, inside the object
    mask and pairwise disjoint; at least ``min_parts``; deterministic; the inputs
    unmodified; an empty object mask answered with no parts. Returns the part masks.
    """
    where = f"{backend_name(segmenter)}.segment"
    require(isinstance(segmenter, PartSegmenter), backend_name(segmenter),
            "is not a physgraph PartSegmenter")
    frame = synthetic_frame() if frame is None else frame
    check_frame_input(frame, where)
    if object_mask is None:
        object_mask = synthetic_detections(frame)[0].mask
    object_mask = np.asarray(object_mask, dtype=bool)
    pristine, mask_copy = copy_frame(frame), object_mask.copy()
    parts = _check_part_masks(call_checked(segmenter.segment, where, frame, object_mask),
                              object_mask, where)
    frame_unchanged(pristine, frame, where)
    require(np.array_equal(mask_copy, object_mask), where, "modified its input object mask")
    require(len(parts) >= min_parts, where,
            f"found {len(parts)} parts, expected at least {min_parts}")
    again = call_checked(segmenter.segment, where, copy_frame(pristine), mask_copy.copy())
    require(isinstance(again, list) and len(again) == len(parts)
            and all(np.array_equal(a, b) for a, b in zip(parts, again)), where,
            "not deterministic: two calls on the same input differ")
    none = np.zeros_like(object_mask)
    empty = _check_part_masks(call_checked(segmenter.segment, f"{where} (empty object mask)", frame,
                                           none), none, f"{where} (empty object mask)")
    require(len(empty) == 0, f"{where} (empty object mask)",
            f"returned {len(empty)} parts for an empty object mask")
    return parts
