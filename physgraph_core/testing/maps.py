"""The conformance check of a ``MapBackend`` (``physgraph_core.testing``)."""

from __future__ import annotations


import numpy as np

from ..geometry import backproject
from ..interfaces import MapBackend, Render
from ..types import AABB, Detection, Frame, Gaussians, Intrinsics
from .common import (
    backend_name,
    call_checked,
    check_frame_input,
    copy_frame,
    dilate,
    frame_unchanged,
    nearest_distance,
    require,
    shape_of,
)
from .synthetic import synthetic_detections, synthetic_feature, synthetic_frame


def check_gaussians(g: object, where: str, feature_dim: int | None = None) -> Gaussians:
    """Assert ``g`` is a well-formed ``Gaussians``: shapes, dtypes, ranges, PSD covariances."""
    require(isinstance(g, Gaussians), where, f"must return Gaussians, got {type(g).__name__}")
    assert isinstance(g, Gaussians)
    fields = ("means", "covariances", "opacities", "colors", "features")
    for f in fields:
        a = getattr(g, f)
        require(isinstance(a, np.ndarray), where, f"{f} is a {type(a).__name__}, not an array")
        require(a.dtype == np.float32, where, f"{f} dtype is {a.dtype}, expected float32")
        require(bool(np.all(np.isfinite(a))), where, f"{f} has non-finite values")
    n = g.means.shape[0] if g.means.ndim == 2 else -1
    require(g.means.shape == (n, 3), where, f"means shape {shape_of(g.means)}, expected (N, 3)")
    require(g.covariances.shape == (n, 3, 3), where,
            f"covariances shape {shape_of(g.covariances)}, expected (N, 3, 3) with N = {n}")
    require(g.opacities.shape == (n,), where,
            f"opacities shape {shape_of(g.opacities)}, expected (N,) with N = {n}")
    require(g.colors.shape == (n, 3), where,
            f"colors shape {shape_of(g.colors)}, expected (N, 3) with N = {n}")
    require(g.features.ndim == 2 and g.features.shape[0] == n, where,
            f"features shape {shape_of(g.features)}, expected (N, D) with N = {n}")
    if feature_dim is not None:
        require(g.features.shape[1] == feature_dim, where,
                f"features have D = {g.features.shape[1]}, the detection's feature has "
                f"{feature_dim}")
    require(len(g) == n, where, f"len() is {len(g)}, means have {n} rows")
    if n == 0:
        return g
    require(float(g.opacities.min()) >= 0.0 and float(g.opacities.max()) <= 1.0, where,
            f"opacities must be in [0, 1], got [{g.opacities.min():.4g}, "
            f"{g.opacities.max():.4g}]")
    require(float(g.colors.min()) >= 0.0 and float(g.colors.max()) <= 1.0, where,
            f"colors must be in [0, 1], got [{g.colors.min():.4g}, {g.colors.max():.4g}]")
    cov = g.covariances.astype(np.float64)
    scale = np.maximum(np.abs(cov).reshape(n, -1).max(axis=1), 1e-12)
    asym = np.abs(cov - cov.transpose(0, 2, 1)).reshape(n, -1).max(axis=1) / scale
    bad = int(np.argmax(asym))
    require(asym[bad] <= 1e-4, where,
            f"covariance {bad} is not symmetric (max |C - C^T| / max |C| = {asym[bad]:.3g})")
    eig = np.linalg.eigvalsh(0.5 * (cov + cov.transpose(0, 2, 1)))
    rel = eig.min(axis=1) / scale
    bad = int(np.argmin(rel))
    require(rel[bad] >= -1e-5, where,
            f"covariance {bad} is not positive semi-definite (eigenvalues {eig[bad]})")
    return g


def check_render(r: object, intrinsics: Intrinsics, feature_dim: int, where: str) -> Render:
    """Assert a ``Render``: arrays of the image shape, alpha and color in [0, 1], depth >= 0."""
    require(isinstance(r, Render), where, f"must return a Render, got {type(r).__name__}")
    assert isinstance(r, Render)
    H, W = intrinsics.height, intrinsics.width
    expected = {"depth": (H, W), "color": (H, W, 3), "feature": (H, W, feature_dim),
                "alpha": (H, W)}
    for f, shape in expected.items():
        a = getattr(r, f)
        require(isinstance(a, np.ndarray), where, f"{f} is a {type(a).__name__}, not an array")
        require(a.shape == shape, where, f"{f} has shape {a.shape}, expected {shape}")
        require(np.issubdtype(a.dtype, np.floating), where, f"{f} dtype {a.dtype} is not float")
        require(bool(np.all(np.isfinite(a))), where, f"{f} has non-finite values")
    eps = 1e-4
    require(float(r.alpha.min()) >= -eps and float(r.alpha.max()) <= 1 + eps, where,
            f"alpha must be in [0, 1], got [{r.alpha.min():.4g}, {r.alpha.max():.4g}]")
    require(float(r.color.min()) >= -eps and float(r.color.max()) <= 1 + eps, where,
            f"color must be in [0, 1], got [{r.color.min():.4g}, {r.color.max():.4g}]")
    require(float(r.depth.min()) >= -eps, where, f"depth must be >= 0, min {r.depth.min():.4g}")
    return r


def _check_covers(merged: Gaussians, part: Gaussians, tol: float, where: str, what: str) -> None:
    if len(part) == 0:
        return
    dist = nearest_distance(part.means.astype(np.float64), merged.means.astype(np.float64))
    worst = int(np.argmax(dist))
    require(dist[worst] <= tol, where,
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
    name = backend_name(map_backend)
    require(isinstance(map_backend, MapBackend), name, "is not a physgraph MapBackend")
    frame = synthetic_frame() if frame is None else frame
    check_frame_input(frame, f"{name}.lift")
    detection = synthetic_detections(frame)[0] if detection is None else detection
    feature = synthetic_feature(8) if feature is None else np.asarray(feature, np.float32)
    D = int(feature.shape[0])
    pristine = copy_frame(frame)

    # lift
    where = f"{name}.lift"
    g = check_gaussians(call_checked(map_backend.lift, where, frame, detection, feature), where, D)
    frame_unchanged(pristine, frame, where)
    require(len(g) > 0, where, "lifted no Gaussians from a detection with valid depth")
    depth_pts = backproject(frame.depth, frame.intrinsics, frame.pose, detection.mask)
    require(len(depth_pts) > 0, "check_map_backend", "the detection has no valid depth pixel")
    dist = nearest_distance(g.means.astype(np.float64), depth_pts)
    worst = int(np.argmax(dist))
    require(dist[worst] <= tol, where,
            f"mean {worst} {np.round(g.means[worst], 3).tolist()} is {dist[worst]:.3g} m from "
            f"the detection's back-projected depth (tolerance {tol} m): is the pose used as "
            "camera-to-world, with OpenCV axes?")
    sample = depth_pts[:: max(1, len(depth_pts) // 4000)]
    covered = float(np.mean(nearest_distance(sample, g.means.astype(np.float64)) <= tol))
    require(covered >= min_coverage, where,
            f"the Gaussians cover only {covered:.0%} of the detection's back-projected depth "
            f"(points within {tol} m of a mean; expected >= {min_coverage:.0%})")
    H, W = frame.depth.shape
    hollow = Detection(np.zeros((H, W), bool), detection.label, detection.score, (0, 0, 0, 0))
    empty = check_gaussians(call_checked(map_backend.lift, f"{where} (empty mask)", frame, hollow,
                                         feature), f"{where} (empty mask)", D)
    require(len(empty) == 0, f"{where} (empty mask)",
            f"lifted {len(empty)} Gaussians from an empty mask")

    # merge: the same object from a second camera (synthetic frames only), else itself
    where = f"{name}.merge"
    if frame.gt_instances is not None and frame.source.startswith("synthetic:cabinet"):
        other_frame = synthetic_frame(W, H, angle_deg=-20.0, index=frame.index + 1)
        other_det = synthetic_detections(other_frame)[0]
    else:
        other_frame, other_det = frame, detection
    g2 = check_gaussians(call_checked(map_backend.lift, f"{name}.lift", other_frame, other_det,
                                      feature), f"{name}.lift", D)
    merged = check_gaussians(call_checked(map_backend.merge, where, g, g2), where, D)
    require(len(merged) <= len(g) + len(g2), where,
            f"returned {len(merged)} Gaussians from {len(g)} + {len(g2)}")
    require(len(merged) > 0, where, "returned no Gaussians from two non-empty sets")
    _check_covers(merged, g, tol, where, "the first set")
    _check_covers(merged, g2, tol, where, "the second set")
    kept = check_gaussians(call_checked(map_backend.merge, f"{where} (with empty)", g, empty),
                           f"{where} (with empty)", D)
    require(0 < len(kept) <= len(g), f"{where} (with empty)",
            f"merging {len(g)} Gaussians with an empty set gave {len(kept)}")
    _check_covers(kept, g, tol, f"{where} (with empty)", "the non-empty set")

    # aabb
    where = f"{name}.aabb"
    box = call_checked(map_backend.aabb, where, merged, min_opacity)
    require(isinstance(box, AABB), where, f"must return an AABB, got {type(box).__name__}")
    lo, hi = np.asarray(box.min, np.float64), np.asarray(box.max, np.float64)
    require(lo.shape == (3,) and hi.shape == (3,), where,
            f"min/max must have shape (3,), got {lo.shape}, {hi.shape}")
    require(bool(np.all(lo <= hi)), where, f"min {lo.tolist()} is above max {hi.tolist()}")
    keep = merged.opacities >= min_opacity
    inside = AABB(lo, hi).contains(merged.means[keep].astype(np.float64), margin=1e-5)
    require(bool(np.all(inside)), where,
            f"{int((~inside).sum())} means with opacity >= {min_opacity} lie outside the box "
            f"[{lo.round(3).tolist()}, {hi.round(3).tolist()}]")

    # render from the frame's own camera
    where = f"{name}.render"
    r = check_render(call_checked(map_backend.render, where, g, frame.intrinsics, frame.pose),
                     frame.intrinsics, D, where)
    painted = r.alpha > 1e-3
    require(painted.any(), where,
            "painted nothing when rendering the Gaussians from the camera they were lifted "
            "from")
    near = dilate(detection.mask, 3)
    stray = float((painted & ~near).sum()) / float(painted.sum())
    require(stray <= 0.1, where,
            f"{stray:.0%} of the painted pixels lie away from the detection's mask, seen "
            "from the camera it was lifted from (projection or pose convention wrong?)")
    solid = painted & detection.mask & (frame.depth > 0) & (r.alpha > 0.3)
    if solid.any():
        err = np.abs(r.depth[solid] / r.alpha[solid] - frame.depth[solid])
        require(float(np.median(err)) <= tol, where,
                f"rendered depth (depth / alpha) differs from the frame's by "
                f"{np.median(err):.3g} m (median; tolerance {tol} m)")
    check_render(call_checked(map_backend.render, f"{where} (empty)", empty, frame.intrinsics,
                              frame.pose), frame.intrinsics, D, f"{where} (empty)")
    return g
