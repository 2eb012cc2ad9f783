"""The whole method over one data source: perception -> reasoning -> graph.

Stages exchange the typed objects of ``physgraph_core.types``; backends come in
already built (``Components``), so this module never knows which plugins run.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from ..interfaces import DataSource, Detector, Embedder, MapBackend, PartSegmenter, Reasoner
from ..types import SceneGraph
from .params import PipelineParams
from .perception import Perception
from .reasoning import reason_object
from .relations import object_edges


@dataclass
class Components:
    """The backends one run uses."""

    detector: Detector
    embedder: Embedder
    map: MapBackend
    part_segmenter: PartSegmenter
    reasoner: Reasoner


def _progress(enabled: bool) -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), disable=not enabled, transient=False)


def build_scene_graph(source: DataSource, components: Components, params: PipelineParams | None = None,
                      progress: bool = True) -> SceneGraph:
    """Run every stage; the graph's provenance records counts and stage times."""
    params = params or PipelineParams()
    up = np.asarray(getattr(source, "up", np.array([0.0, 0.0, 1.0])), dtype=np.float64)
    perception = Perception(components.detector, components.embedder, components.map,
                            params.association, params.keyframes)
    timings: dict[str, float] = {}
    with _progress(progress) as bar:
        t0 = time.perf_counter()
        task = bar.add_task("perception", total=len(source))
        for frame in source:
            perception.add_frame(frame)
            bar.advance(task)
        tracked = perception.objects()
        timings["perception_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        task = bar.add_task("physical reasoning", total=len(tracked))
        objects = []
        for obj in tracked:
            objects.append(reason_object(obj, source.frame, components.part_segmenter,
                                         components.reasoner, up, params.mass))
            bar.advance(task)
        timings["reasoning_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    edges = object_edges(objects, components.reasoner, up)
    timings["graph_s"] = time.perf_counter() - t0
    provenance: dict[str, object] = {
        "perception": asdict(perception.stats),
        "timings": timings,
        "params": asdict(params),
    }
    return SceneGraph(objects, edges, provenance)
