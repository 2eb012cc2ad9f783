"""The conformance check of a ``Detector`` (``physgraph_core.testing``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..interfaces import Detector
from ..types import Detection, Frame
from .common import (
    backend_name,
    call_checked,
    check_frame_input,
    copy_frame,
    frame_unchanged,
    is_int,
    is_real,
    require,
)
from .synthetic import empty_frame, synthetic_frame


def _check_detections(dets: object, frame: Frame, where: str, box_tolerance: int) -> None:
    require(isinstance(dets, list), where,
            f"must return a list of Detection, got {type(dets).__name__}")
    assert isinstance(dets, list)
    H, W = frame.depth.shape
    for i, d in enumerate(dets):
        at = f"{where}: detection {i}"
        require(isinstance(d, Detection), at, f"is a {type(d).__name__}, not a Detection")
        require(isinstance(d.mask, np.ndarray), at,
                f"mask is a {type(d.mask).__name__}, not a numpy array")
        require(d.mask.shape == (H, W), at,
                f"mask has shape {d.mask.shape}, the frame is (H, W) = {(H, W)}")
        require(d.mask.dtype == np.bool_, at, f"mask dtype is {d.mask.dtype}, expected bool")
        require(d.mask.any(), at, "mask is empty (drop detections with no pixels)")
        require(isinstance(d.label, str) and d.label.strip() != "", at,
                f"label must be a non-empty str, got {d.label!r}")
        require(is_real(d.score) and math.isfinite(float(d.score)) and 0.0 <= d.score <= 1.0,
                at, f"score must be a finite number in [0, 1], got {d.score!r}")
        box = d.box
        require(isinstance(box, (tuple, list)) and len(box) == 4 and all(is_int(v) for v in box),
                at, f"box must be 4 ints (x0, y0, x1, y1), got {box!r}")
        x0, y0, x1, y1 = (int(v) for v in box)
        require(0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H, at,
                f"box {tuple(box)} is not a non-empty window of the {W}x{H} image")
        tight = Detection.box_of(d.mask)
        err = max(abs(a - b) for a, b in zip((x0, y0, x1, y1), tight))
        require(err <= box_tolerance, at,
                f"box {tuple(box)} does not match its mask, whose box is {tight} "
                f"(Detection.box_of(mask); tolerance {box_tolerance} px)")


def check_detector(detector: Detector, frame: Frame | None = None, *, min_detections: int = 0,
                   box_tolerance: int = 0) -> list[Detection]:
    """Check a ``Detector`` on ``frame`` (default: the synthetic cabinet frame).

    Asserts: a ``list[Detection]``; each mask a non-empty bool array of the frame's (H, W);
    ``box == Detection.box_of(mask)`` (within ``box_tolerance`` px); score a number in
    [0, 1]; label a non-empty str; the same detections on a second call (deterministic);
    the input frame unmodified; at least ``min_detections``; and a frame with no valid
    depth (all zeros, black image) answered without crashing. Returns the detections.
    """
    where = f"{backend_name(detector)}.detect"
    require(isinstance(detector, Detector), backend_name(detector), "is not a physgraph Detector")
    frame = synthetic_frame() if frame is None else frame
    check_frame_input(frame, where)
    pristine = copy_frame(frame)
    dets = call_checked(detector.detect, where, frame)
    _check_detections(dets, frame, where, box_tolerance)
    frame_unchanged(pristine, frame, where)
    require(len(dets) >= min_detections, where,
            f"found {len(dets)} detections on the frame, expected at least {min_detections}")
    again = call_checked(detector.detect, where, copy_frame(pristine))
    _check_detections(again, frame, where, box_tolerance)
    require(len(again) == len(dets), where,
            f"not deterministic: {len(dets)} detections, then {len(again)} on the same frame")
    for i, (a, b) in enumerate(zip(dets, again)):
        require(np.array_equal(a.mask, b.mask) and a.label == b.label
                and abs(float(a.score) - float(b.score)) <= 1e-6, where,
                f"not deterministic: detection {i} differs between two calls on the same frame")
    H, W = frame.depth.shape
    blank = empty_frame(W, H, index=frame.index)
    # The blank frame carries the same kinds of data as the real one (id images of zeros
    # where the frame has ground truth), so an oracle sees "nothing here", not "no GT".
    zeros = {f: np.zeros((H, W), np.int32) for f in ("gt_instances", "gt_parts")
             if getattr(frame, f) is not None}
    blank = dataclasses.replace(blank, intrinsics=frame.intrinsics, pose=frame.pose.copy(),
                                **zeros)
    empty = call_checked(detector.detect, f"{where} (frame with no valid depth)", blank)
    _check_detections(empty, blank, f"{where} (frame with no valid depth)", box_tolerance)
    return dets
