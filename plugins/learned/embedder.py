"""``embedder=learned``: masked average pooling of PerceptionNet's backbone features.

Why: association across frames needs a descriptor that stays put under viewpoint and
lighting and tells neighbouring objects apart. The paper pools CLIP/DINO features over
each mask (MAP); those models cannot be downloaded here, but PerceptionNet's stride-16
backbone features (ImageNet-pretrained EfficientNet-Lite0, fine-tuned on our frames) are
computed anyway for the detector, so pooling them costs one matrix product per mask and
no second network.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Embedder
from physgraph_core.types import Detection, Frame

from .detector import LearnedConfig
from .runtime import get_runtime

__all__ = ["LearnedEmbedder", "LearnedEmbedderConfig", "register"]


@dataclass
class LearnedEmbedderConfig(LearnedConfig):
    name: str = "learned"


class LearnedEmbedder(Embedder):
    """One unit row per detection: MAP of the model's ``features`` over its mask."""

    def __init__(self, cfg: LearnedEmbedderConfig) -> None:
        self.cfg = cfg
        self.runtime = get_runtime(cfg.model, threads=cfg.threads, key="embedder.model")
        if self.runtime.feature_dim < 1:
            raise ConfigError(f"embedder.model: {self.runtime.path} does not declare the "
                              "channel count of its features output; re-export it")

    @property
    def dim(self) -> int:
        return self.runtime.feature_dim

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        out = np.zeros((len(detections), self.dim), np.float32)
        if not detections:
            return out
        outputs = self.runtime.outputs(frame)
        for i, det in enumerate(detections):
            if det.mask.any():
                out[i] = outputs.embedding(det.mask)
        return out


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="learned",
        factory=LearnedEmbedder,
        config=LearnedEmbedderConfig,
        requires=("onnxruntime",),
        description="Masked average pooling of PerceptionNet's stride-16 backbone features "
                    "(shares the detector's forward pass)",
    )
