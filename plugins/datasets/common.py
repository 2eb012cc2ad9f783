"""Loading and validation shared by the dataset readers (scene folder, Replica).

Every check raises ``InputError`` naming the file and, where known, the frame and field;
bad config values raise ``ConfigError`` naming the key. The readers differ only in where
their files are and how their metadata is written; ``PosedRGBDSource`` does the rest.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.geometry import check_rigid
from physgraph_core.scene_io import read_json as read_json_value
from physgraph_core.interfaces import DataSource
from physgraph_core.types import Frame, Intrinsics

DEFAULT_UP = (0.0, 0.0, 1.0)
POSE_ATOL = 1e-4  # tolerance of the rigid-transform check on input poses


# --- config -------------------------------------------------------------------------------


def resolve_root(path: object, key: str, what: str) -> Path:
    """The dataset folder of config ``key``; ConfigError if unset, InputError if absent."""
    if path is None or str(path) in ("", "???"):
        raise ConfigError(f"{key} is required: set it to the {what} folder ({key}=/path/to/dir)")
    root = Path(str(path)).expanduser()
    if not root.is_dir():
        raise InputError(f"{what} folder not found", path=root)
    return root


def check_selection(stride: int, max_frames: int, depth_trunc: float, prefix: str) -> None:
    """Validate the frame-selection and depth-range config fields shared by readers."""
    if not isinstance(stride, int) or isinstance(stride, bool) or stride < 1:
        raise ConfigError(f"{prefix}.stride must be an integer >= 1, got {stride!r}")
    if not isinstance(max_frames, int) or isinstance(max_frames, bool) or max_frames < 0:
        raise ConfigError(f"{prefix}.max_frames must be an integer >= 0 (0 = all), "
                          f"got {max_frames!r}")
    if not _is_number(depth_trunc) or not math.isfinite(depth_trunc) or depth_trunc < 0:
        raise ConfigError(f"{prefix}.depth_trunc must be a finite number >= 0 (0 = no limit), "
                          f"got {depth_trunc!r}")


def select_frames(n_frames: int, stride: int, max_frames: int) -> list[int]:
    """Dataset frame numbers kept: every ``stride``-th, at most ``max_frames`` (0 = all)."""
    ids = list(range(0, n_frames, stride))
    return ids[:max_frames] if max_frames > 0 else ids


# --- JSON metadata ------------------------------------------------------------------------


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``; InputError if missing, malformed or not an object."""
    obj = read_json_value(path)
    if not isinstance(obj, dict):
        raise InputError(f"expected a JSON object at top level, got {type(obj).__name__}",
                         path=path)
    return obj


def get_field(obj: dict[str, Any], key: str, path: Path, field: str, kind: str,
              default: Any = ..., positive: bool = False) -> Any:
    """``obj[key]`` checked to be of ``kind`` ("int", "number", "str"); names ``field``.

    Without ``default`` the key is required. ``positive`` also requires a value > 0.
    """
    if key not in obj:
        if default is ...:
            raise InputError("required field is missing", path=path, field=field)
        return default
    value = obj[key]
    if kind == "int":
        ok = isinstance(value, int) and not isinstance(value, bool)
        if not ok and _is_number(value) and float(value).is_integer():
            value, ok = int(value), True
        expected = "an integer"
    elif kind == "number":
        ok = _is_number(value) and math.isfinite(value)
        expected = "a finite number"
    elif kind == "str":
        ok = isinstance(value, str)
        expected = "a string"
    else:  # pragma: no cover - programming error
        raise ValueError(kind)
    if not ok:
        raise InputError(f"expected {expected}, got {value!r}", path=path, field=field)
    if positive and value <= 0:
        raise InputError(f"must be > 0, got {value!r}", path=path, field=field)
    return value


def parse_intrinsics(obj: dict[str, Any], path: Path, field: str,
                     keys: tuple[str, ...] = ("width", "height", "fx", "fy", "cx", "cy"),
                     defaults: dict[str, float] | None = None) -> Intrinsics:
    """Intrinsics from a JSON object whose keys are ``keys`` (in Intrinsics field order).

    ``defaults`` (by Intrinsics field name) fill keys that are absent.
    """
    names = ("width", "height", "fx", "fy", "cx", "cy")
    defaults = defaults or {}
    vals: dict[str, Any] = {}
    for name, key in zip(names, keys):
        kind = "int" if name in ("width", "height") else "number"
        vals[name] = get_field(obj, key, path, f"{field}.{key}", kind,
                               default=defaults.get(name, ...),
                               positive=name in ("width", "height", "fx", "fy"))
    return Intrinsics(width=int(vals["width"]), height=int(vals["height"]),
                      fx=float(vals["fx"]), fy=float(vals["fy"]),
                      cx=float(vals["cx"]), cy=float(vals["cy"]))


def parse_up(value: object, where: str, path: Path | None = None) -> np.ndarray:
    """A unit up vector from a 3-number list; InputError (or ConfigError without a file)."""
    vec = None
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, str):
        items = list(value)
        if len(items) == 3 and all(_is_number(x) or isinstance(x, np.number) for x in items):
            vec = np.asarray(items, dtype=np.float64)
    if vec is None or not np.all(np.isfinite(vec)) or np.linalg.norm(vec) < 1e-9:
        msg = f"'up' must be a list of 3 finite numbers, not all zero; got {value!r}"
        if path is None:
            raise ConfigError(f"{where}: {msg}")
        raise InputError(msg, path=path, field=where)
    return vec / np.linalg.norm(vec)


# --- poses --------------------------------------------------------------------------------


def read_poses(path: Path, n_frames: int, atol: float = POSE_ATOL) -> np.ndarray:
    """Camera-to-world poses (n_frames, 4, 4) from a text file of 16 numbers per line.

    Blank lines and lines starting with ``#`` are skipped; a line of another count or a
    non-number names its line (1-based); a non-rigid pose names its frame and line. Lines
    beyond ``n_frames`` are parsed but otherwise ignored; fewer than ``n_frames`` fail.
    """
    if not path.is_file():
        raise InputError("pose file is missing", path=path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path=path) from None
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 16:
            raise InputError(f"line {lineno} has {len(parts)} numbers, expected 16 "
                             f"(a row-major camera-to-world 4x4)", path=path,
                             frame=len(rows))
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            raise InputError(f"line {lineno} is not 16 numbers: {line[:80]!r}", path=path,
                             frame=len(rows)) from None
        lines.append(lineno)
    if len(rows) < n_frames:
        raise InputError(f"has {len(rows)} poses but the scene has {n_frames} frames",
                         path=path)
    poses = np.asarray(rows[:n_frames], dtype=np.float64).reshape(-1, 4, 4)
    for i, pose in enumerate(poses):
        reason = check_rigid(pose, atol=atol)
        if reason is not None:
            raise InputError(f"pose on line {lines[i]} is not a rigid transform: {reason}",
                             path=path, frame=i)
    return poses


# --- images -------------------------------------------------------------------------------


def _decode(path: Path, frame: int, what: str) -> np.ndarray:
    if not path.is_file():
        raise InputError(f"{what} image is missing", path=path, frame=frame)
    try:
        data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read {what} image: {exc}", path=path, frame=frame) from None
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise InputError(f"{what} image is unreadable (not a valid image file)", path=path,
                         frame=frame)
    return img


def _check_size(img: np.ndarray, intrinsics: Intrinsics, path: Path, frame: int,
                what: str) -> None:
    h, w = img.shape[:2]
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise InputError(f"{what} image is {w}x{h}, intrinsics say "
                         f"{intrinsics.width}x{intrinsics.height}", path=path, frame=frame)


def _decode_color(path: Path, frame: int) -> np.ndarray:
    """The decoded 8-bit BGR(A) image, checked for depth and channel count."""
    img = _decode(path, frame, "rgb")
    if img.dtype != np.uint8:
        raise InputError(f"rgb image must be 8-bit, got dtype {img.dtype}", path=path,
                         frame=frame)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        ch = 1 if img.ndim == 2 else img.shape[2]
        raise InputError(f"rgb image must have 3 channels, got {ch}", path=path, frame=frame)
    return img


def _to_rgb(img: np.ndarray) -> np.ndarray:
    code = cv2.COLOR_BGR2RGB if img.shape[2] == 3 else cv2.COLOR_BGRA2RGB
    return cv2.cvtColor(img, code)


def read_rgb(path: Path, frame: int, intrinsics: Intrinsics) -> np.ndarray:
    """An 8-bit colour image as RGB uint8 (H, W, 3); alpha, if any, is dropped."""
    img = _decode_color(path, frame)
    _check_size(img, intrinsics, path, frame, "rgb")
    return _to_rgb(img)


def read_depth(path: Path, frame: int, intrinsics: Intrinsics, depth_scale: float,
               depth_trunc: float) -> np.ndarray:
    """A 16-bit depth PNG as float32 metres (value / depth_scale); 0 = invalid.

    Depth beyond ``depth_trunc`` metres is set to 0 (``depth_trunc`` 0 keeps all).
    """
    img = _decode(path, frame, "depth")
    if img.ndim != 2:
        raise InputError(f"depth image must be single-channel, got {img.shape[2]} channels",
                         path=path, frame=frame)
    if img.dtype != np.uint16:
        raise InputError(f"depth image must be a 16-bit (uint16) PNG, got dtype {img.dtype}",
                         path=path, frame=frame)
    _check_size(img, intrinsics, path, frame, "depth")
    depth = img.astype(np.float32) / np.float32(depth_scale)
    if depth_trunc > 0:
        depth[depth > depth_trunc] = 0.0
    return depth


def read_ids(path: Path, frame: int, intrinsics: Intrinsics, what: str) -> np.ndarray | None:
    """A per-pixel id map (8- or 16-bit, one channel) as int32, or None if the file is absent."""
    if not path.is_file():
        return None
    img = _decode(path, frame, what)
    if img.ndim != 2 or img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{what} image must be a single-channel uint16 PNG, got "
                         f"dtype {img.dtype} shape {img.shape}", path=path, frame=frame)
    _check_size(img, intrinsics, path, frame, what)
    return img.astype(np.int32)


# --- the shared source --------------------------------------------------------------------


@dataclass(frozen=True)
class FramePaths:
    """Where one dataset frame's files are (id maps are optional)."""

    rgb: Path
    depth: Path
    instances: Path | None = None
    parts: Path | None = None


class PosedRGBDSource(DataSource):
    """A folder of posed RGB-D frames: selection, lazy loading and validation.

    Subclasses give the metadata to ``__init__`` and say where a frame's files are
    (``paths``). ``frame(i)`` takes the position ``i`` in the selected frames and returns a
    ``Frame`` with ``index == i``; errors name the dataset frame number (the number in the
    file name and pose line), which equals ``i`` when ``stride`` is 1.
    """

    def __init__(self, root: Path, intrinsics: Intrinsics, poses: np.ndarray,
                 depth_scale: float, depth_trunc: float, stride: int, max_frames: int,
                 up: np.ndarray) -> None:
        self.root = root
        self._intrinsics = intrinsics
        self._poses = np.asarray(poses, dtype=np.float64)
        self.depth_scale = float(depth_scale)
        self.depth_trunc = float(depth_trunc)
        self._ids = select_frames(len(self._poses), stride, max_frames)
        self._up = np.asarray(up, dtype=np.float64)
        # Decode the ground-truth id images too (the pipeline turns this off unless an
        # oracle backend reads them: two PNG decodes per frame saved).
        self.load_gt_ids = True

    @abstractmethod
    def paths(self, frame_id: int) -> FramePaths:
        """The files of dataset frame ``frame_id``."""

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    @property
    def up(self) -> np.ndarray:
        """World up direction (unit vector)."""
        return self._up.copy()

    @property
    def frame_ids(self) -> list[int]:
        """Dataset frame numbers of the selected frames, in order."""
        return list(self._ids)

    @property
    def poses(self) -> np.ndarray:
        """Camera-to-world poses (len(self), 4, 4) of the selected frames."""
        return self._poses[self._ids].copy()

    def camera_poses(self) -> np.ndarray:
        return self.poses

    def __len__(self) -> int:
        return len(self._ids)

    def frame(self, index: int) -> Frame:
        n = len(self._ids)
        if not isinstance(index, (int, np.integer)) or not -n <= index < n:
            raise IndexError(f"frame index {index} out of range for {n} frames")
        index = int(index) % n
        fid = self._ids[index]
        p = self.paths(fid)
        K = self._intrinsics
        rgb = read_rgb(p.rgb, fid, K)
        depth = read_depth(p.depth, fid, K, self.depth_scale, self.depth_trunc)
        gt = self.load_gt_ids
        inst = read_ids(p.instances, fid, K, "instance") if gt and p.instances else None
        parts = read_ids(p.parts, fid, K, "part") if gt and p.parts else None
        return Frame(index=index, rgb=rgb, depth=depth, intrinsics=K,
                     pose=self._poses[fid].copy(), source=str(p.rgb),
                     gt_instances=inst, gt_parts=parts)


# --- helpers of the real-format readers (ScanNet, TUM, Redwood) ---------------------------


def find_in_folder_or_parent(root: Path, name: str) -> Path | None:
    """``root/name`` or ``root.parent/name``, whichever exists first, or None.

    Datasets often keep one camera file for several sequences beside them (Replica's
    ``cam_params.json``, Redwood's ``camera_primesense.json``).
    """
    for folder in (root, root.parent):
        candidate = folder / name
        if candidate.is_file():
            return candidate
    return None


def read_text_rows(path: Path, what: str) -> list[tuple[int, list[str]]]:
    """The non-blank, non-``#`` lines of a text file as ``(line number, fields)``.

    Fields split on whitespace and commas; line numbers are 1-based so errors can name
    them. InputError (naming ``what``) if the file is missing or unreadable.
    """
    if not path.is_file():
        raise InputError(f"{what} is missing", path=path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what}: {exc}", path=path) from None
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line and not line.startswith("#"):
            rows.append((lineno, line.replace(",", " ").split()))
    return rows


def parse_numbers(fields: Sequence[str], path: Path, lineno: int,
                  frame: int | None = None) -> list[float]:
    """``fields`` as floats (``inf``/``nan`` allowed: callers decide); names the line."""
    try:
        return [float(x) for x in fields]
    except ValueError:
        raise InputError(f"line {lineno} is not all numbers: {' '.join(fields)[:80]!r}",
                         path=path, frame=frame) from None


def read_matrix(path: Path, shape: tuple[int, int] = (4, 4), what: str = "matrix file",
                frame: int | None = None) -> np.ndarray:
    """A matrix written as ``shape[0]`` text lines of ``shape[1]`` numbers (ScanNet style).

    Non-finite entries are returned as they are (ScanNet marks lost tracking with
    ``-inf``); a line of another count or a non-number names its line.
    """
    rows = read_text_rows(path, what)
    n_rows, n_cols = shape
    if len(rows) != n_rows:
        raise InputError(f"{what} has {len(rows)} lines of numbers, expected {n_rows} "
                         f"(a {n_rows}x{n_cols} matrix)", path=path, frame=frame)
    values: list[list[float]] = []
    for lineno, fields in rows:
        if len(fields) != n_cols:
            raise InputError(f"line {lineno} has {len(fields)} numbers, expected {n_cols}",
                             path=path, frame=frame)
        values.append(parse_numbers(fields, path, lineno, frame))
    return np.asarray(values, dtype=np.float64)


def read_rgb_resized(path: Path, frame: int, intrinsics: Intrinsics) -> np.ndarray:
    """An 8-bit colour image as RGB uint8, resized to the intrinsics' size when it differs.

    For datasets whose colour camera has another resolution than the depth camera whose
    intrinsics the frame uses (ScanNet: 1296x968 colour, 640x480 depth).
    """
    img = _decode_color(path, frame)
    size = (intrinsics.width, intrinsics.height)
    if (img.shape[1], img.shape[0]) != size:
        shrink = img.shape[1] > size[0]
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA if shrink
                         else cv2.INTER_LINEAR)
    return _to_rgb(img)


def check_positive_number(value: object, key: str) -> float:
    """A config value that must be a finite number > 0 (ConfigError naming ``key``)."""
    if not _is_number(value) or not math.isfinite(float(value)) or float(value) <= 0:
        raise ConfigError(f"{key} must be a finite number > 0, got {value!r}")
    return float(value)


INTRINSIC_KEYS = ("width", "height", "fx", "fy", "cx", "cy")


def override_intrinsics(base: Intrinsics, cfg: object, prefix: str = "dataset") -> Intrinsics:
    """``base`` with each config field ``width ... cy`` that is set (not None) replacing it.

    Lets every reader take ``dataset.fx=...`` the same way; ConfigError names the key.
    """
    vals: dict[str, Any] = {k: getattr(base, k) for k in INTRINSIC_KEYS}
    for key in INTRINSIC_KEYS:
        value = getattr(cfg, key, None)
        if value is None:
            continue
        positive = key in ("width", "height", "fx", "fy")
        integer = key in ("width", "height")
        if (not _is_number(value) or not math.isfinite(float(value))
                or (positive and value <= 0)
                or (integer and not float(value).is_integer())):
            kind = "positive integer" if integer else ("positive number" if positive
                                                        else "finite number")
            raise ConfigError(f"{prefix}.{key} must be a {kind}, got {value!r}")
        vals[key] = value
    return Intrinsics(width=int(vals["width"]), height=int(vals["height"]),
                      fx=float(vals["fx"]), fy=float(vals["fy"]),
                      cx=float(vals["cx"]), cy=float(vals["cy"]))
