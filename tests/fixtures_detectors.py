"""Shared test fixtures (detectors backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def conformance_detector_yolo_world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """A tiny random-weight YOLO-World with its vocabulary baked in, box masks; skipped
    (with the reason) where ultralytics or a matching torchvision is missing, as in CI."""
    from test_yolo_world import build_tiny_yolo_world, require_ultralytics

    require_ultralytics()
    path = build_tiny_yolo_world(tmp_path_factory.mktemp("yolo_world") / "tiny_world.pt")
    return {"model_path": str(path), "imgsz": 256, "sam_backend": "box"}
