"""The TUM RGB-D reader, for a sequence folder as TUM distributes it::

    DIR/rgb.txt           "timestamp filename" per line, '#' comments (rgb/<t>.png, 640x480)
    DIR/depth.txt         the same for depth/<t>.png (uint16, value / 5000 = metres,
                          already registered to the colour camera)
    DIR/groundtruth.txt   "timestamp tx ty tz qx qy qz qw": the colour camera's optical
                          centre and orientation in the motion-capture world, i.e. a
                          camera-to-world pose with OpenCV camera axes (world z is up)

Colour and depth are recorded unsynchronised. Each colour image is paired with a depth
image as TUM's ``associate.py`` does: candidate pairs closer than ``max_difference``
seconds (default 0.02), matched greedily closest first, each image used at most once.
A colour image without a depth partner is dropped.

The pose of a frame is the ground truth at the colour timestamp, **interpolated** between
the two neighbouring ground-truth samples (linear in translation, slerp in rotation)
when both lie within ``max_difference`` of it; otherwise the nearest sample when that
one does (ground truth has gaps where the motion capture lost the camera); otherwise
the frame is dropped. ``interpolate=false`` always takes the nearest sample. Dropped
frames are counted in ``skipped_frames`` (by reason in ``skip_reasons``).

Intrinsics come from a preset (``camera``): TUM's published colour-camera calibration of
``freiburg1``, ``freiburg2`` or ``freiburg3``, or ``default`` (525, 525, 319.5, 239.5: the
ROS default, as TUM suggests for uncalibrated use); ``auto`` picks ``freiburgN`` from a
folder name containing ``freiburgN`` (as in ``rgbd_dataset_freiburg1_xyz``), else
``default``. Lens distortion (fr1, fr2) is not modelled. Config fields override a preset.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from omegaconf import MISSING
from scipy.spatial.transform import Rotation, Slerp

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.interfaces import PluginConfig
from physgraph_core.types import Intrinsics

from .common import (
    FramePaths,
    PosedRGBDSource,
    check_positive_number,
    check_selection,
    override_intrinsics,
    parse_numbers,
    parse_up,
    read_text_rows,
    resolve_root,
)

# TUM's published intrinsics of the colour cameras (fx, fy, cx, cy), 640x480.
TUM_CAMERAS: dict[str, tuple[float, float, float, float]] = {
    "default": (525.0, 525.0, 319.5, 239.5),
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}
TUM_SIZE = (640, 480)
TUM_DEPTH_SCALE = 5000.0
TUM_MAX_DIFFERENCE = 0.02  # seconds, as associate.py
_FREIBURG_RE = re.compile(r"freiburg([123])", re.IGNORECASE)


@dataclass
class TUMConfig(PluginConfig):
    """A TUM RGB-D sequence folder (rgb.txt, depth.txt, groundtruth.txt)."""

    name: str = "tum"
    path: str = MISSING  # the sequence folder, e.g. rgbd_dataset_freiburg1_xyz
    stride: int = 1  # take every n-th associated frame
    max_frames: int = 0  # 0 = all (after stride)
    depth_trunc: float = 10.0  # metres; depth beyond is invalid (0 = no limit)
    depth_scale: float = TUM_DEPTH_SCALE  # depth PNG value / depth_scale = metres
    camera: str = "auto"  # auto | default | freiburg1 | freiburg2 | freiburg3
    width: Optional[int] = None  # intrinsics overrides (null: the preset's)
    height: Optional[int] = None
    fx: Optional[float] = None
    fy: Optional[float] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    max_difference: float = TUM_MAX_DIFFERENCE  # seconds, for rgb-depth and pose matching
    interpolate: bool = True  # false: the nearest ground-truth sample, not interpolated
    groundtruth: str = "groundtruth.txt"  # any trajectory in TUM format, relative to path
    up: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # mocap world: z up


def camera_preset(camera: str, root: Path) -> str:
    """The preset name ``camera`` stands for (``auto`` looks at the folder name)."""
    if camera == "auto":
        m = _FREIBURG_RE.search(root.resolve().name)
        return f"freiburg{m.group(1)}" if m else "default"
    if camera not in TUM_CAMERAS:
        raise ConfigError(f"dataset.camera must be one of {['auto', *TUM_CAMERAS]}, "
                          f"got {camera!r}")
    return camera


def read_file_list(path: Path) -> list[tuple[float, str, int]]:
    """``(timestamp, filename, line)`` of a TUM ``rgb.txt`` / ``depth.txt``."""
    out: list[tuple[float, str, int]] = []
    for lineno, fields in read_text_rows(path, "image list"):
        if len(fields) != 2:
            raise InputError(f"line {lineno} has {len(fields)} fields, expected "
                             f"'timestamp filename'", path=path)
        (t,) = parse_numbers(fields[:1], path, lineno)
        if not np.isfinite(t):
            raise InputError(f"line {lineno} has a non-finite timestamp", path=path)
        out.append((t, fields[1], lineno))
    if not out:
        raise InputError("image list has no entries", path=path)
    return out


def read_trajectory(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sorted timestamps (N,), positions (N, 3) and xyzw quaternions (N, 4) of a TUM file.

    Quaternions are normalised; a zero one, a non-finite number, a line that is not 8
    numbers or a repeated timestamp names its line.
    """
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, fields in read_text_rows(path, "trajectory file"):
        if len(fields) != 8:
            raise InputError(f"line {lineno} has {len(fields)} numbers, expected 8 "
                             f"(timestamp tx ty tz qx qy qz qw)", path=path)
        vals = parse_numbers(fields, path, lineno)
        if not np.all(np.isfinite(vals)):
            raise InputError(f"line {lineno} has non-finite numbers", path=path)
        if np.linalg.norm(vals[4:]) < 1e-6:
            raise InputError(f"line {lineno} has a zero quaternion", path=path)
        rows.append(vals)
        lines.append(lineno)
    if not rows:
        raise InputError("trajectory file has no poses", path=path)
    arr = np.asarray(rows, dtype=np.float64)
    order = np.argsort(arr[:, 0], kind="stable")
    arr = arr[order]
    dup = np.nonzero(np.diff(arr[:, 0]) <= 0)[0]
    if len(dup):
        a, b = sorted((lines[order[dup[0]]], lines[order[dup[0] + 1]]))
        raise InputError(f"lines {a} and {b} have the same timestamp {arr[dup[0], 0]!r}",
                         path=path)
    quats = arr[:, 4:] / np.linalg.norm(arr[:, 4:], axis=1, keepdims=True)
    return arr[:, 0], arr[:, 1:4], quats


def associate(first: np.ndarray, second: np.ndarray, max_difference: float
              ) -> list[tuple[int, int]]:
    """Index pairs matching two timestamp lists, as TUM's ``associate.py`` (offset 0).

    Pairs closer than ``max_difference`` are taken closest first, each index once;
    returned sorted by ``first``. Candidates come from a sorted window, not all pairs.
    """
    order = np.argsort(second, kind="stable")
    s = second[order]
    cands: list[tuple[float, int, int]] = []
    for i, t in enumerate(first):
        lo = np.searchsorted(s, t - max_difference, side="left")
        hi = np.searchsorted(s, t + max_difference, side="right")
        for k in range(lo, hi):
            d = abs(float(t) - float(s[k]))
            if d < max_difference:
                cands.append((d, i, int(order[k])))
    cands.sort()
    used_a: set[int] = set()
    used_b: set[int] = set()
    matches: list[tuple[int, int]] = []
    for _, a, b in cands:
        if a not in used_a and b not in used_b:
            used_a.add(a)
            used_b.add(b)
            matches.append((a, b))
    matches.sort()
    return matches


def poses_at(times: np.ndarray, gt_t: np.ndarray, gt_p: np.ndarray, gt_q: np.ndarray,
             max_difference: float, interpolate: bool) -> tuple[np.ndarray, np.ndarray]:
    """Camera-to-world poses (M, 4, 4) at ``times`` and which of them exist (M,) bool.

    Interpolated (linear / slerp) when both neighbouring samples are closer than
    ``max_difference``, else the nearest sample when it is, else missing.
    """
    n = len(gt_t)
    j = np.searchsorted(gt_t, times, side="right")  # gt_t[j-1] <= t < gt_t[j]
    prev = np.clip(j - 1, 0, n - 1)
    nxt = np.clip(j, 0, n - 1)
    d_prev = np.where(j > 0, times - gt_t[prev], np.inf)
    d_next = np.where(j < n, gt_t[nxt] - times, np.inf)
    nearest = np.where(d_prev <= d_next, prev, nxt)
    ok = np.minimum(d_prev, d_next) < max_difference
    both = (d_prev < max_difference) & (d_next < max_difference) & interpolate

    rots = Rotation.from_quat(gt_q)
    R = rots[nearest].as_matrix()
    t = gt_p[nearest].copy()
    if both.any() and n > 1:
        ti = times[both]
        R[both] = Slerp(gt_t, rots)(ti).as_matrix()
        a = ((ti - gt_t[prev[both]]) / (gt_t[nxt[both]] - gt_t[prev[both]]))[:, None]
        t[both] = (1.0 - a) * gt_p[prev[both]] + a * gt_p[nxt[both]]
    T = np.tile(np.eye(4), (len(times), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = t
    return T, ok


class TUMSource(PosedRGBDSource):
    """Posed RGB-D frames of one TUM RGB-D sequence, associated by timestamp."""

    def __init__(self, cfg: TUMConfig) -> None:
        check_selection(cfg.stride, cfg.max_frames, cfg.depth_trunc, "dataset")
        root = resolve_root(cfg.path, "dataset.path", "TUM RGB-D sequence")
        up = parse_up(cfg.up, "dataset.up")
        depth_scale = check_positive_number(cfg.depth_scale, "dataset.depth_scale")
        max_diff = check_positive_number(cfg.max_difference, "dataset.max_difference")
        self.camera_preset = camera_preset(cfg.camera, root)
        fx, fy, cx, cy = TUM_CAMERAS[self.camera_preset]
        intrinsics = override_intrinsics(Intrinsics(*TUM_SIZE, fx, fy, cx, cy), cfg)

        rgb = read_file_list(root / "rgb.txt")
        depth = read_file_list(root / "depth.txt")
        gt_path = root / cfg.groundtruth
        gt_t, gt_p, gt_q = read_trajectory(gt_path)
        self.groundtruth_path = gt_path

        rgb_t = np.array([r[0] for r in rgb])
        pairs = associate(rgb_t, np.array([d[0] for d in depth]), max_diff)
        times = rgb_t[[a for a, _ in pairs]] if pairs else np.zeros(0)
        poses, has_pose = poses_at(times, gt_t, gt_p, gt_q, max_diff, bool(cfg.interpolate))
        keep = [k for k in range(len(pairs)) if has_pose[k]]
        self.skip_reasons = {"no_depth": len(rgb) - len(pairs),
                             "no_pose": len(pairs) - len(keep)}
        self.skipped_frames = sum(self.skip_reasons.values())
        if not keep:
            raise InputError(f"no frame has both a depth image and a ground-truth pose "
                             f"within max_difference={max_diff} s ({len(rgb)} colour, "
                             f"{len(depth)} depth, {len(gt_t)} poses)", path=root)
        self._files = [(root / rgb[pairs[k][0]][1], root / depth[pairs[k][1]][1])
                       for k in keep]
        self.timestamps = times[keep]  # colour timestamps of the kept frames (seconds)
        super().__init__(root, intrinsics, poses[keep], depth_scale, cfg.depth_trunc,
                         cfg.stride, cfg.max_frames, up)

    def paths(self, frame_id: int) -> FramePaths:
        rgb, depth = self._files[frame_id]
        return FramePaths(rgb=rgb, depth=depth)


def register(registry) -> None:  # noqa: ANN001 - the registry of physgraph_core.registry
    registry.register(kind="dataset", name="tum", factory=TUMSource, config=TUMConfig,
                      description="TUM RGB-D sequence: rgb.txt, depth.txt, groundtruth.txt "
                                  "(timestamp association, interpolated poses)")


__all__ = ["TUM_CAMERAS", "TUM_DEPTH_SCALE", "TUMConfig", "TUMSource", "associate",
           "camera_preset", "poses_at", "read_file_list", "read_trajectory", "register"]
