"""The data a graph was built from, for exporters that show it (the rerun recording's
frames, the viewer's camera path): the graph's provenance names its dataset config."""

from __future__ import annotations

import logging

from physgraph_core.interfaces import DataSource
from physgraph_core.types import SceneGraph

log = logging.getLogger(__name__)


def scene_source(graph: SceneGraph, user: str) -> DataSource | None:
    """The data source of the graph's provenance ``config.dataset``, or None when the graph
    does not say, the data is not there any more (a warning naming ``user``), or the
    dataset is a collection of scenes (one graph per scene, no single camera)."""
    from physgraph_core.errors import PhysGraphError
    from physgraph_core.registry import load_registry

    node = (graph.provenance.get("config") or {}).get("dataset")
    if not isinstance(node, dict) or not node.get("name"):
        return None
    try:
        source = load_registry().create("dataset", node, "dataset")
    except PhysGraphError as exc:
        log.warning("physgraph: warning: %s without the frames: %s", user, exc)
        return None
    return source if isinstance(source, DataSource) else None
