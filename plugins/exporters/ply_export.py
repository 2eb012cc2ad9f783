"""The ``ply`` exporter: the graph's points and Gaussians as PLY files common viewers open.

* ``<out>/ply/points.ply``: every part's observed points (a graph read back from JSON
  takes them from the run's ``geometry.npz``), coloured by part (the palette
  the viewer uses), with integer vertex properties ``object``, ``part`` and ``material``:
  indices into ``ply/index.json``, which names each (ids, labels, material names);
* ``<out>/ply/gaussians.ply`` (when the graph carries its map): every object's 3D
  Gaussians in the 3D Gaussian Splatting layout (``x y z``, ``nx ny nz`` = 0,
  ``f_dc_0..2`` the degree-0 SH colour, ``opacity`` as a logit, ``scale_0..2`` as logs of
  the standard deviations, ``rot_0..3`` a w-first unit quaternion) plus ``object``, so
  splat viewers open it as they open a trained 3DGS scene.

trimesh writes the files (binary little-endian); the folder is written in a temporary
sibling and renamed into place.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core import atomic
from physgraph_core.interfaces import Exporter, PluginConfig
from physgraph_core.point_sets import PointSets, export_points
from physgraph_core.types import Gaussians, SceneGraph

from .colors import rgba8
from .sim_model import safe_folder

POINTS_FILE = "points.ply"
GAUSSIANS_FILE = "gaussians.ply"
INDEX_FILE = "index.json"
SH_C0 = 0.28209479177387814  # the degree-0 spherical-harmonic constant 3DGS colours use


@dataclass
class PlyExporterConfig(PluginConfig):
    name: str = "ply"
    folder: str = "ply"
    gaussians: bool = True  # also gaussians.ply when the graph's objects carry Gaussians


def _vertices(points: np.ndarray, attributes: dict[str, np.ndarray],
              colors: np.ndarray | None = None) -> Any:
    import trimesh

    cloud = trimesh.Trimesh(vertices=points, faces=np.empty((0, 3), np.int64), process=False)
    if colors is not None:
        cloud.visual.vertex_colors = colors
    for key, values in attributes.items():
        cloud.vertex_attributes[key] = values
    return cloud


def points_cloud(graph: SceneGraph, points: PointSets
                 ) -> tuple[Any, dict[str, list[dict[str, str]]]]:
    """Every part's points with their object, part and material indices, and the index."""
    index: dict[str, list[dict[str, str]]] = {"objects": [], "parts": [], "materials": []}
    materials: dict[str, int] = {}
    rows, obj_ids, part_ids, mat_ids, colors = [], [], [], [], []
    for o, obj in enumerate(graph.objects):
        index["objects"].append({"id": obj.id, "label": obj.label})
        for part in obj.parts:
            pts = points.parts.get(part.id)
            if pts is None or not len(pts):
                continue
            k = len(index["parts"])
            index["parts"].append({"id": part.id, "label": part.label, "object": obj.id})
            m = materials.setdefault(part.material.name, len(materials))
            if m == len(index["materials"]):
                index["materials"].append({"name": part.material.name})
            n = len(pts)
            rows.append(np.asarray(pts, np.float32))
            obj_ids.append(np.full(n, o, np.int32))
            part_ids.append(np.full(n, k, np.int32))
            mat_ids.append(np.full(n, m, np.int32))
            colors.append(np.tile(np.array(rgba8(k), np.uint8), (n, 1)))
    if not rows:
        return None, index
    cloud = _vertices(np.concatenate(rows), {"object": np.concatenate(obj_ids),
                                             "part": np.concatenate(part_ids),
                                             "material": np.concatenate(mat_ids)},
                      np.concatenate(colors))
    return cloud, index


def splat_fields(g: Gaussians) -> dict[str, np.ndarray]:
    """3DGS vertex properties of Gaussians: log standard deviations and a w-first
    quaternion from each covariance's eigen-decomposition, a logit opacity, SH DC colour."""
    from scipy.spatial.transform import Rotation

    values, vectors = np.linalg.eigh(np.asarray(g.covariances, np.float64))
    vectors[np.linalg.det(vectors) < 0, :, 0] *= -1.0  # a rotation, not a reflection
    xyzw = Rotation.from_matrix(vectors).as_quat()
    opacity = np.clip(np.asarray(g.opacities, np.float64), 1e-6, 1 - 1e-6)
    fields = {f"f_dc_{i}": ((np.asarray(g.colors[:, i], np.float64) - 0.5) / SH_C0)
              for i in range(3)}
    fields["opacity"] = np.log(opacity / (1.0 - opacity))
    scales = np.log(np.sqrt(np.clip(values, 1e-12, None)))
    fields.update({f"scale_{i}": scales[:, i] for i in range(3)})
    wxyz = xyzw[:, [3, 0, 1, 2]]
    fields.update({f"rot_{i}": wxyz[:, i] for i in range(4)})
    return {k: v.astype(np.float32) for k, v in fields.items()}


def gaussians_cloud(graph: SceneGraph) -> Any:
    parts = [(o, obj.gaussians) for o, obj in enumerate(graph.objects)
             if obj.gaussians is not None and len(obj.gaussians)]
    if not parts:
        return None
    g = Gaussians.concat([gs for _, gs in parts])
    attrs = {f"n{a}": np.zeros(len(g), np.float32) for a in "xyz"}
    attrs.update(splat_fields(g))
    attrs["object"] = np.concatenate([np.full(len(gs), o, np.int32) for o, gs in parts])
    return _vertices(np.asarray(g.means, np.float32), attrs)


class PlyExporter(Exporter):
    """Writes ``<out_dir>/<folder>/points.ply``, ``gaussians.ply`` and ``index.json``."""

    def __init__(self, config: PlyExporterConfig | None = None) -> None:
        self.config = config or PlyExporterConfig()
        self.folder = safe_folder(self.config.folder, "ply")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        cloud, index = points_cloud(graph, export_points(graph, out_dir))
        splats = gaussians_cloud(graph) if self.config.gaussians else None
        final = Path(out_dir) / self.folder
        written = [INDEX_FILE]
        with atomic.atomic_dir(final) as tmp:
            atomic.write_json(tmp / INDEX_FILE, index)
            for name, mesh in ((POINTS_FILE, cloud), (GAUSSIANS_FILE, splats)):
                if mesh is not None:
                    atomic.write_bytes(tmp / name, mesh.export(file_type="ply"))
                    written.append(name)
        return [final / name for name in written]


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="exporter",
        name="ply",
        factory=PlyExporter,
        config=PlyExporterConfig,
        description="ply/points.ply (part points: colour, object, part, material) and "
                    "gaussians.ply (3DGS layout) for common point and splat viewers",
    )
