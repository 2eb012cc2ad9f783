"""The ``rerun`` exporter: ``<out>/rerun/scene.rrd``, a recording the rerun viewer opens
(``rerun scene.rrd``), as users of ConceptGraphs inspect their maps.

Entities (ids escaped with ``rerun.escape_entity_path_part``):

* ``world/objects/<object>/parts/<part>``: the part's points (``Points3D``; a graph read
  back from JSON takes them from the run's ``geometry.npz``) in its part colour (the palette of the viewer, PLY and GLB exporters), with its label;
* ``world/objects/<object>/box``: the object's AABB (``Boxes3D``) labelled with its label
  and mass;
* ``world/joints/<part>``: each joint axis as an arrow (``Arrows3D``) from its origin,
  revolute red, prismatic blue;
* ``graph``: the object graph (``GraphNodes`` = objects, ``GraphEdges`` = relations);
* ``world/camera`` on the ``frame`` timeline, when the graph's provenance names the scene
  it was built from (a run does): every ``frame_stride``-th camera pose (``Transform3D``)
  with its intrinsics (``Pinhole``), RGB (``image``) and metric depth (``depth``), and
  the frame's detections (``image/detections``, ``Boxes2D``: one box per detection,
  labelled ``<label> -> object <id>``, ``class_ids`` the object id, 65535 for one dropped
  or removed as noise) from the run's ``detections.json``, when the run folder has one.

Everything but the camera is static. The file is written into a temporary folder renamed
into place. Needs ``rerun-sdk`` (``pip install 'physgraph[rerun]'``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core import atomic
from physgraph_core.interfaces import DataSource, Exporter, PluginConfig
from physgraph_core.optional import require
from physgraph_core.point_sets import PointSets, export_points
from physgraph_core.types import SceneGraph

from .colors import rgba8
from .scene_source import scene_source
from .sim_model import safe_folder

RRD_FILE = "scene.rrd"
DETECTIONS_FILE = "detections.json"  # written by a run before its exporters
NO_OBJECT = 65535  # the class id (uint16) of a detection that joined no graph object
_JOINT_RGBA = {"revolute": (214, 39, 40, 255), "prismatic": (31, 119, 180, 255)}


@dataclass
class RerunExporterConfig(PluginConfig):
    name: str = "rerun"
    folder: str = "rerun"
    frames: bool = True  # log the source frames when the graph says where they are
    frame_stride: int = 5  # every n-th frame (RGB and depth make the file large)
    axis_length_m: float = 0.3  # drawn length of a joint arrow


def _path(*parts: str) -> str:
    import rerun as rr

    return "/".join(rr.escape_entity_path_part(p) for p in parts)


def log_graph(rec: Any, graph: SceneGraph, points: PointSets, axis_length: float) -> None:
    """The static scene: part points, object boxes, joint arrows, the object graph."""
    import rerun as rr

    k = 0
    for obj in graph.objects:
        base = f"world/objects/{_path(obj.id)}"
        half = (np.asarray(obj.aabb.max) - np.asarray(obj.aabb.min)) / 2
        rec.log(f"{base}/box", rr.Boxes3D(centers=[np.asarray(obj.aabb.min) + half],
                                          half_sizes=[half],
                                          labels=[f"{obj.label} ({obj.mass_kg:.2f} kg)"]),
                static=True)
        for part in obj.parts:
            pts = points.parts.get(part.id)
            if pts is not None and len(pts):
                rec.log(f"{base}/parts/{_path(part.id)}",
                        rr.Points3D(np.asarray(pts, np.float32), colors=[rgba8(k)],
                                    labels=[part.label]), static=True)
            k += 1
            j = part.joint
            if j is not None:
                axis = np.asarray(j.axis, float)
                axis = axis / (np.linalg.norm(axis) or 1.0)
                rec.log(f"world/joints/{_path(part.id)}",
                        rr.Arrows3D(origins=[np.asarray(j.origin, float)],
                                    vectors=[axis * axis_length],
                                    colors=[_JOINT_RGBA.get(j.type, (0, 0, 0, 255))],
                                    labels=[f"{part.label} ({j.type})"]), static=True)
    ids = [o.id for o in graph.objects]
    if ids:
        rec.log("graph", rr.GraphNodes(node_ids=ids, labels=[o.label for o in graph.objects]),
                static=True)
        known = set(ids)
        edges = [(e.source, e.target) for e in graph.edges
                 if e.source in known and e.target in known]
        if edges:
            rec.log("graph", rr.GraphEdges(edges=edges, graph_type="directed"), static=True)


def read_detections(path: Path) -> dict[int, list[dict[str, Any]]]:
    """Frame index -> its detections, from a run's ``detections.json`` (none: {})."""
    from physgraph_core.scene_io import read_json

    if not path.is_file():
        return {}
    data = read_json(path)
    frames = data.get("frames") if isinstance(data, dict) else None
    return {int(f["frame"]): list(f.get("detections") or []) for f in frames or []
            if isinstance(f, dict) and "frame" in f}


def log_frames(rec: Any, source: DataSource, stride: int,
               detections: dict[int, list[dict[str, Any]]] | None = None) -> int:
    """Every ``stride``-th frame of ``source`` on the ``frame`` timeline, with its
    ``detections`` (by frame index); returns how many frames."""
    import rerun as rr

    detections = detections or {}
    n = 0
    for i in range(0, len(source), max(1, stride)):
        f = source.frame(i)
        rec.set_time("frame", sequence=int(f.index))
        pose = np.asarray(f.pose, float)
        rec.log("world/camera", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
        K = f.intrinsics
        rec.log("world/camera", rr.Pinhole(image_from_camera=K.matrix(),
                                           resolution=[K.width, K.height],
                                           camera_xyz=rr.ViewCoordinates.RDF))  # OpenCV axes
        rec.log("world/camera/image", rr.Image(f.rgb))
        rec.log("world/camera/depth", rr.DepthImage(np.asarray(f.depth, np.float32), meter=1.0))
        dets = detections.get(int(f.index), [])
        if dets:
            rec.log("world/camera/image/detections", rr.Boxes2D(
                array=np.asarray([d["box"] for d in dets], np.float32),
                array_format=rr.Box2DFormat.XYXY,
                labels=[f"{d['label']} -> object {d['object']}" for d in dets],
                class_ids=[int(d["object"]) if str(d.get("object")).isdigit()
                           and int(d["object"]) < NO_OBJECT else NO_OBJECT for d in dets]))
        n += 1
    return n


class RerunExporter(Exporter):
    """Writes ``<out_dir>/<folder>/scene.rrd`` (see the module docstring)."""

    def __init__(self, config: RerunExporterConfig | None = None) -> None:
        self.config = config or RerunExporterConfig()
        c = self.config
        if c.frame_stride < 1 or not c.axis_length_m > 0:
            raise ValueError("exporter.rerun.frame_stride must be >= 1 and axis_length_m > 0")
        self.folder = safe_folder(c.folder, "rerun")
        require("rerun", "exporter 'rerun'")

    def export(self, graph: SceneGraph, out_dir: Path) -> list[Path]:
        import rerun as rr

        final = Path(out_dir) / self.folder
        with atomic.atomic_dir(final) as tmp:
            rec = rr.RecordingStream("physgraph", recording_id="physgraph-scene")
            rec.save(str(tmp / RRD_FILE))
            log_graph(rec, graph, export_points(graph, out_dir), self.config.axis_length_m)
            source = scene_source(graph, "rerun export") if self.config.frames else None
            if source is not None:
                log_frames(rec, source, self.config.frame_stride,
                           read_detections(Path(out_dir) / DETECTIONS_FILE))
            rec.flush()
            rec.disconnect()
        return [final / RRD_FILE]


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="exporter",
        name="rerun",
        factory=RerunExporter,
        config=RerunExporterConfig,
        description="rerun/scene.rrd: part points, boxes, joint arrows, the object graph "
                    "and the camera frames (RGB, depth, poses, detections) for the rerun "
                    "viewer",
        requires=("rerun",),
    )
