"""The ``oracle`` detector: masks and labels from the ground truth, for ablations.

Each object id in the frame's ground-truth instance image becomes one detection with
score 1, labelled with that object's category from the ground-truth scene graph and
carrying the id as its ``track_id`` (so association never fuses two GT objects). It
isolates the later stages from detection errors (``detector=oracle`` rows of the
benchmark). Needs ground-truth ids (``gt/instances/`` of a scene folder).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from physgraph_core.errors import InputError
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.types import Detection, Frame


@dataclass
class OracleDetectorConfig(PluginConfig):
    name: str = "oracle"
    scene_graph: Optional[str] = None  # GT graph for labels; None: <scene>/gt/scene_graph.json
    min_pixels: int = 20  # instances covering fewer pixels are not reported
    erode: int = 0  # pixels eroded off each mask (0: exact GT masks)


@functools.lru_cache(maxsize=8)
def _labels(path: str) -> dict[int, str]:
    from physgraph_core.scene_io import load_graph

    graph = load_graph(Path(path))
    out: dict[int, str] = {}
    for obj in graph.objects:
        try:
            out[int(obj.id)] = obj.label
        except ValueError:
            continue
    return out


class OracleDetector(Detector):
    """Ground-truth instances as detections."""

    needs_ground_truth = True  # the pipeline then has the reader decode gt/instances

    def __init__(self, cfg: OracleDetectorConfig | None = None) -> None:
        self.cfg = cfg or OracleDetectorConfig()
        if self.cfg.min_pixels < 1 or self.cfg.erode < 0:
            raise ValueError("detector.min_pixels must be >= 1 and detector.erode >= 0")

    def _graph_path(self, frame: Frame) -> Path | None:
        if self.cfg.scene_graph:
            return Path(self.cfg.scene_graph)
        if frame.source:  # scene folder: <root>/rgb/NNNNNN.png -> <root>/gt/scene_graph.json
            candidate = Path(frame.source).parent.parent / "gt" / "scene_graph.json"
            if candidate.is_file():
                return candidate
        return None

    def detect(self, frame: Frame) -> list[Detection]:
        ids = frame.gt_instances
        if ids is None:
            raise InputError("detector=oracle needs ground-truth instance ids "
                             "(gt/instances/ in a scene folder); this frame has none",
                             path=frame.source or None, frame=frame.index)
        path = self._graph_path(frame)
        labels = _labels(str(path)) if path is not None else {}
        values, counts = np.unique(ids[ids > 0], return_counts=True)
        out = []
        for oid, n in zip(values.tolist(), counts.tolist()):
            if n < self.cfg.min_pixels:
                continue
            mask = ids == oid
            if self.cfg.erode:
                import cv2

                kernel = np.ones((2 * self.cfg.erode + 1,) * 2, np.uint8)
                mask = cv2.erode(mask.astype(np.uint8), kernel).astype(bool)
                if mask.sum() < self.cfg.min_pixels:
                    continue
            out.append(Detection(mask=mask, label=labels.get(int(oid), "object"), score=1.0,
                                 box=Detection.box_of(mask), track_id=int(oid)))
        return out


def register(registry) -> None:  # noqa: ANN001
    registry.register(kind="detector", name="oracle", factory=OracleDetector,
                      config=OracleDetectorConfig,
                      description="ground-truth instance masks and labels (ablations; needs "
                                  "gt/instances)")
