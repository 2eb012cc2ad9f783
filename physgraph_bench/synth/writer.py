"""Write a synthetic scene as a scene folder (the project's documented input format).

Besides the frames, the folder gets the ground truth the metrics need: per-pixel object
and part ids (``gt/instances``, ``gt/parts``), the graph (``gt/scene_graph.json``: posed
AABBs, masses, materials, world joints with their state, relations, part edges), the
visible surface points of every object and part (``gt/points.npz``, see
``physgraph_core.point_sets``), how much of each part the frames show
(``gt/part_visibility.json``: frames and largest pixel count per part id) and affordance
queries (``gt/affordances.json``).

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

from physgraph_core.atomic import atomic_dir
from physgraph_core.errors import InputError
from physgraph_core.geometry import backproject
from physgraph_core.point_sets import PointSets, save_points
from physgraph_core.scene_io import graph_to_dict
from .queries import affordance_queries
from .render import render_frame
from .scene import SceneSpec

DEPTH_SCALE = 1000.0  # depth PNG value / DEPTH_SCALE = metres
GT_VOXEL_M = 0.01  # visible GT points are kept one per 1 cm voxel
GT_PIXEL_STRIDE = 2  # every 2nd pixel row and column is back-projected for GT points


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


class VisiblePoints:
    """Accumulates the ground-truth surface points seen in the frames, one per voxel.

    The first point that falls in a voxel keeps it (frames in order, pixels row-major),
    so the result is deterministic; ids come from the rendered part-id image.
    """

    def __init__(self, voxel: float = GT_VOXEL_M) -> None:
        self.voxel = voxel
        self._keys: list[np.ndarray] = []
        self._pts: list[np.ndarray] = []
        self._pids: list[np.ndarray] = []
        self.frames: dict[int, int] = {}  # part id -> frames showing it
        self.max_px: dict[int, int] = {}  # part id -> its largest pixel count in a frame

    def add(self, depth: np.ndarray, part: np.ndarray, spec: SceneSpec, pose: np.ndarray
            ) -> None:
        ids, counts = np.unique(part[part > 0], return_counts=True)
        for pid, n in zip(ids.tolist(), counts.tolist()):
            self.frames[pid] = self.frames.get(pid, 0) + 1
            self.max_px[pid] = max(self.max_px.get(pid, 0), n)
        s = GT_PIXEL_STRIDE
        mask = part > 0
        pts = backproject(depth, spec.intrinsics, pose, mask=mask, stride=s)
        valid = mask[::s, ::s] & (depth[::s, ::s] > 0)
        pids = part[::s, ::s][valid].astype(np.int64)
        keys = np.floor(pts / self.voxel).astype(np.int64)
        self._keys.append(keys)
        self._pts.append(pts.astype(np.float32))
        self._pids.append(pids)
        if len(self._keys) >= 16:
            self._compact()

    def _compact(self) -> None:
        if not self._keys:
            return
        keys = np.concatenate(self._keys)
        pts, pids = np.concatenate(self._pts), np.concatenate(self._pids)
        _, first = np.unique(keys, axis=0, return_index=True)
        first.sort()
        self._keys, self._pts, self._pids = [keys[first]], [pts[first]], [pids[first]]

    def point_sets(self) -> PointSets:
        self._compact()
        out = PointSets()
        if not self._pts:
            return out
        pts, pids = self._pts[0], self._pids[0]
        for pid in np.unique(pids):
            out.parts[str(int(pid))] = pts[pids == pid]
        oids = pids // 100
        for oid in np.unique(oids):
            out.objects[str(int(oid))] = pts[oids == oid]
        return out


def _depth_png(depth: np.ndarray) -> np.ndarray:
    return np.clip(np.round(depth * DEPTH_SCALE), 0, 65535).astype(np.uint16)


def _write_frame(root: Path, index: int, spec: SceneSpec, pose: np.ndarray,
                 visible: VisiblePoints) -> None:
    """Render frame ``index``, write its rgb, depth and GT id images, collect GT points.

    With a sensor model the written depth is the sensor's (seeded per scene and frame);
    the ground-truth points come from the exact depth either way."""
    rgb, depth, inst, part = render_frame(spec, pose, spec.intrinsics)
    name = f"{index:06d}.png"
    exact_png = _depth_png(depth)
    depth_png = exact_png
    if spec.sensor is not None:
        rng = np.random.default_rng([spec.seed, index, 11])
        depth_png = _depth_png(spec.sensor.apply(depth, rgb, spec.intrinsics.fx, rng))
    _imwrite(root / "rgb" / name, np.ascontiguousarray(rgb[..., ::-1]))
    _imwrite(root / "depth" / name, depth_png)
    _imwrite(root / "gt" / "instances" / name, inst)
    _imwrite(root / "gt" / "parts" / name, part)
    visible.add(exact_png.astype(np.float32) / DEPTH_SCALE, part, spec, pose)


def _poses_text(poses: list[np.ndarray]) -> str:
    return "".join(" ".join(f"{v:.9g}" for v in np.asarray(p, float).reshape(-1)) + "\n"
                   for p in poses)


# What a scene folder holds at its top level (``write_scene``): anything else is not ours.
SCENE_ENTRIES = frozenset({"scene.json", "poses.txt", "rgb", "depth", "gt"})


def is_scene_folder(path: Path) -> bool:
    """Whether ``path`` is a folder ``write_scene`` wrote (nothing but its own entries)."""
    path = Path(path)
    return (path.is_dir() and (path / "scene.json").is_file()
            and all(p.name in SCENE_ENTRIES for p in path.iterdir()))


def check_replaceable(path: Path, force: bool = False) -> None:
    """Refuse to replace ``path`` unless it is missing, an empty folder or a scene folder
    (or ``force``): a user's folder or file given as ``--out`` must never be deleted."""
    path = Path(path)
    if force or (not path.exists() and not path.is_symlink()):
        return
    if path.is_dir() and not path.is_symlink() and (is_scene_folder(path)
                                                      or not any(path.iterdir())):
        return
    kind = "a folder that is not a PhysGraph scene" if path.is_dir() else "not a folder"
    raise InputError(f"--out {path} is {kind}; writing the scene would replace what it "
                     "holds (choose another --out, or pass --force)", path=path)


def write_scene(scene_spec: SceneSpec, out_dir: str | Path, n_frames: int | None = None,
                width: int | None = None, height: int | None = None, progress: bool = True,
                overwrite: bool = True, extra_json: dict[str, Any] | None = None,
                force: bool = False) -> Path:
    """Render ``scene_spec`` into the scene folder ``out_dir`` atomically; returns the path.

    ``n_frames``/``width``/``height`` override the spec's camera (the trajectory is
    resampled, intrinsics rescaled). An existing scene folder is replaced only on success,
    and only when ``overwrite``; any other existing file or non-empty folder only with
    ``force`` (``check_replaceable``). ``extra_json`` maps folder-relative paths to
    objects written with the scene (the suites' ``gt/recipe.json``).
    """
    out = Path(out_dir)
    check_replaceable(out, force)
    spec = scene_spec.with_camera(n_frames, width, height)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        for sub in ("rgb", "depth", "gt/instances", "gt/parts"):
            (tmp / sub).mkdir(parents=True)
        _write_json(tmp / "scene.json", _scene_json(spec))
        (tmp / "poses.txt").write_text(_poses_text(spec.poses), encoding="utf-8")
        _write_json(tmp / "gt" / "scene_graph.json", graph_to_dict(spec.ground_truth()))
        visible = VisiblePoints()
        _render_all(tmp, spec, progress, visible)
        points = visible.point_sets()
        save_points(tmp / "gt" / "points.npz", points)
        k = spec.intrinsics
        _write_json(tmp / "gt" / "part_visibility.json", {
            "version": 1, "image_px": k.width * k.height,
            "parts": {str(pid): {"frames": visible.frames[pid], "max_px": visible.max_px[pid]}
                      for pid in sorted(visible.frames)}})
        seen = {int(pid) for pid in points.parts}
        _write_json(tmp / "gt" / "affordances.json",
                    {"version": 1, "queries": affordance_queries(spec, seen)})
        if spec.geometry.appearance is not None:  # what the randomiser drew, for provenance
            _write_json(tmp / "gt" / "appearance.json", spec.geometry.appearance.to_json())
        for rel, obj in (extra_json or {}).items():
            _write_json(tmp / rel, obj)
    return out


def _write_json(path: Path, obj: dict[str, Any]) -> None:
    path.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")


def _render_all(root: Path, spec: SceneSpec, progress: bool, visible: VisiblePoints) -> None:
    """Write every frame, with a progress line when asked."""
    from physgraph_core.progress import progress_task

    with progress_task("rendering frames", len(spec.poses), progress) as task:
        for i, pose in enumerate(spec.poses):
            _write_frame(root, i, spec, pose, visible)
            task.advance()
