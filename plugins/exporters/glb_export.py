"""The ``glb`` exporter: ``<out>/glb/scene.glb``, the part meshes in part colours for any
glTF viewer (Blender, three.js, a browser's model viewer).

Each part is the mesh the MuJoCo and URDF exporters build (``sim_model.part_shape``:
marching cubes of its points, else their hull, else its box) in the palette colour the
viewer and the PLY exporter give it; one glTF node per part, named ``<object id>/<part
id>``, carrying the labels and material in its extras (``index.json`` beside it says the
same). World frame of the input poses, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physgraph_core import atomic
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.types import SceneGraph

from .colors import rgba8
from .sim_model import MeshSettings, part_shape, safe_folder

SCENE_FILE = "scene.glb"
INDEX_FILE = "index.json"


@dataclass
class GlbExporterConfig(PluginConfig):
    name: str = "glb"
    folder: str = "glb"
    mesh_resolution: int = 32  # marching-cubes voxels along a part's longest extent
    mesh_min_points: int = 20  # fewer points: the convex hull


def part_meshes(graph: SceneGraph, settings: MeshSettings) -> list[tuple[str, object, dict]]:
    """(node name, coloured trimesh, extras) per part, in graph order."""
    import trimesh

    out = []
    k = 0
    for obj in graph.objects:
        for part in obj.parts:
            shape = part_shape(obj, part, settings)
            mesh = shape.mesh.copy() if shape.mesh is not None else trimesh.creation.box(
                extents=2 * shape.box_half,
                transform=trimesh.transformations.translation_matrix(shape.box_center))
            mesh.visual.face_colors = np.tile(np.array(rgba8(k), np.uint8), (len(mesh.faces), 1))
            extras = {"object_id": obj.id, "object_label": obj.label, "part_id": part.id,
                      "part_label": part.label, "material": part.material.name,
                      "shape": shape.kind}
            out.append((f"{obj.id}/{part.id}", mesh, extras))
            k += 1
    return out


class GlbExporter(Exporter):
    """Writes ``<out_dir>/<folder>/scene.glb`` and ``index.json``."""

    def __init__(self, config: GlbExporterConfig | None = None) -> None:
        self.config = config or GlbExporterConfig()
        c = self.config
        if c.mesh_resolution < 4 or c.mesh_min_points < 4:
            raise ValueError("exporter.glb.mesh_resolution and mesh_min_points must be >= 4")
        self.folder = safe_folder(c.folder, "glb")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        import trimesh

        settings = MeshSettings(resolution=self.config.mesh_resolution,
                                min_points=self.config.mesh_min_points)
        scene = trimesh.Scene()
        index = []
        for name, mesh, extras in part_meshes(graph, settings):
            mesh.metadata["extras"] = extras
            scene.add_geometry(mesh, node_name=name, geom_name=name)
            index.append({"node": name, **extras})
        final = Path(out_dir) / self.folder
        written = [INDEX_FILE] if not index else [SCENE_FILE, INDEX_FILE]  # glTF needs a node
        with atomic.atomic_dir(final) as tmp:
            if index:
                atomic.write_bytes(tmp / SCENE_FILE, scene.export(file_type="glb"))
            atomic.write_json(tmp / INDEX_FILE, {"nodes": index})
        return [final / name for name in written]


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="exporter",
        name="glb",
        factory=GlbExporter,
        config=GlbExporterConfig,
        description="glb/scene.glb: part meshes in part colours, one glTF node per part",
    )
