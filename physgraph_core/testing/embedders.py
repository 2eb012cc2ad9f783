"""The conformance check of an ``Embedder`` (``physgraph_core.testing``)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..interfaces import Embedder
from ..types import Detection, Frame
from .common import (
    UNIT_ATOL,
    backend_name,
    call_checked,
    check_frame_input,
    copy_frame,
    frame_unchanged,
    is_int,
    require,
)
from .synthetic import synthetic_detections, synthetic_frame


def _check_features(feats: object, n: int, dim: int, where: str,
                    empty_rows: Iterable[int] = ()) -> np.ndarray:
    require(isinstance(feats, np.ndarray), where,
            f"must return a numpy array, got {type(feats).__name__}")
    assert isinstance(feats, np.ndarray)
    require(feats.shape == (n, dim), where,
            f"returned shape {feats.shape}, expected (N, dim) = {(n, dim)}")
    require(feats.dtype == np.float32, where, f"returned dtype {feats.dtype}, expected float32")
    require(bool(np.all(np.isfinite(feats))), where, "returned non-finite values")
    norms = np.linalg.norm(feats.astype(np.float64), axis=1)
    empty = set(empty_rows)
    for i, nrm in enumerate(norms):
        if i in empty:
            require(abs(nrm) <= UNIT_ATOL or abs(nrm - 1.0) <= UNIT_ATOL, where,
                    f"row {i} (an empty mask) has norm {nrm:.4g}; expected 0 or 1")
        else:
            require(abs(nrm - 1.0) <= UNIT_ATOL, where,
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
    where = f"{backend_name(embedder)}.embed"
    require(isinstance(embedder, Embedder), backend_name(embedder), "is not a physgraph Embedder")
    frame = synthetic_frame() if frame is None else frame
    check_frame_input(frame, where)
    detections = synthetic_detections(frame) if detections is None else detections
    dim = call_checked(lambda: embedder.dim, f"{backend_name(embedder)}.dim")
    require(is_int(dim) and dim > 0, f"{backend_name(embedder)}.dim",
            f"must be a positive int, got {dim!r}")
    pristine = copy_frame(frame)
    feats = _check_features(call_checked(embedder.embed, where, frame, list(detections)),
                            len(detections), dim, where,
                            [i for i, d in enumerate(detections) if not d.mask.any()])
    frame_unchanged(pristine, frame, where)
    none = call_checked(embedder.embed, f"{where} (no detections)", frame, [])
    _check_features(none, 0, dim, f"{where} (no detections)")
    again = call_checked(embedder.embed, where, copy_frame(pristine), list(detections))
    require(np.allclose(again, feats, atol=atol), where,
            "not deterministic: two calls on the same input differ "
            f"(max |diff| {np.abs(np.asarray(again, np.float64) - feats).max():.3g})")
    if len(detections) > 1:
        rev = call_checked(embedder.embed, where, frame, list(detections)[::-1])
        _check_features(rev, len(detections), dim, f"{where} (reversed detections)")
        require(np.allclose(rev[::-1], feats, atol=atol), where,
                "row i must describe detection i: reversing the detections did not reverse "
                f"the rows (max |diff| {np.abs(rev[::-1] - feats).max():.3g})")
    H, W = frame.depth.shape
    hollow = Detection(np.zeros((H, W), bool), "empty", 0.5, (0, 0, 0, 0))
    with_empty = list(detections[:1]) + [hollow]
    _check_features(call_checked(embedder.embed, f"{where} (an empty mask)", frame, with_empty),
                    len(with_empty), dim, f"{where} (an empty mask)", [len(with_empty) - 1])
    return feats
