"""The Replica reader, in the layout NICE-SLAM and SplaTAM distribute::

    Replica/cam_params.json           {"camera": {"w", "h", "fx", "fy", "cx", "cy", "scale"}}
    Replica/room0/results/frame000000.jpg   8-bit colour
    Replica/room0/results/depth000000.png   uint16, value / scale = metres
    Replica/room0/traj.txt            one row of 16 numbers per frame: camera-to-world,
                                      row-major, OpenCV camera axes

``cam_params.json`` is looked for in the scene folder, then in its parent. Each
intrinsic and the depth scale resolve, field by field, as: the config field when set
(not null), else ``cam_params.json``, else Replica's values (1200x680, fx = fy = 600,
cx = 599.5, cy = 339.5, scale 6553.5) when there is no ``cam_params.json``. A
``cam_params.json`` that lacks an intrinsic the config does not set is an error naming
the file and keys (taking Replica's value for it would be silent); one without ``scale``
takes Replica's with a warning. The frame count is the number of
``results/frame*.jpg`` files; ``traj.txt`` must have at least that many rows.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from omegaconf import MISSING

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.interfaces import PluginConfig
from physgraph_core.types import Intrinsics

from .common import (
    FramePaths,
    PosedRGBDSource,
    check_selection,
    get_field,
    parse_intrinsics,
    parse_up,
    read_json,
    read_poses,
    resolve_root,
)

log = logging.getLogger(__name__)

# Replica as rendered for NICE-SLAM / SplaTAM (their cam_params.json and configs).
REPLICA_CAMERA: dict[str, float] = {
    "width": 1200, "height": 680, "fx": 600.0, "fy": 600.0, "cx": 599.5, "cy": 339.5,
}
REPLICA_DEPTH_SCALE = 6553.5
_CAM_KEYS = ("w", "h", "fx", "fy", "cx", "cy")  # cam_params.json names, Intrinsics order
_FRAME_RE = re.compile(r"^frame(\d+)\.jpg$")


@dataclass
class ReplicaConfig(PluginConfig):
    """A Replica scene in the NICE-SLAM / SplaTAM layout; null fields use cam_params.json."""

    name: str = "replica"
    path: str = MISSING  # the scene folder (holding results/ and traj.txt)
    stride: int = 1  # take every n-th frame
    max_frames: int = 0  # 0 = all (after stride)
    depth_trunc: float = 10.0  # metres; depth beyond is invalid (0 = no limit)
    width: Optional[int] = None  # intrinsics overrides (null: cam_params.json, else Replica's)
    height: Optional[int] = None
    fx: Optional[float] = None
    fy: Optional[float] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    depth_scale: Optional[float] = None  # depth PNG value / depth_scale = metres
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # world up


def find_cam_params(root: Path) -> Path | None:
    """``cam_params.json`` in the scene folder or its parent, or None."""
    for folder in (root, root.parent):
        candidate = folder / "cam_params.json"
        if candidate.is_file():
            return candidate
    return None


def _resolve_camera(cfg: ReplicaConfig, root: Path) -> tuple[Intrinsics, float, Path | None]:
    """Intrinsics and depth scale: config field, else cam_params.json, else Replica's."""
    defaults: dict[str, Any] = dict(REPLICA_CAMERA)
    scale: float = REPLICA_DEPTH_SCALE
    cam_path = find_cam_params(root)
    if cam_path is not None:
        obj = read_json(cam_path)
        cam = obj.get("camera")
        if not isinstance(cam, dict):
            raise InputError("expected an object {w, h, fx, fy, cx, cy, scale}",
                             path=cam_path, field="camera")
        lacking = [key for key, name in zip(_CAM_KEYS, REPLICA_CAMERA)
                   if key not in cam and getattr(cfg, name) is None]
        if lacking:
            raise InputError(f"lacks {', '.join('camera.' + k for k in lacking)} (add them, "
                             "or set them as dataset.width/height/fx/fy/cx/cy)",
                             path=cam_path)
        if "scale" not in cam and cfg.depth_scale is None:
            log.warning("physgraph: warning: %s has no camera.scale: depth / %s (Replica's) "
                        "is taken as metres; set dataset.depth_scale if that is wrong",
                        cam_path, REPLICA_DEPTH_SCALE)
        from_file = parse_intrinsics(cam, cam_path, "camera", keys=_CAM_KEYS,
                                     defaults=defaults)
        defaults = {k: getattr(from_file, k) for k in REPLICA_CAMERA}
        scale = float(get_field(cam, "scale", cam_path, "camera.scale", "number",
                                default=scale, positive=True))
    for key in REPLICA_CAMERA:
        value = getattr(cfg, key)
        if value is None:
            continue
        positive = key in ("width", "height", "fx", "fy")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                positive and value <= 0):
            raise ConfigError(f"dataset.{key} must be a {'positive ' if positive else ''}"
                              f"number, got {value!r}")
        defaults[key] = value
    if cfg.depth_scale is not None:
        if isinstance(cfg.depth_scale, bool) or not cfg.depth_scale > 0:
            raise ConfigError(f"dataset.depth_scale must be > 0, got {cfg.depth_scale!r}")
        scale = float(cfg.depth_scale)
    intrinsics = Intrinsics(width=int(defaults["width"]), height=int(defaults["height"]),
                            fx=float(defaults["fx"]), fy=float(defaults["fy"]),
                            cx=float(defaults["cx"]), cy=float(defaults["cy"]))
    return intrinsics, scale, cam_path


class ReplicaSource(PosedRGBDSource):
    """Posed RGB-D frames of one Replica scene (NICE-SLAM / SplaTAM renders)."""

    def __init__(self, cfg: ReplicaConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        root = resolve_root(cfg.path, "dataset.path", "Replica scene")
        up = parse_up(cfg.up, "dataset.up")
        intrinsics, depth_scale, self.cam_params_path = _resolve_camera(cfg, root)

        results = root / "results"
        if not results.is_dir():
            raise InputError("Replica 'results' folder (frame*.jpg, depth*.png) not found",
                             path=results)
        n_frames = sum(1 for p in results.iterdir() if _FRAME_RE.match(p.name))
        if n_frames == 0:
            raise InputError("no frame*.jpg colour images found", path=results)
        poses = read_poses(root / "traj.txt", n_frames)
        super().__init__(root, intrinsics, poses, depth_scale, cfg.depth_trunc, cfg.stride,
                         cfg.max_frames, up)

    def paths(self, frame_id: int) -> FramePaths:
        results = self.root / "results"
        return FramePaths(rgb=results / f"frame{frame_id:06d}.jpg",
                          depth=results / f"depth{frame_id:06d}.png")


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="replica", factory=ReplicaSource,
                      config=ReplicaConfig,
                      description="Replica scene as rendered for NICE-SLAM/SplaTAM: "
                                  "results/frame*.jpg, depth*.png, traj.txt, cam_params.json")


__all__ = ["REPLICA_CAMERA", "REPLICA_DEPTH_SCALE", "ReplicaConfig", "ReplicaSource",
           "find_cam_params", "register"]
