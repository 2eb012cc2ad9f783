"""Several embedders as one: weighted concatenation of their unit features.

Member ``i`` (weight ``w_i``) contributes its unit row scaled by ``sqrt(w_i / sum(w))``.
The concatenation then has unit norm, and the cosine of two concatenations is
``sum_i (w_i / sum(w)) * cos_i``: **the weighted mean of the member cosines**. So the
association threshold keeps its meaning, and the paper's CLIP + DINO pairing is
``members=[{name: clip, ...}, {name: dino, ...}]``. A member that returns a zero row
(an empty mask) drops out of that row, which is then re-normalised.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.toolkit.features import l2_normalize
from physgraph_core.types import Detection, Frame


@dataclass
class CombinedConfig(PluginConfig):
    name: str = "combined"
    # Each member is a full embedder config: {name: dino, model_path: ..., ...}.
    members: list[dict[str, Any]] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)  # one per member; empty = equal


class CombinedEmbedder(Embedder):
    """Concatenation of member embedders, weighted so cosines average by the weights."""

    def __init__(self, cfg: CombinedConfig) -> None:
        from physgraph_core.registry import load_registry

        if not cfg.members:
            raise ConfigError("embedder.members is empty: list the embedders to combine, "
                              "e.g. embedder.members=[{name:color_hist},{name:visual}]")
        weights = list(cfg.weights) or [1.0] * len(cfg.members)
        if len(weights) != len(cfg.members):
            raise ConfigError(f"embedder.weights has {len(weights)} values for "
                              f"{len(cfg.members)} members")
        if min(weights) < 0 or sum(weights) <= 0:
            raise ConfigError(f"embedder.weights must be >= 0 with a positive sum, got {weights}")
        registry = load_registry()
        self.members: list[Embedder] = []
        for i, member in enumerate(cfg.members):
            key = f"embedder.members[{i}]"
            try:
                self.members.append(registry.create("embedder", dict(member), key=key))
            except ConfigError as exc:
                if str(exc).startswith(key):
                    raise
                # The member names its own keys (embedder.model_path): say which member.
                raise ConfigError(f"{key} ({member.get('name')}): {exc}") from None
        total = float(sum(weights))
        self.scales = [float(np.sqrt(w / total)) for w in weights]
        self.cfg = cfg

    @property
    def dim(self) -> int:
        return sum(m.dim for m in self.members)

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        parts = [s * np.asarray(m.embed(frame, detections), np.float32)
                 for m, s in zip(self.members, self.scales)]
        return l2_normalize(np.concatenate(parts, axis=1))


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="combined",
        factory=CombinedEmbedder,
        config=CombinedConfig,
        description="Weighted concatenation of other embedders (cosine = weighted mean)",
    )
