"""The conformance check of a ``DataSource`` (``physgraph_core.testing``)."""

from __future__ import annotations

import math

import numpy as np

from ..geometry import check_rigid
from ..interfaces import DataSource
from ..types import Frame, Intrinsics, SceneGraph
from .common import backend_name, call_checked, is_int, is_real, require, shape_of


def _check_intrinsics(K: object, where: str) -> Intrinsics:
    require(isinstance(K, Intrinsics), where, f"must be an Intrinsics, got {type(K).__name__}")
    assert isinstance(K, Intrinsics)
    require(is_int(K.width) and is_int(K.height) and K.width > 0 and K.height > 0, where,
            f"width and height must be positive ints, got {K.width!r}x{K.height!r}")
    for f in ("fx", "fy"):
        v = getattr(K, f)
        require(is_real(v) and math.isfinite(v) and v > 0, where, f"{f} must be > 0, got {v!r}")
    for f in ("cx", "cy"):
        v = getattr(K, f)
        require(is_real(v) and math.isfinite(v), where, f"{f} must be finite, got {v!r}")
    return K


def _check_frame(frame: object, i: int, K: Intrinsics, where: str, max_depth: float) -> Frame:
    at = f"{where}({i})"
    require(isinstance(frame, Frame), at, f"must return a Frame, got {type(frame).__name__}")
    assert isinstance(frame, Frame)
    H, W = K.height, K.width
    require(is_int(frame.index) and frame.index == i, at, f"index is {frame.index!r}, not {i}")
    require(frame.intrinsics == K, at,
            f"intrinsics {frame.intrinsics} differ from the source's {K}")
    rgb, depth = frame.rgb, frame.depth
    require(isinstance(rgb, np.ndarray) and rgb.shape == (H, W, 3), at,
            f"rgb has shape {shape_of(rgb)}, expected (H, W, 3) = {(H, W, 3)}")
    require(rgb.dtype == np.uint8, at, f"rgb dtype is {rgb.dtype}, expected uint8")
    require(isinstance(depth, np.ndarray) and depth.shape == (H, W), at,
            f"depth has shape {shape_of(depth)}, expected (H, W) = {(H, W)}")
    require(depth.dtype == np.float32, at,
            f"depth dtype is {depth.dtype}, expected float32 metres")
    require(bool(np.all(np.isfinite(depth))), at, "depth has NaN or inf (use 0 for invalid)")
    require(float(depth.min()) >= 0.0, at, f"depth has negative values ({depth.min():.4g})")
    valid = depth > 0
    require(valid.any(), at, "depth has no valid (> 0) pixel")
    med = float(np.median(depth[valid]))
    require(med <= max_depth, at,
            f"median depth is {med:.4g}, not plausible metres (> {max_depth}): is the depth "
            "scale applied (e.g. millimetres / 1000)?")
    pose = np.asarray(frame.pose)
    reason = check_rigid(pose)
    require(reason is None, at, f"pose is not a rigid camera-to-world transform: {reason}")
    for f in ("gt_instances", "gt_parts"):
        ids = getattr(frame, f)
        if ids is not None:
            require(isinstance(ids, np.ndarray) and ids.shape == (H, W)
                    and np.issubdtype(ids.dtype, np.integer), at,
                    f"{f} must be None or an integer (H, W) array, got {shape_of(ids)} "
                    f"{getattr(ids, 'dtype', '')}")
    return frame


def check_dataset(source: DataSource, *, max_frames: int = 3, max_depth: float = 100.0,
                  max_iterate: int = 100) -> list[Frame]:
    """Check a ``DataSource``: its intrinsics, length and a few frames.

    Asserts: ``intrinsics`` valid (positive size and focal lengths); ``len > 0``; frames
    0, 1, ... (``max_frames`` of them) and the last: ``Frame`` with ``index == i``, the
    source's intrinsics, rgb uint8 (H, W, 3), depth float32 (H, W) finite metres >= 0
    with some valid pixels and a plausible median (<= ``max_depth``), a rigid pose
    (``geometry.check_rigid``), ground-truth id maps None or integer (H, W); iteration
    starts with frame 0 and, for sources of at most ``max_iterate`` frames, yields
    ``len`` frames; the same frame twice is the same data;
    ``ground_truth()`` None or a ``SceneGraph``. Returns the frames checked.
    """
    name = backend_name(source)
    require(isinstance(source, DataSource), name, "is not a physgraph DataSource")
    K = _check_intrinsics(call_checked(lambda: source.intrinsics, f"{name}.intrinsics"),
                          f"{name}.intrinsics")
    n = call_checked(len, f"len({name})", source)
    require(is_int(n) and n > 0, f"len({name})", f"must be a positive int, got {n!r}")
    where = f"{name}.frame"
    ids = sorted(set(list(range(min(n, max_frames))) + [n - 1]))
    frames = [_check_frame(call_checked(source.frame, f"{where}({i})", i), i, K, where, max_depth)
              for i in ids]
    again = call_checked(source.frame, f"{where}(0)", 0)
    require(np.array_equal(again.rgb, frames[0].rgb)
            and np.array_equal(again.depth, frames[0].depth)
            and np.array_equal(again.pose, frames[0].pose), f"{where}(0)",
            "two loads of the same frame differ")
    it = iter(source)
    first = call_checked(next, f"iter({name})", it)
    _check_frame(first, 0, K, f"iter({name}) ->", max_depth)
    if n <= max_iterate:
        count = 1 + sum(1 for _ in it)
        require(count == n, f"iter({name})", f"yielded {count} frames, len() says {n}")
    gt = call_checked(source.ground_truth, f"{name}.ground_truth")
    require(gt is None or isinstance(gt, SceneGraph), f"{name}.ground_truth",
            f"must return None or a SceneGraph, got {type(gt).__name__}")
    return frames
