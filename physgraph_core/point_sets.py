"""Per-object and per-part 3D point sets on disk (``geometry.npz``, ``gt/points.npz``).

The scene-graph JSON carries no geometry; the point-based metrics (3D semantic and
instance segmentation, affordance IoU, functional-element recall) need it. One format
for both sides: a run writes ``RUN_DIR/geometry.npz`` from its map, the scene generator
writes ``SCENE_DIR/gt/points.npz`` sampled from the ground-truth meshes. Arrays are
float32 (N, 3) world points, stored under ``object/<id>`` and ``part/<id>`` with the ids
of the matching ``scene_graph.json``.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .atomic import write_bytes
from .errors import InputError

if TYPE_CHECKING:
    from .types import SceneGraph


@dataclass
class PointSets:
    """World points per object id and per part id."""

    objects: dict[str, np.ndarray] = field(default_factory=dict)
    parts: dict[str, np.ndarray] = field(default_factory=dict)


MIN_OPACITY = 0.1  # the paper's threshold for the Gaussians that make an object's AABB


def graph_points(graph: "SceneGraph") -> PointSets:
    """A run's geometry: each object's Gaussian means (opacity >= 0.1, as for its AABB)
    and each part's observed points, for ``RUN_DIR/geometry.npz``."""
    out = PointSets()
    for obj in graph.objects:
        if obj.gaussians is not None and len(obj.gaussians):
            keep = obj.gaussians.opacities >= MIN_OPACITY
            out.objects[obj.id] = np.asarray(obj.gaussians.means[keep], np.float32)
        for part in obj.parts:
            if part.points is not None and len(part.points):
                out.parts[part.id] = np.asarray(part.points, np.float32)
    return out


def attach_points(graph: "SceneGraph", points: PointSets) -> "SceneGraph":
    """Give each part of a graph read back from JSON (which carries no points) its points
    from ``points`` (a run's ``geometry.npz``), for exporters that mesh them; returns it."""
    for obj in graph.objects:
        for part in obj.parts:
            if part.id in points.parts:
                part.points = points.parts[part.id]
    return graph


GEOMETRY_FILE = "geometry.npz"  # a run folder's point file (RUN_DIR/geometry.npz)


def export_points(graph: "SceneGraph", out_dir: Path) -> PointSets:
    """The points an exporter draws: the graph's own, or, for a graph read back from
    ``scene_graph.json`` (which carries none), the run folder's ``geometry.npz``."""
    points = graph_points(graph)
    geometry = Path(out_dir) / GEOMETRY_FILE
    empty = not any(len(v) for v in points.parts.values()) and not any(
        len(v) for v in points.objects.values())
    return load_points(geometry) if empty and geometry.is_file() else points


def save_points(path: Path, points: PointSets) -> Path:
    """Write ``points`` atomically as an uncompressed-deterministic ``.npz``.

    Entries are written in sorted key order with a fixed timestamp, so equal inputs give
    byte-identical files (the benchmark suites are compared byte for byte).
    """
    arrays: dict[str, np.ndarray] = {}
    for prefix, table in (("object", points.objects), ("part", points.parts)):
        for key, arr in table.items():
            a = np.asarray(arr, dtype=np.float32).reshape(-1, 3)
            arrays[f"{prefix}/{key}"] = a
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return write_bytes(Path(path), buf.getvalue())


def load_points(path: Path) -> PointSets:
    """Read a point-set file; names the file and entry on bad content."""
    path = Path(path)
    if not path.is_file():
        raise InputError("point-set file not found", path=path)
    out = PointSets()
    try:
        with np.load(path, allow_pickle=False) as data:
            for name in data.files:
                prefix, _, key = name.partition("/")
                arr = np.asarray(data[name], dtype=np.float32)
                if arr.ndim != 2 or arr.shape[1] != 3 or not np.isfinite(arr).all():
                    raise InputError("expected finite (N, 3) points", path=path, field=name)
                if prefix == "object":
                    out.objects[key] = arr
                elif prefix == "part":
                    out.parts[key] = arr
                else:
                    raise InputError("entries must be named object/<id> or part/<id>",
                                     path=path, field=name)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"unreadable point-set file: {exc}", path=path) from exc
    return out


__all__ = ["PointSets", "graph_points", "load_points", "save_points"]
