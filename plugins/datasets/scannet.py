"""The ScanNet reader, in the layout ScanNet's ``SensReader`` (python) export writes::

    DIR/color/0.jpg                     colour, usually 1296x968 (resized to depth size)
    DIR/depth/0.png                     uint16 millimetres, usually 640x480
    DIR/pose/0.txt                      4 lines of 4 numbers: camera-to-world, OpenCV axes
    DIR/intrinsic/intrinsic_depth.txt   4 lines of 4 numbers; K is the top-left 3x3
    DIR/intrinsic/intrinsic_color.txt   (colour camera; not used: colour is resized)

Frame numbers are the integer names of ``depth/*.png`` (no zero padding; an export with
``frame_skip`` leaves gaps, which is fine). Every frame needs ``pose/<n>.txt``.

ScanNet marks frames where its tracker was lost with a pose of ``-inf`` entries (``nan``
is treated the same). Those frames are skipped, not an error: ``skipped_frames`` counts them and
``skipped_frame_numbers`` lists them; ``stride`` and ``max_frames`` then select among the
frames that have a pose. A pose file that is missing, not 4x4 numbers, or finite but not
a rigid transform is an InputError naming the file and line.

Colour is resized to the depth resolution and the *depth* intrinsics are used for both:
the usual practice (ScanNet's colour and depth cameras are close to each other, but not
identical, so colour can be off by a few pixels at depth edges).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from omegaconf import MISSING

from physgraph_core.errors import InputError
from physgraph_core.geometry import check_rigid
from physgraph_core.interfaces import PluginConfig
from physgraph_core.types import Frame, Intrinsics

from .common import (
    POSE_ATOL,
    FramePaths,
    PosedRGBDSource,
    check_positive_number,
    check_selection,
    override_intrinsics,
    parse_up,
    read_depth,
    read_matrix,
    read_rgb_resized,
    resolve_root,
)

SCANNET_DEPTH_SIZE = (640, 480)  # the Structure sensor depth of every ScanNet scan
SCANNET_DEPTH_SCALE = 1000.0  # millimetres
_DEPTH_RE = re.compile(r"^(\d+)\.png$")


@dataclass
class ScanNetConfig(PluginConfig):
    """A ScanNet scan exported by SensReader (color/, depth/, pose/, intrinsic/)."""

    name: str = "scannet"
    path: str = MISSING  # the export folder (holding color/, depth/, pose/, intrinsic/)
    stride: int = 1  # take every n-th frame (of those with a valid pose)
    max_frames: int = 0  # 0 = all (after stride)
    depth_trunc: float = 10.0  # metres; depth beyond is invalid (0 = no limit)
    depth_scale: float = SCANNET_DEPTH_SCALE  # depth PNG value / depth_scale = metres
    width: Optional[int] = None  # depth image size; null = 640x480 (ScanNet's)
    height: Optional[int] = None
    fx: Optional[float] = None  # intrinsics overrides (null: intrinsic_depth.txt)
    fy: Optional[float] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # scans are z-up


def read_intrinsic_matrix(path: Path, width: int, height: int) -> Intrinsics:
    """Pinhole intrinsics from a ScanNet 4x4 ``intrinsic_*.txt`` (K in the top-left 3x3)."""
    M = read_matrix(path, (4, 4), "intrinsics file")
    if not np.all(np.isfinite(M)):
        raise InputError("intrinsics have non-finite entries", path=path)
    if M[0, 0] <= 0 or M[1, 1] <= 0:
        raise InputError(f"focal lengths must be > 0, got fx={M[0, 0]} fy={M[1, 1]} "
                         f"(line 1 column 1, line 2 column 2)", path=path)
    if abs(M[0, 1]) > 1e-9 or abs(M[2, 2] - 1.0) > 1e-6:
        raise InputError(f"not a pinhole K (skew {M[0, 1]}, K[2][2] {M[2, 2]}; expected 0 "
                         f"and 1)", path=path)
    return Intrinsics(width=width, height=height, fx=float(M[0, 0]), fy=float(M[1, 1]),
                      cx=float(M[0, 2]), cy=float(M[1, 2]))


class ScanNetSource(PosedRGBDSource):
    """Posed RGB-D frames of one ScanNet scan; frames with lost tracking are skipped."""

    def __init__(self, cfg: ScanNetConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        root = resolve_root(cfg.path, "dataset.path", "ScanNet export")
        up = parse_up(cfg.up, "dataset.up")
        depth_scale = check_positive_number(cfg.depth_scale, "dataset.depth_scale")

        width, height = SCANNET_DEPTH_SIZE
        width = cfg.width if cfg.width is not None else width
        height = cfg.height if cfg.height is not None else height
        base = Intrinsics(width, height, 1.0, 1.0, 0.0, 0.0)
        if any(getattr(cfg, k) is None for k in ("fx", "fy", "cx", "cy")):
            base = read_intrinsic_matrix(root / "intrinsic" / "intrinsic_depth.txt",
                                         int(width), int(height))
        intrinsics = override_intrinsics(base, cfg)

        depth_dir = root / "depth"
        if not depth_dir.is_dir():
            raise InputError("ScanNet 'depth' folder (<n>.png) not found", path=depth_dir)
        numbers = sorted(int(m.group(1)) for p in depth_dir.iterdir()
                         if (m := _DEPTH_RE.match(p.name)))
        if not numbers:
            raise InputError("no <n>.png depth images found", path=depth_dir)

        valid: list[int] = []
        poses: list[np.ndarray] = []
        skipped: list[int] = []
        for n in numbers:
            pose_path = root / "pose" / f"{n}.txt"
            if not pose_path.is_file():
                raise InputError("pose file is missing", path=pose_path, frame=n)
            pose = read_matrix(pose_path, (4, 4), "pose file", frame=n)
            if not np.all(np.isfinite(pose)):
                skipped.append(n)  # ScanNet's "tracking lost" marker: -inf / nan
                continue
            reason = check_rigid(pose, atol=POSE_ATOL)
            if reason is not None:
                raise InputError(f"pose (lines 1-4) is not a rigid transform: {reason}",
                                 path=pose_path, frame=n)
            valid.append(n)
            poses.append(pose)
        if not valid:
            raise InputError(f"all {len(numbers)} frames have invalid (-inf/nan) poses",
                             path=root / "pose")
        self.skipped_frames = len(skipped)
        self.skipped_frame_numbers = skipped
        self._numbers = valid  # position in the valid frames -> ScanNet frame number
        super().__init__(root, intrinsics, np.stack(poses), depth_scale, cfg.depth_trunc,
                         cfg.stride, cfg.max_frames, up)

    @property
    def frame_ids(self) -> list[int]:
        """ScanNet frame numbers (file names) of the selected frames, in order."""
        return [self._numbers[k] for k in self._ids]

    def paths(self, frame_id: int) -> FramePaths:
        """Files of the ``frame_id``-th frame that has a valid pose."""
        n = self._numbers[frame_id]
        return FramePaths(rgb=self.root / "color" / f"{n}.jpg",
                          depth=self.root / "depth" / f"{n}.png")

    def frame(self, index: int) -> Frame:
        """Frame ``index`` of the selection; errors name the ScanNet frame number."""
        count = len(self)
        if not isinstance(index, (int, np.integer)) or not -count <= index < count:
            raise IndexError(f"frame index {index} out of range for {count} frames")
        index = int(index) % count
        k = self._ids[index]
        number = self._numbers[k]
        p = self.paths(k)
        K = self.intrinsics
        rgb = read_rgb_resized(p.rgb, number, K)
        depth = read_depth(p.depth, number, K, self.depth_scale, self.depth_trunc)
        return Frame(index=index, rgb=rgb, depth=depth, intrinsics=K,
                     pose=self._poses[k].copy(), source=str(p.rgb))


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="scannet", factory=ScanNetSource,
                      config=ScanNetConfig,
                      description="ScanNet SensReader export: color/<n>.jpg, depth/<n>.png, "
                                  "pose/<n>.txt, intrinsic/intrinsic_depth.txt")


__all__ = ["SCANNET_DEPTH_SCALE", "ScanNetConfig", "ScanNetSource", "read_intrinsic_matrix",
           "register"]
