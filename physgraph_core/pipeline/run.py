"""The whole method: perception -> reasoning -> graph, over a data source or a stream.

``SceneGraphBuilder`` is the incremental form: feed frames one at a time from Python
(``add_frame``), then ``finish()`` reasons about the mapped objects and returns the graph.
``build_scene_graph`` runs the same builder over a ``DataSource``. Stages exchange the
typed objects of ``physgraph_core.types``; backends come in already built
(``Components``), so this module never knows which plugins run.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..interfaces import DataSource, Detector, Embedder, MapBackend, PartSegmenter, Reasoner
from ..progress import progress_task
from ..types import Frame, SceneGraph
from .params import PipelineParams, check_params
from .perception import Perception, input_warnings
from .reasoning import reason_object
from .relations import object_edges

log = logging.getLogger(__name__)


@dataclass
class Components:
    """The backends one run uses."""

    detector: Detector
    embedder: Embedder
    map: MapBackend
    part_segmenter: PartSegmenter
    reasoner: Reasoner

    def need_ground_truth_ids(self) -> bool:
        """Whether a backend reads the frames' ground-truth id images (oracles do)."""
        return self.detector.needs_ground_truth or self.part_segmenter.needs_ground_truth


class SceneGraphBuilder:
    """Builds a scene graph from frames fed one at a time.

    Reasoning needs each object's key frames again; with ``frame_lookup`` (a data
    source's ``frame``) they are re-read at the end, else the builder keeps in memory
    exactly the frames some object still holds as a key frame candidate (at most
    ``keyframes.candidates`` per object), dropping the others as they are outranked.
    """

    def __init__(self, components: Components, params: PipelineParams | None = None,
                 up: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 1.0),
                 frame_lookup: Callable[[int], Frame] | None = None) -> None:
        self.components = components
        self.params = params or PipelineParams()
        check_params(self.params)
        self.up = np.asarray(up, dtype=np.float64)
        self.perception = Perception(components.detector, components.embedder,
                                     components.map, self.params.association,
                                     self.params.keyframes)
        self._lookup = frame_lookup
        self._kept: dict[int, Frame] = {}
        self._seen: set[int] = set()
        self.timings: dict[str, float] = {"perception_s": 0.0}
        self.run_info: dict[str, Any] = {}  # set by finish(): timings, reasoner usage
        self.detections: list[dict[str, Any]] = []  # set by finish(): per-frame detections

    def add_frame(self, frame: Frame) -> list[int]:
        """Map one frame; returns the object id of each kept detection."""
        if frame.index in self._seen:
            raise InputError("frame index was already fed to this builder (key frames are "
                             "looked up by index)", frame=frame.index)
        self._seen.add(frame.index)
        t0 = time.perf_counter()
        ids = self.perception.add_frame(frame)
        if self._lookup is None:
            self._kept[frame.index] = frame
            referenced = self.perception.keyframe_indices()
            for index in [i for i in self._kept if i not in referenced]:
                del self._kept[index]
        self.timings["perception_s"] += time.perf_counter() - t0
        return ids

    def _frame(self, index: int) -> Frame:
        if self._lookup is not None:
            return self._lookup(index)
        return self._kept[index]

    def finish(self, progress: bool = False) -> SceneGraph:
        """Noise removal and post-merge, reasoning per object, relations: the graph."""
        c, params = self.components, self.params
        tracked = self.perception.objects()
        t0 = time.perf_counter()
        objects = []
        fallbacks: list[dict[str, object]] = []
        with progress_task("physical reasoning", len(tracked), progress) as task:
            for obj in tracked:
                objects.append(reason_object(obj, self._frame, c.part_segmenter, c.reasoner,
                                             self.up, params.mass, fallbacks))
                task.advance()
        self.timings["reasoning_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        edges = object_edges(objects, c.reasoner, self.up)
        self.timings["graph_s"] = time.perf_counter() - t0
        # the graph keeps what the method computed; what varies between equal runs
        # (times, token and cache counts) goes to ``run_info`` (the run's provenance.json)
        provenance: dict[str, object] = {
            "perception": asdict(self.perception.stats),
            "params": asdict(params),
            "reasoner_fallbacks": fallbacks,
        }
        # each frame's detections and the object each went into: detections.json
        self.detections = self.perception.detection_records({o.id for o in tracked})
        self.run_info = {"timings": dict(self.timings),
                         "stage_seconds": dict(self.perception.stage_seconds)}
        for message in input_warnings(self.perception.stats, len(objects),
                                      self.perception.little_depth_sources):
            log.warning("physgraph: warning: %s", message)
        if fallbacks:  # a model reasoner's failed answers, each in the graph's provenance
            log.warning("physgraph: warning: %d reasoner answers fell back to the rules "
                        "(provenance: reasoner_fallbacks)", len(fallbacks))
        totals = c.reasoner.usage()
        if totals is not None:  # a model-backed reasoner's token and cost totals
            self.run_info["reasoner_usage"] = {k: v for k, v in totals.items()
                                               if k != "records"}
        return SceneGraph(objects, edges, provenance)


def build_scene_graph(source: DataSource, components: Components,
                      params: PipelineParams | None = None, progress: bool = True,
                      run_info: dict[str, Any] | None = None,
                      detections: list[dict[str, Any]] | None = None) -> SceneGraph:
    """Run every stage over ``source``; the graph's provenance records counts and
    parameters, ``run_info`` (when given) receives the timings and reasoner usage, and
    ``detections`` (when given) each frame's detections (``Perception.detection_records``)."""
    up = np.asarray(source.up, dtype=np.float64)
    source.load_gt_ids = components.need_ground_truth_ids()  # skip id images nobody reads
    builder = SceneGraphBuilder(components, params, up, frame_lookup=source.frame)
    with progress_task("perception", len(source), progress) as task:
        for frame in source:
            builder.add_frame(frame)
            task.advance()
    graph = builder.finish(progress)
    if run_info is not None:
        run_info.update(builder.run_info)
    if detections is not None:
        detections.extend(builder.detections)
    return graph


__all__ = ["Components", "SceneGraphBuilder", "build_scene_graph"]
