"""Write a synthetic scene as a scene folder (the project's documented input format).

The folder is written into a temporary sibling and renamed into place at the end, so a
crash or an interrupt never leaves a half-written scene that a later run would trust.
Output bytes depend only on the scene spec, so one seed always gives identical files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..atomic import atomic_dir
from ..types import SceneGraph
from .render import render_frame
from .scene import SceneSpec

DEPTH_SCALE = 1000.0  # depth PNG value / DEPTH_SCALE = metres
SCHEMA_VERSION = "1.0"


def _r(x: float) -> float:
    """Round for stable, readable JSON (micrometre / microgram level)."""
    return round(float(x), 6)


def _vec(v: np.ndarray) -> list[float]:
    return [_r(x) for x in np.asarray(v, dtype=np.float64).tolist()]


def scene_graph_to_json(graph: SceneGraph) -> dict[str, Any]:
    """The output-contract dict of a scene graph (ids as strings, joints in world)."""
    objects = []
    for obj in graph.objects:
        parts = []
        for p in obj.parts:
            joint = None if p.joint is None else {
                "type": p.joint.type, "axis": _vec(p.joint.axis),
                "origin": _vec(p.joint.origin), "limits": [_r(x) for x in p.joint.limits]}
            m = p.material
            parts.append({"id": p.id, "label": p.label, "joint": joint, "material": {
                "name": m.name, "youngs_modulus_pa": _r(m.youngs_modulus_pa),
                "poisson_ratio": _r(m.poisson_ratio), "density_kg_m3": _r(m.density_kg_m3)}})
        objects.append({"id": obj.id, "label": obj.label,
                        "aabb": {"min": _vec(obj.aabb.min), "max": _vec(obj.aabb.max)},
                        "mass_kg": _r(obj.mass_kg), "parts": parts})
    edges = [{"source": e.source, "target": e.target, "relation": e.relation}
             for e in graph.edges]
    return {"schema_version": SCHEMA_VERSION, "objects": objects, "edges": edges}


def _scene_json(spec: SceneSpec) -> dict[str, Any]:
    k = spec.intrinsics
    return {
        "format": "physgraph-scene", "version": 1,
        "intrinsics": {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy,
                       "cx": k.cx, "cy": k.cy},
        "depth_scale": DEPTH_SCALE, "up": [float(x) for x in spec.up],
        "frames": spec.n_frames, "rgb_ext": ".png",
    }


def _imwrite(path: Path, image: np.ndarray) -> None:
    """cv2.imwrite that fails loudly instead of returning False."""
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write image {path}")


def _write_frame(root: Path, index: int, spec: SceneSpec, pose: np.ndarray) -> None:
    """Render frame ``index`` and write its rgb, depth and GT id images."""
    rgb, depth, inst, part = render_frame(spec, pose, spec.intrinsics)
    name = f"{index:06d}.png"
    depth_png = np.clip(np.round(depth * DEPTH_SCALE), 0, 65535).astype(np.uint16)
    _imwrite(root / "rgb" / name, np.ascontiguousarray(rgb[..., ::-1]))
    _imwrite(root / "depth" / name, depth_png)
    _imwrite(root / "gt" / "instances" / name, inst)
    _imwrite(root / "gt" / "parts" / name, part)


def _poses_text(poses: list[np.ndarray]) -> str:
    return "".join(" ".join(f"{v:.9g}" for v in np.asarray(p, float).reshape(-1)) + "\n"
                   for p in poses)


def write_scene(scene_spec: SceneSpec, out_dir: str | Path, n_frames: int | None = None,
                width: int | None = None, height: int | None = None, progress: bool = True,
                overwrite: bool = True) -> Path:
    """Render ``scene_spec`` into the scene folder ``out_dir`` atomically; returns the path.

    ``n_frames``/``width``/``height`` override the spec's camera (the trajectory is
    resampled, intrinsics rescaled). An existing folder is replaced only on success, and
    only when ``overwrite``.
    """
    out = Path(out_dir)
    spec = scene_spec.with_camera(n_frames, width, height)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        for sub in ("rgb", "depth", "gt/instances", "gt/parts"):
            (tmp / sub).mkdir(parents=True)
        _write_json(tmp / "scene.json", _scene_json(spec))
        (tmp / "poses.txt").write_text(_poses_text(spec.poses), encoding="utf-8")
        _write_json(tmp / "gt" / "scene_graph.json", scene_graph_to_json(spec.ground_truth()))
        _render_all(tmp, spec, progress)
    return out


def _write_json(path: Path, obj: dict[str, Any]) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")


def _render_all(root: Path, spec: SceneSpec, progress: bool) -> None:
    """Write every frame, with a rich progress bar when asked."""
    poses = spec.poses
    if not progress:
        for i, pose in enumerate(poses):
            _write_frame(root, i, spec, pose)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
        TimeRemainingColumn

    columns = (TextColumn("rendering synthetic scene"), BarColumn(), MofNCompleteColumn(),
               TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task("render", total=len(poses))
        for i, pose in enumerate(poses):
            _write_frame(root, i, spec, pose)
            bar.advance(task)
