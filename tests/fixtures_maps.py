"""Shared test fixtures (maps backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them.

The map backends need no model, so there are no conformance overrides; the fixtures
here are the synthetic views ``tests/test_maps.py`` lifts, merges and renders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from physgraph_core.testing import synthetic_detections, synthetic_feature, synthetic_frame
from physgraph_core.types import AABB, Detection, Frame, Intrinsics

MAP_NAMES = ("gaussian", "points", "tsdf")


@dataclass
class MapView:
    """One frame and the detection of one object in it."""

    frame: Frame
    detection: Detection


@pytest.fixture(scope="session")
def cabinet_views() -> list[MapView]:
    """The synthetic cabinet (exact depth, 160x120) from two sides: +15 and -20 degrees."""
    out = []
    for i, angle in enumerate((15.0, -20.0)):
        frame = synthetic_frame(160, 120, angle_deg=angle, index=i)
        out.append(MapView(frame, synthetic_detections(frame)[0]))
    return out


@pytest.fixture(scope="session")
def map_feature() -> np.ndarray:
    return synthetic_feature(8)


@dataclass
class DemoViews:
    """Rendered frames of the demo scene with the ground-truth boxes of its objects."""

    frames: list[Frame]
    boxes: dict[int, AABB]
    labels: dict[int, str]


@pytest.fixture(scope="session")
def demo_views() -> DemoViews:
    """The demo scene (seed 0), 4 frames at 160x120, rendered with exact depth."""
    from physgraph_bench.synth import build_demo_scene, render_frame

    spec = build_demo_scene(0, n_frames=4, width=160, height=120)
    K: Intrinsics = spec.intrinsics
    frames = []
    for i, pose in enumerate(spec.poses):
        rgb, depth, inst, part = render_frame(spec, pose)
        frames.append(Frame(i, rgb, depth, K, pose, source="demo",
                            gt_instances=inst.astype(np.int32), gt_parts=part.astype(np.int32)))
    gt = spec.ground_truth()
    boxes = {int(o.id): o.aabb for o in gt.objects}
    labels = {int(o.id): o.label for o in gt.objects}
    return DemoViews(frames, boxes, labels)
