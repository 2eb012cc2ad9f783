"""Time the ``mujoco`` and ``urdf`` exporters on a synthetic 20-object scene (issue target:
under 30 s on a CPU). Not a test; prints the figures.

    .venv/bin/python scripts/bench_exporters.py [--objects 20] [--step 0.015] [--run RUN_DIR]

Each object is a cabinet with a body, a hinged door, a drawer, a handle on the drawer and a
knob on the door, its faces sampled on a regular grid of ``step`` metres (about what the
pipeline keeps of a depth scan). ``--run`` also times a pipeline run directory
(``scene_graph.json`` + ``geometry.npz``, e.g. from ``physgraph demo``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from physgraph_core.registry import Registry
from physgraph_core.testing.synthetic import box_surface_points
from physgraph_core.types import AABB, Joint, Material, ObjectNode, PartEdge, PartNode, SceneGraph

WOOD = Material("wood", 1.1e10, 0.3, 600.0)
STEEL = Material("steel", 2.0e11, 0.29, 7850.0)


def cabinet(k: int, step: float) -> ObjectNode:
    o = np.array([1.2 * (k % 5), 1.0 * (k // 5), 0.0])
    i = f"obj{k}"
    parts = [
        PartNode(f"{i}/body", "body", None, WOOD,
                 points=box_surface_points(o + [-0.4, -0.225, 0], o + [0.4, 0.225, 0.9], step)),
        PartNode(f"{i}/door", "door", Joint("revolute", np.array([0.0, 0, 1]),
                                            o + [-0.37, -0.235, 0.5], (0.0, 1.6)), WOOD,
                 points=box_surface_points(o + [-0.37, -0.245, 0.45], o + [0, -0.225, 0.85], step)),
        PartNode(f"{i}/drawer", "drawer", Joint("prismatic", np.array([0.0, -1, 0]),
                                                o + [0.2, -0.235, 0.3], (0.0, 0.35)), WOOD,
                 points=box_surface_points(o + [0.02, -0.245, 0.1], o + [0.37, -0.225, 0.4], step)),
        PartNode(f"{i}/handle", "handle", None, STEEL,
                 points=box_surface_points(o + [0.15, -0.28, 0.23], o + [0.25, -0.245, 0.27], step / 2)),
        PartNode(f"{i}/knob", "knob", Joint("revolute", np.array([0.0, -1, 0]),
                                            o + [-0.05, -0.26, 0.65], (-1.0, 1.0)), STEEL,
                 points=box_surface_points(o + [-0.07, -0.275, 0.63], o + [-0.03, -0.245, 0.67],
                                    step / 3)),
    ]
    edges = [PartEdge(f"{i}/handle", f"{i}/drawer", "attached to"),
             PartEdge(f"{i}/knob", f"{i}/door", "mounted on")]
    return ObjectNode(i, "cabinet", AABB(o + [-0.4, -0.28, 0], o + [0.4, 0.225, 0.9]), 30.0,
                      parts=parts, part_edges=edges)


def time_export(graph: SceneGraph, label: str) -> None:
    from physgraph_plugins import exporters

    registry = Registry()
    exporters.physgraph_register(registry=registry)
    n_parts = sum(len(o.parts) for o in graph.objects)
    n_pts = sum(len(p.points) for o in graph.objects for p in o.parts if p.points is not None)
    print(f"{label}: {len(graph.objects)} objects, {n_parts} parts, {n_pts} points")
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("mujoco", "urdf"):
            exporter = registry.create("exporter", {"name": name})
            t0 = time.perf_counter()
            files = exporter.export(graph, Path(tmp) / "run")
            dt = time.perf_counter() - t0
            size = sum(Path(f).stat().st_size for f in files) / 1e6
            print(f"  {name:7s} {dt:6.2f} s  ({len(files)} files, {size:.1f} MB, load check "
                  f"included)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", type=int, default=20)
    ap.add_argument("--step", type=float, default=0.015)
    ap.add_argument("--run", type=Path, default=None)
    args = ap.parse_args()
    time_export(SceneGraph([cabinet(k, args.step) for k in range(args.objects)],
                           provenance={"up": [0.0, 0.0, 1.0]}), "synthetic")
    if args.run is not None:
        from physgraph_core.point_sets import attach_points, load_points
        from physgraph_core.scene_io import load_graph

        graph = attach_points(load_graph(args.run / "scene_graph.json"),
                              load_points(args.run / "geometry.npz"))
        time_export(graph, str(args.run))


if __name__ == "__main__":
    main()
