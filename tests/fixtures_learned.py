"""Shared test fixtures (learned backends): a tiny PerceptionNet export and the
conformance overrides (``conformance_<kind>_<name>``) that point at it.

No trained weights ship yet, so the tests run a random-init PerceptionNet (the real
EfficientNet-Lite0 architecture with its heads, no ImageNet weights) exported to ONNX at a
small fixed input, 96x72, once per test session (about 3 s). Its foreground bias is set
high so the detector finds instances on any frame (random offsets then cut the frame into
a few blocks); its class heads are near-uniform, i.e. unsure, which is what the reasoner's
fallback tests rely on. Behaviour under confident outputs is tested by replacing the
runtime's outputs (``tests/test_learned_backends.py``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

LEARNED_SIZE = (96, 72)  # (w, h) of the tiny export's fixed input
FOREGROUND_BIAS = 3.0  # sigmoid(3) = 0.95: every pixel is foreground


@pytest.fixture(scope="session")
def tiny_learned_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random-init PerceptionNet exported to ONNX at ``LEARNED_SIZE`` (seeded)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnxruntime")
    pytest.importorskip("efficientnet_lite_pytorch")
    from physgraph_plugins.learned.export import export_onnx
    from physgraph_plugins.learned.model import PerceptionNet

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        net = PerceptionNet(None).eval()
        with torch.no_grad():
            net.instance_head.out.bias[0] = FOREGROUND_BIAS
        path = tmp_path_factory.mktemp("learned") / "perception.onnx"
        export_onnx(net, path, size=LEARNED_SIZE)
    finally:
        torch.set_num_threads(threads)
    return path


def learned_overrides(path: Path) -> dict[str, Any]:
    """The config fields that point a learned backend at ``path`` (one thread)."""
    return {"model": str(path), "threads": 1}


@pytest.fixture
def conformance_detector_learned(tiny_learned_model: Path) -> dict[str, Any]:
    return learned_overrides(tiny_learned_model)


@pytest.fixture
def conformance_embedder_learned(tiny_learned_model: Path) -> dict[str, Any]:
    return learned_overrides(tiny_learned_model)


@pytest.fixture
def conformance_part_segmenter_learned(tiny_learned_model: Path) -> dict[str, Any]:
    return learned_overrides(tiny_learned_model)


@pytest.fixture
def conformance_reasoner_learned_rules(tiny_learned_model: Path) -> dict[str, Any]:
    return learned_overrides(tiny_learned_model)
