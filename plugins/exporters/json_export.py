"""The ``json`` exporter: ``scene_graph.json``, the format external tools read.

The file follows ``physgraph_core/schemas/scene_graph.schema.json`` (see
``docs/scene-graph-format.md``) and is written atomically by ``scene_io.save_graph``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.scene_io import save_graph
from physgraph_core.types import SceneGraph


@dataclass
class JsonExporterConfig(PluginConfig):
    """``filename`` is a bare file name inside the run directory; ``indent`` for json.dumps."""

    filename: str = "scene_graph.json"
    indent: int = 2


def _safe_filename(name: str) -> str:
    """Refuse names with folders or ``..``: an exporter never writes outside ``out_dir``."""
    if not name or name in (".", "..") or Path(name).name != name or "\\" in name:
        raise ConfigError(f"exporter.json.filename must be a bare file name, got {name!r}")
    return name


class JsonExporter(Exporter):
    """Writes the scene graph as ``<out_dir>/<filename>``."""

    def __init__(self, config: JsonExporterConfig | None = None) -> None:
        self.config = config or JsonExporterConfig(name="json")
        self.filename = _safe_filename(self.config.filename)

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        return [save_graph(graph, Path(out_dir) / self.filename, indent=self.config.indent)]


def register(registry) -> None:
    registry.register(
        kind="exporter",
        name="json",
        factory=JsonExporter,
        config=JsonExporterConfig,
        description="scene_graph.json (schema 1.0): objects, parts, joints, materials, edges",
    )
