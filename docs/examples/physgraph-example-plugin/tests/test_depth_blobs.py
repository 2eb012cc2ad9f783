"""Tests of the depth_blobs detector with the PhysGraph conformance kit.

Run from this folder with ``python -m pytest`` (the package needs no install for the
first tests; the registry test needs ``pip install .`` so the entry point exists).
"""

from __future__ import annotations

import numpy as np
import pytest

from physgraph_core.errors import ConfigError
from physgraph_core.registry import load_registry
from physgraph_core.testing import (
    check_detector,
    check_plugin,
    synthetic_frame,
)
from physgraph_example_plugin import DepthBlobsConfig, DepthBlobsDetector


def test_honours_the_detector_contract():
    # masks, boxes, scores, labels, determinism, an empty frame: all in one call
    check_detector(DepthBlobsDetector(DepthBlobsConfig()), synthetic_frame(), min_detections=1)


def test_finds_the_cabinet():
    frame = synthetic_frame()
    dets = DepthBlobsDetector(DepthBlobsConfig()).detect(frame)
    cabinet = frame.gt_instances == 1
    best = max(dets, key=lambda d: (d.mask & cabinet).sum() / (d.mask | cabinet).sum())
    iou = (best.mask & cabinet).sum() / (best.mask | cabinet).sum()
    assert iou > 0.5, f"best blob overlaps the cabinet with IoU {iou:.2f}"


def test_min_area_drops_small_blobs():
    frame = synthetic_frame()
    every = DepthBlobsDetector(DepthBlobsConfig(min_area=1)).detect(frame)
    cutoff = min(d.area for d in every) + 1  # drops at least the smallest blob
    kept = DepthBlobsDetector(DepthBlobsConfig(min_area=cutoff)).detect(frame)
    assert all(d.area >= cutoff for d in kept)
    assert len(kept) < len(every)


def test_bad_config_names_the_key():
    with pytest.raises(ConfigError, match="max_depth_quantile"):
        DepthBlobsDetector(DepthBlobsConfig(max_depth_quantile=0.0))
    with pytest.raises(ConfigError, match="min_area"):
        DepthBlobsDetector(DepthBlobsConfig(min_area=0))


def test_registered_through_the_entry_point():
    registry = load_registry()
    if "depth_blobs" not in registry.names("detector"):
        pytest.skip("physgraph-example-plugin is not installed (pip install .)")
    assert registry.spec("detector", "depth_blobs").package == "physgraph-example-plugin"
    # built from its default config (plus an override) exactly as `physgraph run` builds it
    detector = check_plugin(registry, "detector", "depth_blobs", {"min_area": 20})
    assert detector.cfg.min_area == 20
    assert np.isclose(detector.cfg.max_depth_quantile, 0.5)
