"""An example PhysGraph plugin: the ``depth_blobs`` detector.

It finds objects from depth alone: the pixels nearer than a depth quantile of the frame,
split where the depth jumps, grouped into connected components; each component of at
least ``min_area`` pixels is one detection. Simple, deterministic, and needs no weights:
enough to show every step of writing a plugin (config dataclass, backend class,
registration hook, entry point, tests with ``physgraph_core.testing``).

Use it with ``physgraph run detector=depth_blobs detector.min_area=20``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from physgraph_core.errors import ConfigError
from physgraph_core.hookspecs import hookimpl
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.types import Detection, Frame

__all__ = ["DepthBlobsConfig", "DepthBlobsDetector", "physgraph_register"]


@dataclass
class DepthBlobsConfig(PluginConfig):
    """``detector=depth_blobs``: every field is a Hydra override, e.g. ``detector.min_area=20``."""

    name: str = "depth_blobs"
    max_depth_quantile: float = 0.5  # keep pixels nearer than this quantile of valid depth
    min_area: int = 50  # pixels: smaller blobs are dropped
    depth_edge: float = 0.05  # relative depth jump between neighbours that separates blobs
    label: str = "object"


class DepthBlobsDetector(Detector):
    """Connected components of the near pixels of a depth image."""

    def __init__(self, cfg: DepthBlobsConfig) -> None:
        if not 0.0 < cfg.max_depth_quantile <= 1.0:
            raise ConfigError("detector.max_depth_quantile must be in (0, 1], "
                              f"got {cfg.max_depth_quantile!r}")
        if cfg.min_area < 1:
            raise ConfigError(f"detector.min_area must be >= 1, got {cfg.min_area!r}")
        if cfg.depth_edge <= 0:
            raise ConfigError(f"detector.depth_edge must be > 0, got {cfg.depth_edge!r}")
        self.cfg = cfg

    def detect(self, frame: Frame) -> list[Detection]:
        c = self.cfg
        depth = frame.depth
        valid = np.isfinite(depth) & (depth > 0)
        if not valid.any():
            return []
        threshold = float(np.quantile(depth[valid], c.max_depth_quantile))
        near = valid & (depth <= threshold)
        # cut between neighbours whose depths jump: two surfaces, not one blob
        d = np.where(valid, depth, 0.0).astype(np.float64)
        cut = np.zeros(depth.shape, bool)
        jump_y = np.abs(d[1:] - d[:-1]) > c.depth_edge * np.minimum(d[1:], d[:-1])
        jump_x = np.abs(d[:, 1:] - d[:, :-1]) > c.depth_edge * np.minimum(d[:, 1:], d[:, :-1])
        cut[:-1] |= jump_y
        cut[:, :-1] |= jump_x
        labels, n = ndimage.label(near & ~cut)
        if n == 0:
            return []
        areas = np.bincount(labels.ravel(), minlength=n + 1)
        out: list[Detection] = []
        for k in range(1, n + 1):
            if areas[k] < c.min_area:
                continue
            mask = labels == k
            # confidence grows with the blob's size relative to the minimum
            score = float(areas[k] / (areas[k] + c.min_area))
            out.append(Detection(mask, c.label, score, Detection.box_of(mask)))
        out.sort(key=lambda det: -det.area)
        return out


@hookimpl
def physgraph_register(registry) -> None:  # noqa: ANN001 - physgraph_core.registry.Registry
    """Declare this package's plugins; PhysGraph calls it through the entry point."""
    registry.register(
        kind="detector",
        name="depth_blobs",
        factory=DepthBlobsDetector,
        config=DepthBlobsConfig,
        description="Example plugin: connected blobs of pixels nearer than a depth quantile",
    )
