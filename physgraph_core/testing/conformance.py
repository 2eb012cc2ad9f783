"""Contract checks for PhysGraph backends: run them from any plugin's tests.

Each ``check_*`` function exercises one backend through the interface the pipeline uses
(``physgraph_core.interfaces``) and raises ``AssertionError`` naming the backend, the call
and what is wrong when the backend breaks the contract. They need no data: the inputs
default to the synthetic cabinet scene of ``physgraph_core.testing.synthetic``.

::

    from physgraph_core.registry import load_registry
    from physgraph_core.testing import check_plugin, parametrize_plugins

    @parametrize_plugins(package="my-physgraph-plugin")
    def test_conformance(kind, name, tmp_path):
        check_plugin(load_registry(), kind, name, tmp_dir=tmp_path)

The checks raise explicitly (never with ``assert``), so they also work under
``python -O``. A check returns what it computed (detections, features, ...) so a test can
go on to check behaviour.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..geometry import backproject, check_rigid
from ..interfaces import (
    DataSource,
    Detector,
    Embedder,
    Exporter,
    MapBackend,
    PartSegmenter,
    Reasoner,
    SceneCollection,
    Render,
)
from ..types import (
    AABB,
    Detection,
    Frame,
    Gaussians,
    Intrinsics,
    Material,
    PartAnswer,
    ReasoningView,
    RelationQuery,
    SceneGraph,
    ViewAnswer,
)
from .synthetic import (
    empty_frame,
    synthetic_detections,
    synthetic_feature,
    synthetic_frame,
    synthetic_graph,
    synthetic_relation_query,
    synthetic_view,
)

__all__ = [
    "MOTIONS",
    "check_dataset",
    "check_detector",
    "check_embedder",
    "check_exporter",
    "check_gaussians",
    "check_map_backend",
    "check_part_segmenter",
    "check_plugin",
    "check_reasoner",
    "check_render",
    "installed_plugins",
    "parametrize_plugins",
]

MOTIONS = ("revolute", "prismatic", "fixed")
_UNIT_ATOL = 1e-3  # |norm - 1| allowed for an embedding row


# --- helpers ------------------------------------------------------------------------------


def _require(cond: object, where: str, msg: str) -> None:
    if not cond:
        raise AssertionError(f"{where}: {msg}")


def _name(backend: object) -> str:
    return type(backend).__name__


def _shape(a: object) -> str:
    return str(tuple(a.shape)) if isinstance(a, np.ndarray) else type(a).__name__


def _is_int(x: object) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def _is_real(x: object) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_))


def _copy_frame(frame: Frame) -> Frame:
    return copy.deepcopy(frame)


def _frame_unchanged(before: Frame, after: Frame, where: str) -> None:
    for field in ("rgb", "depth", "pose", "gt_instances", "gt_parts"):
        a, b = getattr(before, field), getattr(after, field)
        if a is None and b is None:
            continue
        _require(a is not None and b is not None and np.array_equal(a, b, equal_nan=True),
                 where, f"modified its input frame's {field!r} (backends must not write to "
                        "their inputs; copy first)")


def _call(fn: Callable[..., Any], where: str, *args: Any) -> Any:
    """Call a backend method; an exception becomes an AssertionError naming the call."""
    try:
        return fn(*args)
    except AssertionError:
        raise
    except Exception as exc:  # noqa: BLE001 - any crash is a contract failure
        raise AssertionError(f"{where} raised {type(exc).__name__}: {exc}") from exc


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    from scipy import ndimage

    return ndimage.binary_dilation(mask, iterations=r) if r > 0 else mask.copy()


def _nearest_distance(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance of each point to its nearest reference point."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0)
    if len(reference) == 0:
        return np.full(len(points), np.inf)
    return cKDTree(reference).query(points, k=1)[0]


def _check_frame_input(frame: Frame, where: str) -> None:
    _require(isinstance(frame, Frame), where, f"input is a {type(frame).__name__}, not a Frame")


# --- detector -----------------------------------------------------------------------------


def _check_detections(dets: object, frame: Frame, where: str, box_tolerance: int) -> None:
    _require(isinstance(dets, list), where,
             f"must return a list of Detection, got {type(dets).__name__}")
    assert isinstance(dets, list)
    H, W = frame.depth.shape
    for i, d in enumerate(dets):
        at = f"{where}: detection {i}"
        _require(isinstance(d, Detection), at, f"is a {type(d).__name__}, not a Detection")
        _require(isinstance(d.mask, np.ndarray), at,
                 f"mask is a {type(d.mask).__name__}, not a numpy array")
        _require(d.mask.shape == (H, W), at,
                 f"mask has shape {d.mask.shape}, the frame is (H, W) = {(H, W)}")
        _require(d.mask.dtype == np.bool_, at, f"mask dtype is {d.mask.dtype}, expected bool")
        _require(d.mask.any(), at, "mask is empty (drop detections with no pixels)")
        _require(isinstance(d.label, str) and d.label.strip() != "", at,
                 f"label must be a non-empty str, got {d.label!r}")
        _require(_is_real(d.score) and math.isfinite(float(d.score)) and 0.0 <= d.score <= 1.0,
                 at, f"score must be a finite number in [0, 1], got {d.score!r}")
        box = d.box
        _require(isinstance(box, (tuple, list)) and len(box) == 4 and all(_is_int(v) for v in box),
                 at, f"box must be 4 ints (x0, y0, x1, y1), got {box!r}")
        x0, y0, x1, y1 = (int(v) for v in box)
        _require(0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H, at,
                 f"box {tuple(box)} is not a non-empty window of the {W}x{H} image")
        tight = Detection.box_of(d.mask)
        err = max(abs(a - b) for a, b in zip((x0, y0, x1, y1), tight))
        _require(err <= box_tolerance, at,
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
    where = f"{_name(detector)}.detect"
    _require(isinstance(detector, Detector), _name(detector), "is not a physgraph Detector")
    frame = synthetic_frame() if frame is None else frame
    _check_frame_input(frame, where)
    pristine = _copy_frame(frame)
    dets = _call(detector.detect, where, frame)
    _check_detections(dets, frame, where, box_tolerance)
    _frame_unchanged(pristine, frame, where)
    _require(len(dets) >= min_detections, where,
             f"found {len(dets)} detections on the frame, expected at least {min_detections}")
    again = _call(detector.detect, where, _copy_frame(pristine))
    _check_detections(again, frame, where, box_tolerance)
    _require(len(again) == len(dets), where,
             f"not deterministic: {len(dets)} detections, then {len(again)} on the same frame")
    for i, (a, b) in enumerate(zip(dets, again)):
        _require(np.array_equal(a.mask, b.mask) and a.label == b.label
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
    empty = _call(detector.detect, f"{where} (frame with no valid depth)", blank)
    _check_detections(empty, blank, f"{where} (frame with no valid depth)", box_tolerance)
    return dets


# --- embedder -----------------------------------------------------------------------------


def _check_features(feats: object, n: int, dim: int, where: str,
                    empty_rows: Iterable[int] = ()) -> np.ndarray:
    _require(isinstance(feats, np.ndarray), where,
             f"must return a numpy array, got {type(feats).__name__}")
    assert isinstance(feats, np.ndarray)
    _require(feats.shape == (n, dim), where,
             f"returned shape {feats.shape}, expected (N, dim) = {(n, dim)}")
    _require(feats.dtype == np.float32, where, f"returned dtype {feats.dtype}, expected float32")
    _require(bool(np.all(np.isfinite(feats))), where, "returned non-finite values")
    norms = np.linalg.norm(feats.astype(np.float64), axis=1)
    empty = set(empty_rows)
    for i, nrm in enumerate(norms):
        if i in empty:
            _require(abs(nrm) <= _UNIT_ATOL or abs(nrm - 1.0) <= _UNIT_ATOL, where,
                     f"row {i} (an empty mask) has norm {nrm:.4g}; expected 0 or 1")
        else:
            _require(abs(nrm - 1.0) <= _UNIT_ATOL, where,
                     f"row {i} has norm {nrm:.4g}; rows must be L2-normalised (unit)")
    return feats


def check_embedder(embedder: Embedder, frame: Frame | None = None,
                   detections: list[Detection] | None = None, *,
                   atol: float = 1e-4) -> np.ndarray:
    """Check an ``Embedder`` on ``frame`` and ``detections`` (default: synthetic GT masks).

    Asserts: ``dim`` a positive int; ``embed`` returns an (N, dim) float32 array of finite,
    unit rows (N = number of detections); N = 0 gives shape (0, dim); a detection with an
    empty mask gives a zero (or unit) row without crashing; rows follow the detections
    (reversing the detections reverses the rows, within ``atol``); deterministic; the
    input frame unmodified. Returns the (N, dim) features.
    """
    where = f"{_name(embedder)}.embed"
    _require(isinstance(embedder, Embedder), _name(embedder), "is not a physgraph Embedder")
    frame = synthetic_frame() if frame is None else frame
    _check_frame_input(frame, where)
    detections = synthetic_detections(frame) if detections is None else detections
    dim = _call(lambda: embedder.dim, f"{_name(embedder)}.dim")
    _require(_is_int(dim) and dim > 0, f"{_name(embedder)}.dim",
             f"must be a positive int, got {dim!r}")
    pristine = _copy_frame(frame)
    feats = _check_features(_call(embedder.embed, where, frame, list(detections)),
                            len(detections), dim, where,
                            [i for i, d in enumerate(detections) if not d.mask.any()])
    _frame_unchanged(pristine, frame, where)
    none = _call(embedder.embed, f"{where} (no detections)", frame, [])
    _check_features(none, 0, dim, f"{where} (no detections)")
    again = _call(embedder.embed, where, _copy_frame(pristine), list(detections))
    _require(np.allclose(again, feats, atol=atol), where,
             "not deterministic: two calls on the same input differ "
             f"(max |diff| {np.abs(np.asarray(again, np.float64) - feats).max():.3g})")
    if len(detections) > 1:
        rev = _call(embedder.embed, where, frame, list(detections)[::-1])
        _check_features(rev, len(detections), dim, f"{where} (reversed detections)")
        _require(np.allclose(rev[::-1], feats, atol=atol), where,
                 "row i must describe detection i: reversing the detections did not reverse "
                 f"the rows (max |diff| {np.abs(rev[::-1] - feats).max():.3g})")
    H, W = frame.depth.shape
    hollow = Detection(np.zeros((H, W), bool), "empty", 0.5, (0, 0, 0, 0))
    with_empty = list(detections[:1]) + [hollow]
    _check_features(_call(embedder.embed, f"{where} (an empty mask)", frame, with_empty),
                    len(with_empty), dim, f"{where} (an empty mask)", [len(with_empty) - 1])
    return feats


# --- map backend --------------------------------------------------------------------------


def check_gaussians(g: object, where: str, feature_dim: int | None = None) -> Gaussians:
    """Assert ``g`` is a well-formed ``Gaussians``: shapes, dtypes, ranges, PSD covariances."""
    _require(isinstance(g, Gaussians), where, f"must return Gaussians, got {type(g).__name__}")
    assert isinstance(g, Gaussians)
    fields = ("means", "covariances", "opacities", "colors", "features")
    for f in fields:
        a = getattr(g, f)
        _require(isinstance(a, np.ndarray), where, f"{f} is a {type(a).__name__}, not an array")
        _require(a.dtype == np.float32, where, f"{f} dtype is {a.dtype}, expected float32")
        _require(bool(np.all(np.isfinite(a))), where, f"{f} has non-finite values")
    n = g.means.shape[0] if g.means.ndim == 2 else -1
    _require(g.means.shape == (n, 3), where, f"means shape {_shape(g.means)}, expected (N, 3)")
    _require(g.covariances.shape == (n, 3, 3), where,
             f"covariances shape {_shape(g.covariances)}, expected (N, 3, 3) with N = {n}")
    _require(g.opacities.shape == (n,), where,
             f"opacities shape {_shape(g.opacities)}, expected (N,) with N = {n}")
    _require(g.colors.shape == (n, 3), where,
             f"colors shape {_shape(g.colors)}, expected (N, 3) with N = {n}")
    _require(g.features.ndim == 2 and g.features.shape[0] == n, where,
             f"features shape {_shape(g.features)}, expected (N, D) with N = {n}")
    if feature_dim is not None:
        _require(g.features.shape[1] == feature_dim, where,
                 f"features have D = {g.features.shape[1]}, the detection's feature has "
                 f"{feature_dim}")
    _require(len(g) == n, where, f"len() is {len(g)}, means have {n} rows")
    if n == 0:
        return g
    _require(float(g.opacities.min()) >= 0.0 and float(g.opacities.max()) <= 1.0, where,
             f"opacities must be in [0, 1], got [{g.opacities.min():.4g}, "
             f"{g.opacities.max():.4g}]")
    _require(float(g.colors.min()) >= 0.0 and float(g.colors.max()) <= 1.0, where,
             f"colors must be in [0, 1], got [{g.colors.min():.4g}, {g.colors.max():.4g}]")
    cov = g.covariances.astype(np.float64)
    scale = np.maximum(np.abs(cov).reshape(n, -1).max(axis=1), 1e-12)
    asym = np.abs(cov - cov.transpose(0, 2, 1)).reshape(n, -1).max(axis=1) / scale
    bad = int(np.argmax(asym))
    _require(asym[bad] <= 1e-4, where,
             f"covariance {bad} is not symmetric (max |C - C^T| / max |C| = {asym[bad]:.3g})")
    eig = np.linalg.eigvalsh(0.5 * (cov + cov.transpose(0, 2, 1)))
    rel = eig.min(axis=1) / scale
    bad = int(np.argmin(rel))
    _require(rel[bad] >= -1e-5, where,
             f"covariance {bad} is not positive semi-definite (eigenvalues {eig[bad]})")
    return g


def check_render(r: object, intrinsics: Intrinsics, feature_dim: int, where: str) -> Render:
    """Assert a ``Render``: arrays of the image shape, alpha and color in [0, 1], depth >= 0."""
    _require(isinstance(r, Render), where, f"must return a Render, got {type(r).__name__}")
    assert isinstance(r, Render)
    H, W = intrinsics.height, intrinsics.width
    expected = {"depth": (H, W), "color": (H, W, 3), "feature": (H, W, feature_dim),
                "alpha": (H, W)}
    for f, shape in expected.items():
        a = getattr(r, f)
        _require(isinstance(a, np.ndarray), where, f"{f} is a {type(a).__name__}, not an array")
        _require(a.shape == shape, where, f"{f} has shape {a.shape}, expected {shape}")
        _require(np.issubdtype(a.dtype, np.floating), where, f"{f} dtype {a.dtype} is not float")
        _require(bool(np.all(np.isfinite(a))), where, f"{f} has non-finite values")
    eps = 1e-4
    _require(float(r.alpha.min()) >= -eps and float(r.alpha.max()) <= 1 + eps, where,
             f"alpha must be in [0, 1], got [{r.alpha.min():.4g}, {r.alpha.max():.4g}]")
    _require(float(r.color.min()) >= -eps and float(r.color.max()) <= 1 + eps, where,
             f"color must be in [0, 1], got [{r.color.min():.4g}, {r.color.max():.4g}]")
    _require(float(r.depth.min()) >= -eps, where, f"depth must be >= 0, min {r.depth.min():.4g}")
    return r


def _check_covers(merged: Gaussians, part: Gaussians, tol: float, where: str, what: str) -> None:
    if len(part) == 0:
        return
    dist = _nearest_distance(part.means.astype(np.float64), merged.means.astype(np.float64))
    worst = int(np.argmax(dist))
    _require(dist[worst] <= tol, where,
             f"the merge does not cover {what}: its mean {worst} "
             f"{np.round(part.means[worst], 3).tolist()} is {dist[worst]:.3g} m from every "
             f"merged Gaussian (tolerance {tol} m)")


def check_map_backend(map_backend: MapBackend, frame: Frame | None = None,
                      detection: Detection | None = None, feature: np.ndarray | None = None,
                      *, tol: float = 0.05, min_coverage: float = 0.9,
                      min_opacity: float = 0.1) -> Gaussians:
    """Check a ``MapBackend``: lift, merge, aabb and render on one detection.

    Defaults: the synthetic cabinet frame, its ground-truth detection and a unit feature
    of length 8. Asserts: ``lift`` gives well-formed, non-empty Gaussians (``check_gaussians``)
    with D = len(feature), every mean within ``tol`` metres of the detection's
    back-projected depth, and that depth covered (at least ``min_coverage`` of the
    back-projected points within ``tol`` of some mean: sparse sampling may miss surfaces
    seen at grazing angles); an empty mask lifts to empty Gaussians; ``merge`` with a second view
    (the same object from another camera) has no more than len(a) + len(b) Gaussians and
    covers both; ``aabb`` contains the means of opacity >= ``min_opacity``; ``render`` from
    the frame's camera gives arrays of image shape, alpha in [0, 1], paints only near the
    mask, and its depth (depth / alpha) matches the frame's; empty Gaussians render
    without crashing. Returns the lifted Gaussians.
    """
    name = _name(map_backend)
    _require(isinstance(map_backend, MapBackend), name, "is not a physgraph MapBackend")
    frame = synthetic_frame() if frame is None else frame
    _check_frame_input(frame, f"{name}.lift")
    detection = synthetic_detections(frame)[0] if detection is None else detection
    feature = synthetic_feature(8) if feature is None else np.asarray(feature, np.float32)
    D = int(feature.shape[0])
    pristine = _copy_frame(frame)

    # lift
    where = f"{name}.lift"
    g = check_gaussians(_call(map_backend.lift, where, frame, detection, feature), where, D)
    _frame_unchanged(pristine, frame, where)
    _require(len(g) > 0, where, "lifted no Gaussians from a detection with valid depth")
    depth_pts = backproject(frame.depth, frame.intrinsics, frame.pose, detection.mask)
    _require(len(depth_pts) > 0, "check_map_backend", "the detection has no valid depth pixel")
    dist = _nearest_distance(g.means.astype(np.float64), depth_pts)
    worst = int(np.argmax(dist))
    _require(dist[worst] <= tol, where,
             f"mean {worst} {np.round(g.means[worst], 3).tolist()} is {dist[worst]:.3g} m from "
             f"the detection's back-projected depth (tolerance {tol} m): is the pose used as "
             "camera-to-world, with OpenCV axes?")
    sample = depth_pts[:: max(1, len(depth_pts) // 4000)]
    covered = float(np.mean(_nearest_distance(sample, g.means.astype(np.float64)) <= tol))
    _require(covered >= min_coverage, where,
             f"the Gaussians cover only {covered:.0%} of the detection's back-projected depth "
             f"(points within {tol} m of a mean; expected >= {min_coverage:.0%})")
    H, W = frame.depth.shape
    hollow = Detection(np.zeros((H, W), bool), detection.label, detection.score, (0, 0, 0, 0))
    empty = check_gaussians(_call(map_backend.lift, f"{where} (empty mask)", frame, hollow,
                                  feature), f"{where} (empty mask)", D)
    _require(len(empty) == 0, f"{where} (empty mask)",
             f"lifted {len(empty)} Gaussians from an empty mask")

    # merge: the same object from a second camera (synthetic frames only), else itself
    where = f"{name}.merge"
    if frame.gt_instances is not None and frame.source.startswith("synthetic:cabinet"):
        other_frame = synthetic_frame(W, H, angle_deg=-20.0, index=frame.index + 1)
        other_det = synthetic_detections(other_frame)[0]
    else:
        other_frame, other_det = frame, detection
    g2 = check_gaussians(_call(map_backend.lift, f"{name}.lift", other_frame, other_det,
                               feature), f"{name}.lift", D)
    merged = check_gaussians(_call(map_backend.merge, where, g, g2), where, D)
    _require(len(merged) <= len(g) + len(g2), where,
             f"returned {len(merged)} Gaussians from {len(g)} + {len(g2)}")
    _require(len(merged) > 0, where, "returned no Gaussians from two non-empty sets")
    _check_covers(merged, g, tol, where, "the first set")
    _check_covers(merged, g2, tol, where, "the second set")
    kept = check_gaussians(_call(map_backend.merge, f"{where} (with empty)", g, empty),
                           f"{where} (with empty)", D)
    _require(0 < len(kept) <= len(g), f"{where} (with empty)",
             f"merging {len(g)} Gaussians with an empty set gave {len(kept)}")
    _check_covers(kept, g, tol, f"{where} (with empty)", "the non-empty set")

    # aabb
    where = f"{name}.aabb"
    box = _call(map_backend.aabb, where, merged, min_opacity)
    _require(isinstance(box, AABB), where, f"must return an AABB, got {type(box).__name__}")
    lo, hi = np.asarray(box.min, np.float64), np.asarray(box.max, np.float64)
    _require(lo.shape == (3,) and hi.shape == (3,), where,
             f"min/max must have shape (3,), got {lo.shape}, {hi.shape}")
    _require(bool(np.all(lo <= hi)), where, f"min {lo.tolist()} is above max {hi.tolist()}")
    keep = merged.opacities >= min_opacity
    inside = AABB(lo, hi).contains(merged.means[keep].astype(np.float64), margin=1e-5)
    _require(bool(np.all(inside)), where,
             f"{int((~inside).sum())} means with opacity >= {min_opacity} lie outside the box "
             f"[{lo.round(3).tolist()}, {hi.round(3).tolist()}]")

    # render from the frame's own camera
    where = f"{name}.render"
    r = check_render(_call(map_backend.render, where, g, frame.intrinsics, frame.pose),
                     frame.intrinsics, D, where)
    painted = r.alpha > 1e-3
    _require(painted.any(), where,
             "painted nothing when rendering the Gaussians from the camera they were lifted "
             "from")
    near = _dilate(detection.mask, 3)
    stray = float((painted & ~near).sum()) / float(painted.sum())
    _require(stray <= 0.1, where,
             f"{stray:.0%} of the painted pixels lie away from the detection's mask, seen "
             "from the camera it was lifted from (projection or pose convention wrong?)")
    solid = painted & detection.mask & (frame.depth > 0) & (r.alpha > 0.3)
    if solid.any():
        err = np.abs(r.depth[solid] / r.alpha[solid] - frame.depth[solid])
        _require(float(np.median(err)) <= tol, where,
                 f"rendered depth (depth / alpha) differs from the frame's by "
                 f"{np.median(err):.3g} m (median; tolerance {tol} m)")
    check_render(_call(map_backend.render, f"{where} (empty)", empty, frame.intrinsics,
                       frame.pose), frame.intrinsics, D, f"{where} (empty)")
    return g


# --- part segmenter -----------------------------------------------------------------------


def _check_part_masks(parts: object, object_mask: np.ndarray, where: str) -> list[np.ndarray]:
    _require(isinstance(parts, list), where,
             f"must return a list of masks, got {type(parts).__name__}")
    assert isinstance(parts, list)
    covered = np.zeros(object_mask.shape, np.int32)
    for i, m in enumerate(parts):
        at = f"{where}: part {i}"
        _require(isinstance(m, np.ndarray), at, f"is a {type(m).__name__}, not a numpy array")
        _require(m.shape == object_mask.shape, at,
                 f"has shape {m.shape}, the object mask has {object_mask.shape}")
        _require(m.dtype == np.bool_, at, f"dtype is {m.dtype}, expected bool")
        _require(m.any(), at, "is empty (drop parts with no pixels)")
        outside = int((m & ~object_mask).sum())
        _require(outside == 0, at, f"has {outside} pixels outside the object mask")
        covered += m
    overlap = int((covered > 1).sum())
    _require(overlap == 0, where, f"part masks overlap on {overlap} pixels (must be disjoint)")
    return parts


def check_part_segmenter(segmenter: PartSegmenter, frame: Frame | None = None,
                         object_mask: np.ndarray | None = None, *,
                         min_parts: int = 0) -> list[np.ndarray]:
    """Check a ``PartSegmenter`` on one object mask (default: the synthetic cabinet's).

    Asserts: a list of bool masks of the frame's shape, each non-empty, inside the object
    mask and pairwise disjoint; at least ``min_parts``; deterministic; the inputs
    unmodified; an empty object mask answered with no parts. Returns the part masks.
    """
    where = f"{_name(segmenter)}.segment"
    _require(isinstance(segmenter, PartSegmenter), _name(segmenter),
             "is not a physgraph PartSegmenter")
    frame = synthetic_frame() if frame is None else frame
    _check_frame_input(frame, where)
    if object_mask is None:
        object_mask = synthetic_detections(frame)[0].mask
    object_mask = np.asarray(object_mask, dtype=bool)
    pristine, mask_copy = _copy_frame(frame), object_mask.copy()
    parts = _check_part_masks(_call(segmenter.segment, where, frame, object_mask),
                              object_mask, where)
    _frame_unchanged(pristine, frame, where)
    _require(np.array_equal(mask_copy, object_mask), where, "modified its input object mask")
    _require(len(parts) >= min_parts, where,
             f"found {len(parts)} parts, expected at least {min_parts}")
    again = _call(segmenter.segment, where, _copy_frame(pristine), mask_copy.copy())
    _require(isinstance(again, list) and len(again) == len(parts)
             and all(np.array_equal(a, b) for a, b in zip(parts, again)), where,
             "not deterministic: two calls on the same input differ")
    none = np.zeros_like(object_mask)
    empty = _check_part_masks(_call(segmenter.segment, f"{where} (empty object mask)", frame,
                                    none), none, f"{where} (empty object mask)")
    _require(len(empty) == 0, f"{where} (empty object mask)",
             f"returned {len(empty)} parts for an empty object mask")
    return parts


# --- reasoner -----------------------------------------------------------------------------


def _check_material(m: object, p: object, at: str) -> None:
    _require(isinstance(m, Material), at, f"is a {type(m).__name__}, not a Material")
    assert isinstance(m, Material)
    _require(isinstance(m.name, str) and m.name != "", at, f"name must be a non-empty str, "
             f"got {m.name!r}")
    _require(_is_real(m.density_kg_m3) and math.isfinite(m.density_kg_m3)
             and m.density_kg_m3 > 0, at,
             f"{m.name!r}: density must be > 0 kg/m^3, got {m.density_kg_m3!r}")
    _require(_is_real(m.youngs_modulus_pa) and math.isfinite(m.youngs_modulus_pa)
             and m.youngs_modulus_pa > 0, at,
             f"{m.name!r}: Young's modulus must be > 0 Pa, got {m.youngs_modulus_pa!r}")
    _require(_is_real(m.poisson_ratio) and -1.0 < m.poisson_ratio <= 0.5, at,
             f"{m.name!r}: Poisson ratio must be in (-1, 0.5], got {m.poisson_ratio!r}")
    _require(_is_real(p) and math.isfinite(float(p)) and 0.0 <= float(p) <= 1.0, at,
             f"{m.name!r}: probability must be in [0, 1], got {p!r}")


def _check_part_answer(a: object, view: ReasoningView, at: str) -> None:
    _require(isinstance(a, PartAnswer), at, f"is a {type(a).__name__}, not a PartAnswer")
    assert isinstance(a, PartAnswer)
    by_index = {p.index: p for p in view.parts}
    _require(_is_int(a.part_index) and a.part_index in by_index, at,
             f"part_index {a.part_index!r} names no part of the view (indices "
             f"{sorted(by_index)})")
    part = by_index[int(a.part_index)]
    _require(isinstance(a.label, str) and a.label.strip() != "", at,
             f"label must be a non-empty str, got {a.label!r}")
    _require(a.motion in MOTIONS, at, f"motion {a.motion!r} is not one of {MOTIONS}")
    if a.hinge is not None:
        _require(a.motion == "revolute", at, f"has a hinge but motion {a.motion!r}")
        h = a.hinge
        _require(isinstance(h, (tuple, list)) and len(h) == 2 and all(_is_int(v) for v in h),
                 at, f"hinge must be two vertex indices (start, end), got {h!r}")
        V = len(part.vertices_2d)
        s, e = int(h[0]), int(h[1])
        _require(0 <= s < V and 0 <= e < V, at,
                 f"hinge {tuple(h)} names a vertex that does not exist: part {part.index} has "
                 f"{V} hinge candidates (0..{V - 1})")
        _require(s != e, at, f"hinge {tuple(h)} starts and ends at the same vertex")
        _require(bool(np.all(np.isfinite(part.vertices_3d[[s, e]]))), at,
                 f"hinge {tuple(h)} uses a vertex with no 3D position (vertices_3d is NaN)")
    if a.slide_edge is not None:
        _require(a.motion == "prismatic", at, f"has a slide_edge but motion {a.motion!r}")
        E = len(part.edge_directions)
        _require(_is_int(a.slide_edge) and 0 <= int(a.slide_edge) < E, at,
                 f"slide_edge {a.slide_edge!r} names no edge: part {part.index} has {E} edges")
        _require(bool(np.all(np.isfinite(part.edge_directions[int(a.slide_edge)]))), at,
                 f"slide_edge {a.slide_edge} has no 3D direction (NaN)")
    _require(isinstance(a.materials, list), at,
             f"materials must be a list of (Material, probability), got "
             f"{type(a.materials).__name__}")
    total = 0.0
    for j, item in enumerate(a.materials):
        _require(isinstance(item, tuple) and len(item) == 2, f"{at}: material {j}",
                 f"must be a (Material, probability) tuple, got {item!r}")
        _check_material(item[0], item[1], f"{at}: material {j}")
        total += float(item[1])
    _require(total <= 1.0 + 1e-3, at, f"material probabilities sum to {total:.4g} > 1")


def _check_view_answer(ans: object, view: ReasoningView, where: str) -> ViewAnswer:
    _require(isinstance(ans, ViewAnswer), where,
             f"must return a ViewAnswer, got {type(ans).__name__}")
    assert isinstance(ans, ViewAnswer)
    _require(isinstance(ans.object_label, str) and ans.object_label.strip() != "", where,
             f"object_label must be a non-empty str, got {ans.object_label!r}")
    _require(isinstance(ans.parts, list), where,
             f"parts must be a list of PartAnswer, got {type(ans.parts).__name__}")
    _require(isinstance(ans.provenance, dict), where,
             f"provenance must be a dict, got {type(ans.provenance).__name__}")
    seen: set[int] = set()
    for i, a in enumerate(ans.parts):
        _check_part_answer(a, view, f"{where}: part answer {i}")
        _require(int(a.part_index) not in seen, f"{where}: part answer {i}",
                 f"part_index {a.part_index} is answered twice")
        seen.add(int(a.part_index))
    return ans


def check_reasoner(reasoner: Reasoner, view: ReasoningView | None = None,
                   query: RelationQuery | None = None) -> ViewAnswer:
    """Check a ``Reasoner`` on a view (default: the synthetic cabinet) and a relation query.

    Asserts for ``reason``: a ``ViewAnswer`` with a non-empty object label; each part
    answer names an existing part index (once), has a label, a motion in
    {revolute, prismatic, fixed}, a hinge only on revolute parts and then two distinct,
    existing vertex indices with 3D positions, a slide edge only on prismatic parts and
    then an existing edge; materials are (Material, p) with density > 0, Young's modulus
    > 0, Poisson ratio in (-1, 0.5], p in [0, 1] summing to <= 1. A view with no parts is
    answered too. ``relate`` returns (non-empty str, float in [0, 1]). Returns the answer.
    """
    name = _name(reasoner)
    _require(isinstance(reasoner, Reasoner), name, "is not a physgraph Reasoner")
    view = synthetic_view() if view is None else view
    _require(isinstance(view, ReasoningView), f"{name}.reason",
             f"input is a {type(view).__name__}, not a ReasoningView")
    where = f"{name}.reason"
    ans = _check_view_answer(_call(reasoner.reason, where, view), view, where)
    bare = dataclasses.replace(view, parts=[])
    _check_view_answer(_call(reasoner.reason, f"{where} (no parts)", bare), bare,
                       f"{where} (no parts)")
    query = synthetic_relation_query() if query is None else query
    where = f"{name}.relate"
    rel = _call(reasoner.relate, where, query)
    _require(isinstance(rel, tuple) and len(rel) == 2, where,
             f"must return a (relation, confidence) tuple, got {rel!r}")
    relation, conf = rel
    _require(isinstance(relation, str) and relation.strip() != "", where,
             f"relation must be a non-empty str, got {relation!r}")
    _require(_is_real(conf) and math.isfinite(float(conf)) and 0.0 <= float(conf) <= 1.0, where,
             f"confidence must be a float in [0, 1], got {conf!r}")
    return ans


# --- exporter -----------------------------------------------------------------------------


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*") if p.is_file()}


def check_exporter(exporter: Exporter, graph: SceneGraph | None = None,
                   tmp_dir: str | Path | None = None) -> list[Path]:
    """Check an ``Exporter`` writes ``graph`` (default: ``synthetic_graph()``) into a folder.

    The export goes to ``<tmp_dir>/sandbox/run`` (``tmp_dir`` defaults to a fresh temporary
    folder), which exists and already holds a file, as a run directory does. Asserts: a
    list of paths, at least one; each exists and lies under the run folder; nothing was
    written, changed or removed elsewhere in the sandbox (the export runs with the sandbox
    as working directory, so relative paths land there too), nor the run folder's own
    file; the graph unmodified (its JSON form). Returns the paths. (Changing the working
    directory is process-wide: do not run this check in threads.)
    """
    if tmp_dir is None:
        with tempfile.TemporaryDirectory(prefix="physgraph-check-") as tmp:
            return check_exporter(exporter, graph, tmp)
    from ..scene_io import graph_to_dict

    where = f"{_name(exporter)}.export"
    _require(isinstance(exporter, Exporter), _name(exporter), "is not a physgraph Exporter")
    graph = synthetic_graph() if graph is None else graph
    sandbox = Path(tmp_dir).resolve() / "sandbox"
    out_dir = sandbox / "run"
    out_dir.mkdir(parents=True, exist_ok=False)
    (sandbox / "neighbour.txt").write_text("not the exporter's\n")
    (out_dir / "provenance.json").write_text("{}\n")
    before_outside = _snapshot(sandbox)
    before_graph = graph_to_dict(graph)
    cwd = os.getcwd()
    os.chdir(sandbox)  # a write relative to the working directory shows up as a stray file
    try:
        paths = _call(exporter.export, where, graph, out_dir)
    finally:
        os.chdir(cwd)
    _require(isinstance(paths, list), where,
             f"must return a list of paths, got {type(paths).__name__}")
    _require(len(paths) > 0, where, "returned no paths (return every file or folder written)")
    root = out_dir.resolve()
    for i, p in enumerate(paths):
        _require(isinstance(p, Path), where, f"item {i} is a {type(p).__name__}, not a Path")
        _require(p.exists(), where, f"returned {p}, which does not exist")
        rp = p.resolve()
        _require(rp == root or root in rp.parents, where, f"returned {p}, outside {out_dir}")
    after = _snapshot(sandbox)
    for rel, stat in before_outside.items():
        _require(rel in after, where, f"removed {sandbox / rel}, which it did not write")
        _require(after[rel] == stat, where, f"changed {sandbox / rel}, which it did not write")
    stray = sorted(rel for rel in after if rel not in before_outside
                   and not (sandbox / rel).resolve().is_relative_to(root))
    _require(not stray, where, f"wrote outside the run folder {out_dir}: {stray}")
    _require(graph_to_dict(graph) == before_graph, where, "modified the graph it exported")
    return paths


# --- dataset ------------------------------------------------------------------------------


def _check_intrinsics(K: object, where: str) -> Intrinsics:
    _require(isinstance(K, Intrinsics), where, f"must be an Intrinsics, got {type(K).__name__}")
    assert isinstance(K, Intrinsics)
    _require(_is_int(K.width) and _is_int(K.height) and K.width > 0 and K.height > 0, where,
             f"width and height must be positive ints, got {K.width!r}x{K.height!r}")
    for f in ("fx", "fy"):
        v = getattr(K, f)
        _require(_is_real(v) and math.isfinite(v) and v > 0, where, f"{f} must be > 0, got {v!r}")
    for f in ("cx", "cy"):
        v = getattr(K, f)
        _require(_is_real(v) and math.isfinite(v), where, f"{f} must be finite, got {v!r}")
    return K


def _check_frame(frame: object, i: int, K: Intrinsics, where: str, max_depth: float) -> Frame:
    at = f"{where}({i})"
    _require(isinstance(frame, Frame), at, f"must return a Frame, got {type(frame).__name__}")
    assert isinstance(frame, Frame)
    H, W = K.height, K.width
    _require(_is_int(frame.index) and frame.index == i, at, f"index is {frame.index!r}, not {i}")
    _require(frame.intrinsics == K, at,
             f"intrinsics {frame.intrinsics} differ from the source's {K}")
    rgb, depth = frame.rgb, frame.depth
    _require(isinstance(rgb, np.ndarray) and rgb.shape == (H, W, 3), at,
             f"rgb has shape {_shape(rgb)}, expected (H, W, 3) = {(H, W, 3)}")
    _require(rgb.dtype == np.uint8, at, f"rgb dtype is {rgb.dtype}, expected uint8")
    _require(isinstance(depth, np.ndarray) and depth.shape == (H, W), at,
             f"depth has shape {_shape(depth)}, expected (H, W) = {(H, W)}")
    _require(depth.dtype == np.float32, at,
             f"depth dtype is {depth.dtype}, expected float32 metres")
    _require(bool(np.all(np.isfinite(depth))), at, "depth has NaN or inf (use 0 for invalid)")
    _require(float(depth.min()) >= 0.0, at, f"depth has negative values ({depth.min():.4g})")
    valid = depth > 0
    _require(valid.any(), at, "depth has no valid (> 0) pixel")
    med = float(np.median(depth[valid]))
    _require(med <= max_depth, at,
             f"median depth is {med:.4g}, not plausible metres (> {max_depth}): is the depth "
             "scale applied (e.g. millimetres / 1000)?")
    pose = np.asarray(frame.pose)
    reason = check_rigid(pose)
    _require(reason is None, at, f"pose is not a rigid camera-to-world transform: {reason}")
    for f in ("gt_instances", "gt_parts"):
        ids = getattr(frame, f)
        if ids is not None:
            _require(isinstance(ids, np.ndarray) and ids.shape == (H, W)
                     and np.issubdtype(ids.dtype, np.integer), at,
                     f"{f} must be None or an integer (H, W) array, got {_shape(ids)} "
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
    name = _name(source)
    _require(isinstance(source, DataSource), name, "is not a physgraph DataSource")
    K = _check_intrinsics(_call(lambda: source.intrinsics, f"{name}.intrinsics"),
                          f"{name}.intrinsics")
    n = _call(len, f"len({name})", source)
    _require(_is_int(n) and n > 0, f"len({name})", f"must be a positive int, got {n!r}")
    where = f"{name}.frame"
    ids = sorted(set(list(range(min(n, max_frames))) + [n - 1]))
    frames = [_check_frame(_call(source.frame, f"{where}({i})", i), i, K, where, max_depth)
              for i in ids]
    again = _call(source.frame, f"{where}(0)", 0)
    _require(np.array_equal(again.rgb, frames[0].rgb)
             and np.array_equal(again.depth, frames[0].depth)
             and np.array_equal(again.pose, frames[0].pose), f"{where}(0)",
             "two loads of the same frame differ")
    it = iter(source)
    first = _call(next, f"iter({name})", it)
    _check_frame(first, 0, K, f"iter({name}) ->", max_depth)
    if n <= max_iterate:
        count = 1 + sum(1 for _ in it)
        _require(count == n, f"iter({name})", f"yielded {count} frames, len() says {n}")
    gt = _call(source.ground_truth, f"{name}.ground_truth")
    _require(gt is None or isinstance(gt, SceneGraph), f"{name}.ground_truth",
             f"must return None or a SceneGraph, got {type(gt).__name__}")
    return frames


# --- the registry -------------------------------------------------------------------------


def installed_plugins(kinds: str | Iterable[str] | None = None, *, package: str | None = None,
                      registry: Any = None) -> list[tuple[str, str]]:
    """``(kind, name)`` of every installed plugin, in ``physgraph plugins`` order.

    ``kinds`` keeps only those kinds; ``package`` only the plugins of that distribution
    (e.g. ``"physgraph"`` for the first-party ones, or your own package's name).
    """
    from ..registry import KINDS, load_registry

    registry = load_registry() if registry is None else registry
    if isinstance(kinds, str):
        kinds = [kinds]
    wanted = set(KINDS if kinds is None else kinds)
    unknown = wanted - set(KINDS)
    if unknown:
        raise ValueError(f"unknown plugin kinds {sorted(unknown)}; kinds: {KINDS}")
    return [(s.kind, s.name) for s in registry.specs()
            if s.kind in wanted and (package is None or s.package == package)]


def parametrize_plugins(kinds: str | Iterable[str] | None = None, *, package: str | None = None,
                        registry: Any = None, argnames: str = "kind,name") -> Any:
    """A ``pytest.mark.parametrize`` over ``installed_plugins(...)``, ids ``kind/name``.

    ::

        @parametrize_plugins(package="my-plugin")
        def test_my_plugins(kind, name, tmp_path):
            check_plugin(load_registry(), kind, name, tmp_dir=tmp_path)
    """
    import pytest

    pairs = installed_plugins(kinds, package=package, registry=registry)
    return pytest.mark.parametrize(argnames, pairs, ids=[f"{k}/{n}" for k, n in pairs])


def _check_config(registry: Any, kind: str, name: str, node: dict[str, Any]) -> Any:
    """The plugin's typed config from ``node``; its dataclass must be Hydra-structurable."""
    from omegaconf import OmegaConf

    from ..interfaces import PluginConfig

    where = f"{kind}/{name} config"
    spec = registry.spec(kind, name)
    cls = spec.config
    _require(dataclasses.is_dataclass(cls) and issubclass(cls, PluginConfig), where,
             f"{cls!r} is not a PluginConfig dataclass")
    try:
        OmegaConf.structured(cls(name=name))
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{where}: {cls.__name__} cannot be stored in Hydra's "
                             f"ConfigStore ({type(exc).__name__}: {exc}); use fields of "
                             "types OmegaConf supports") from exc
    try:
        return registry.typed_config(kind, node)
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{where}: {node} does not validate against {cls.__name__}: "
                             f"{exc}") from exc


def check_plugin(registry: Any, kind: str, name: str,
                 overrides: Mapping[str, Any] | None = None, *,
                 tmp_dir: str | Path | None = None, **check_kwargs: Any) -> Any:
    """Build plugin ``kind/name`` from its default config (plus ``overrides``) through
    ``registry`` and run the matching ``check_*`` on synthetic inputs.

    ``overrides`` are config fields, e.g. ``{"path": "/data/scene"}`` (required for
    datasets, whose ``path`` has no default) or ``{"min_area": 20}``. ``tmp_dir`` is where
    an exporter writes (default: a temporary folder). ``check_kwargs`` go to the check
    (e.g. ``min_detections=1``). Returns the built backend.
    """
    from ..registry import INTERFACE_OF

    if kind not in INTERFACE_OF:
        raise ValueError(f"unknown plugin kind {kind!r}; kinds: {tuple(INTERFACE_OF)}")
    spec = registry.spec(kind, name)
    node = {"name": name, **dict(overrides or {})}
    if kind == "dataset":
        fields = {f.name: f for f in dataclasses.fields(spec.config)}
        if "path" in fields and "path" not in node:
            raise ValueError(f"dataset plugin {name!r} needs data: pass overrides="
                             "{'path': '/path/to/a/small/dataset'}")
    cfg = _check_config(registry, kind, name, node)
    try:
        backend = spec.factory(cfg)
    except Exception as exc:  # noqa: BLE001
        raise AssertionError(f"{kind}/{name} ({spec.package}): the factory failed on the "
                             f"config {cfg}: {type(exc).__name__}: {exc}") from exc
    interface = INTERFACE_OF[kind]
    wanted = interface if isinstance(interface, tuple) else (interface,)
    _require(isinstance(backend, wanted), f"{kind}/{name} ({spec.package})",
             f"the factory built a {type(backend).__name__}, which is not a "
             f"{' or '.join(t.__name__ for t in wanted)}")
    checks: dict[str, Callable[..., Any]] = {
        "dataset": check_dataset,
        "detector": check_detector,
        "embedder": check_embedder,
        "map": check_map_backend,
        "part_segmenter": check_part_segmenter,
        "reasoner": check_reasoner,
    }
    if kind == "query_reasoner":
        from .query_reasoners import check_query_reasoner

        checks["query_reasoner"] = check_query_reasoner
    if kind == "exporter":
        check_exporter(backend, check_kwargs.pop("graph", None), tmp_dir)
    elif kind == "dataset" and isinstance(backend, SceneCollection):
        names = backend.scene_names()
        _require(bool(names), f"dataset/{name}", "the collection has no scenes")
        _require(len(set(names)) == len(names), f"dataset/{name}", "scene names repeat")
        check_dataset(backend.open(names[0]), **check_kwargs)
    else:
        checks[kind](backend, **check_kwargs)
    return backend
