"""The Redwood / Open3D reader: image folders plus a ``.log`` trajectory::

    DIR/color/*.jpg|png          8-bit colour, taken in file-name order
    DIR/depth/*.png              uint16, value / depth_scale (1000: millimetres) = metres
    DIR/trajectory.log           one block of 5 lines per frame (Redwood "log" format):
                                   i j n          3 integers (metadata)
                                   r00 r01 r02 t0 four rows of the camera-to-world 4x4,
                                   ...            OpenCV camera axes
    DIR/camera_primesense.json   Open3D PinholeCameraIntrinsic: {"width", "height",
                                 "intrinsic_matrix": 9 numbers, COLUMN-major}

Block ``k`` is the pose of the ``k``-th colour / depth image (Open3D reads the file the
same way and ignores the metadata). Open3D writes a trajectory's metadata as ``k k k+1``;
Redwood's registration logs use the same format for pairs (``i j n_fragments``), so a
block whose first two integers differ is a relative transform, not a camera pose, and
is rejected. The intrinsics JSON is
looked for in the folder, then its parent; each intrinsic resolves as the config field
when set, else the JSON, else Open3D's PrimeSense default (640x480, 525, 525, 319.5,
239.5).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
from omegaconf import MISSING

from physgraph_core.errors import InputError
from physgraph_core.geometry import check_rigid
from physgraph_core.interfaces import PluginConfig
from physgraph_core.types import Intrinsics

from .common import (
    POSE_ATOL,
    FramePaths,
    PosedRGBDSource,
    check_positive_number,
    check_selection,
    find_in_folder_or_parent,
    get_field,
    override_intrinsics,
    parse_numbers,
    parse_up,
    read_json,
    read_text_rows,
    resolve_root,
)

PRIMESENSE_DEFAULT = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)  # Open3D's default
REDWOOD_DEPTH_SCALE = 1000.0
COLOR_EXTS = (".jpg", ".jpeg", ".png")


@dataclass
class RedwoodConfig(PluginConfig):
    """Colour and depth folders with a Redwood ``.log`` trajectory (Open3D's layout)."""

    name: str = "redwood"
    path: str = MISSING  # the folder holding the image folders and the trajectory
    trajectory: str = "trajectory.log"  # relative to path
    color_dir: str = "color"  # relative to path
    depth_dir: str = "depth"  # relative to path
    intrinsics: str = "camera_primesense.json"  # looked up in path, then its parent
    stride: int = 1  # take every n-th frame
    max_frames: int = 0  # 0 = all (after stride)
    depth_trunc: float = 10.0  # metres; depth beyond is invalid (0 = no limit)
    depth_scale: float = REDWOOD_DEPTH_SCALE  # depth PNG value / depth_scale = metres
    width: Optional[int] = None  # intrinsics overrides (null: the JSON, else PrimeSense)
    height: Optional[int] = None
    fx: Optional[float] = None
    fy: Optional[float] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # world up


def read_open3d_intrinsics(path: Path) -> Intrinsics:
    """Intrinsics from an Open3D ``PinholeCameraIntrinsic`` JSON (column-major matrix)."""
    obj = read_json(path)
    width = get_field(obj, "width", path, "width", "int", positive=True)
    height = get_field(obj, "height", path, "height", "int", positive=True)
    m: Any = obj.get("intrinsic_matrix")
    if m is None:
        raise InputError("required field is missing", path=path, field="intrinsic_matrix")
    if (not isinstance(m, list) or len(m) != 9 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
            for x in m)):
        raise InputError("expected a list of 9 finite numbers (3x3, column-major)",
                         path=path, field="intrinsic_matrix")
    K = np.asarray(m, dtype=np.float64).reshape(3, 3).T  # column-major -> K[row, col]
    if K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1 or K[1, 0] != 0:
        hint = " (it looks row-major; Open3D writes column-major)" if (
            K[0, 2] == 0 and K[1, 2] == 0 and (K[2, 0] or K[2, 1])) else ""
        raise InputError(f"not a pinhole matrix [fx 0 cx; 0 fy cy; 0 0 1] read column-major"
                         f"{hint}", path=path, field="intrinsic_matrix")
    if K[0, 1] != 0:
        raise InputError(f"skew {K[0, 1]} is not supported (entry 3)", path=path,
                         field="intrinsic_matrix")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"focal lengths must be > 0, got {K[0, 0]}, {K[1, 1]}", path=path,
                         field="intrinsic_matrix")
    return Intrinsics(width=int(width), height=int(height), fx=float(K[0, 0]),
                      fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2]))


def read_log(path: Path) -> np.ndarray:
    """Camera-to-world poses (N, 4, 4) of a Redwood ``.log`` trajectory, in block order.

    A bad metadata or matrix line, a pairwise (``i != j``) block or a non-rigid pose names
    its line.
    """
    rows = read_text_rows(path, "trajectory file")
    if len(rows) % 5:
        raise InputError(f"has {len(rows)} non-blank lines, not a multiple of 5 (blocks of "
                         f"a metadata line and 4 matrix rows); last block starts at line "
                         f"{rows[len(rows) - len(rows) % 5][0]}", path=path)
    poses = np.empty((len(rows) // 5, 4, 4))
    for k in range(len(rows) // 5):
        lineno, meta = rows[5 * k]
        if len(meta) != 3 or not all(x.lstrip("-").isdigit() for x in meta):
            raise InputError(f"line {lineno} should be the metadata of pose {k}: 3 integers, "
                             f"got {' '.join(meta)[:80]!r}", path=path, frame=k)
        if meta[0] != meta[1]:
            raise InputError(f"line {lineno} pairs frames {meta[0]} and {meta[1]}: a pairwise "
                             f"registration log, not a camera trajectory", path=path, frame=k)
        for r in range(4):
            ln, fields = rows[5 * k + 1 + r]
            if len(fields) != 4:
                raise InputError(f"line {ln} has {len(fields)} numbers, expected 4 (row {r} "
                                 f"of pose {k})", path=path, frame=k)
            poses[k, r] = parse_numbers(fields, path, ln, frame=k)
        reason = check_rigid(poses[k], atol=POSE_ATOL)
        if reason is not None:
            raise InputError(f"pose on lines {rows[5 * k + 1][0]}-{rows[5 * k + 4][0]} is not "
                             f"a rigid transform: {reason}", path=path, frame=k)
    return poses


def _images(folder: Path, exts: tuple[str, ...], what: str) -> list[Path]:
    if not folder.is_dir():
        raise InputError(f"{what} folder not found", path=folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in exts)
    if not files:
        raise InputError(f"no {what} images ({', '.join(exts)}) found", path=folder)
    return files


class RedwoodSource(PosedRGBDSource):
    """Posed RGB-D frames of image folders with a Redwood ``.log`` trajectory."""

    def __init__(self, cfg: RedwoodConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        root = resolve_root(cfg.path, "dataset.path", "Redwood RGB-D")
        up = parse_up(cfg.up, "dataset.up")
        depth_scale = check_positive_number(cfg.depth_scale, "dataset.depth_scale")
        self.intrinsics_path = find_in_folder_or_parent(root, cfg.intrinsics)
        base = (PRIMESENSE_DEFAULT if self.intrinsics_path is None
                else read_open3d_intrinsics(self.intrinsics_path))
        intrinsics = override_intrinsics(base, cfg)

        self._color = _images(root / cfg.color_dir, COLOR_EXTS, "colour")
        self._depth = _images(root / cfg.depth_dir, (".png",), "depth")
        if len(self._color) != len(self._depth):
            raise InputError(f"{len(self._color)} colour images but {len(self._depth)} depth "
                             f"images in {root / cfg.depth_dir}", path=root / cfg.color_dir)
        traj = root / cfg.trajectory
        poses = read_log(traj)
        if len(poses) < len(self._color):
            raise InputError(f"has {len(poses)} poses but there are {len(self._color)} "
                             f"frames (colour images in {root / cfg.color_dir})", path=traj)
        self.trajectory_path = traj
        super().__init__(root, intrinsics, poses[:len(self._color)], depth_scale,
                         cfg.depth_trunc, cfg.stride, cfg.max_frames, up)

    def paths(self, frame_id: int) -> FramePaths:
        return FramePaths(rgb=self._color[frame_id], depth=self._depth[frame_id])


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="redwood", factory=RedwoodSource,
                      config=RedwoodConfig,
                      description="Redwood/Open3D RGB-D: color/, depth/, trajectory.log, "
                                  "camera_primesense.json")


__all__ = ["PRIMESENSE_DEFAULT", "RedwoodConfig", "RedwoodSource", "read_log",
           "read_open3d_intrinsics", "register"]
