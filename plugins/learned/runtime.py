"""Serving PerceptionNet: one onnxruntime session per model file, one forward pass per frame.

Why a shared runtime: the learned detector, part segmenter, embedder and reasoner all read
the same network outputs (the heads share one backbone), so running the model once per
stage would multiply the per-frame cost by four. ``get_runtime`` hands every backend
built on one model file the same :class:`LearnedRuntime`; it keeps the decoded outputs of
the last few frames (:class:`FrameOutputs`), keyed by the frame index and a digest of the
model input, so the detector and embedder of a frame, and the part segmenter and reasoner
of a key frame, share one pass. The digest makes the key safe across scenes of one run
(every scene has a frame 0) and for a different image under an old index.

The model has one fixed input size (the export's): a frame is resized to it (RGB in
[0, 1], depth in metres, nearest-neighbour so no depth is invented across edges), and the
stride-4 outputs are decoded back at the frame's resolution on demand: instance masks
(``group_instances`` on foreground and centre offsets, then upsampled), per-pixel
part / motion / category probabilities, and mask-pooled class distributions and
embeddings. The stage backends never touch onnxruntime themselves.

Errors are one line naming the fix: a missing model file names the file, ``physgraph
train`` and ``<stage>.model=PATH``; a missing onnxruntime names ``pip install
'physgraph[learned]'``. The session is opened with ``plugins/onnx_session.py`` like every
other ONNX backend. Instance grouping (``instances.py``) and mask pooling
(``pooling.py``) are numpy only, so serving imports no torch.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.optional import require
from physgraph_core.types import Frame

from .inputs import resize_nearest, resize_rgb
from .pooling import cell_index, cell_mean, masked_average_pool

__all__ = [
    "DEFAULT_MODEL", "FrameOutputs", "LearnedRuntime", "best_class",
    "clear_runtimes", "default_model_path", "get_runtime", "resolve_model_path",
    "require_onnxruntime",
]

DEFAULT_MODEL = "models/perception.onnx"  # inside the package (physgraph_plugins.learned)
OUTPUT_NAMES = ("foreground", "boundary", "offset", "part", "motion", "category", "features")
_SOFTMAX = ("part", "motion", "category")
_SIGMOID = ("foreground", "boundary")


def default_model_path() -> Path:
    """Where the shipped weights live: ``plugins/learned/models/perception.onnx``."""
    return Path(str(resources.files(__package__).joinpath(DEFAULT_MODEL)))


def resolve_model_path(model: str) -> Path:
    """The file a ``model`` config value names ('' = the shipped model)."""
    return Path(model).expanduser() if model else default_model_path()


def require_onnxruntime() -> None:
    """Raise a one-line error naming the install command if onnxruntime is absent."""
    require("onnxruntime", "a learned backend", extra="learned")


def _group_instances() -> Callable[..., np.ndarray]:
    """``instances.group_instances`` (numpy only: serving needs no torch)."""
    from .instances import group_instances

    return group_instances


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return (1.0 / (1.0 + np.exp(-np.clip(x, -60.0, 60.0)))).astype(np.float32)


def _softmax(x: np.ndarray, axis: int = 0) -> np.ndarray:
    e = np.exp(x - x.max(axis=axis, keepdims=True))
    return (e / e.sum(axis=axis, keepdims=True)).astype(np.float32)


def best_class(dist: np.ndarray) -> tuple[int, float]:
    """(index, probability) of the likeliest class of a pooled distribution, class 0
    (background / ignore) left out and the rest renormalised; (0, 0.0) if nothing is left."""
    d = np.asarray(dist, np.float64)
    rest = d[1:]
    total = float(rest.sum())
    if len(rest) == 0 or total <= 0.0:
        return 0, 0.0
    k = int(np.argmax(rest))
    return k + 1, float(rest[k] / total)


@dataclass
class FrameOutputs:
    """The model's outputs for one frame, as probabilities on the stride-4 grid.

    ``foreground``/``boundary`` (h, w), ``offset`` (2, h, w) in grid cells, ``part``
    (P, h, w), ``motion`` (M, h, w), ``category`` (C, h, w) softmax probabilities,
    ``features`` (D, hf, wf) L2-normalised; ``frame_size`` is the frame's (W, H). Grid
    cell (r, c) covers the frame pixels with ``y * h // H == r`` and ``x * w // W == c``.
    """

    frame_size: tuple[int, int]
    foreground: np.ndarray
    boundary: np.ndarray
    offset: np.ndarray
    part: np.ndarray
    motion: np.ndarray
    category: np.ndarray
    features: np.ndarray
    _memo: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def grid_size(self) -> tuple[int, int]:
        """(w, h) of the stride-4 grid."""
        return int(self.foreground.shape[1]), int(self.foreground.shape[0])

    def _map(self, name: str) -> np.ndarray:
        arr = np.asarray(getattr(self, name), np.float32)
        return arr[None] if arr.ndim == 2 else arr

    # -- instances -------------------------------------------------------------------------
    def instance_ids(self, threshold: float = 0.5, min_cells: int = 8, nms_size: int = 5,
                     sigma: float = 1.0) -> np.ndarray:
        """(h, w) int32 instance ids on the grid (0 = background), by ``group_instances``."""
        key = ("ids", threshold, min_cells, nms_size, sigma)
        if key not in self._memo:
            group_instances = _group_instances()
            self._memo[key] = group_instances(self.foreground, self.offset, min_cells,
                                              threshold=threshold, nms_size=nms_size,
                                              sigma=sigma)
        return self._memo[key]

    def instance_labels(self, threshold: float = 0.5, min_cells: int = 8, nms_size: int = 5,
                        sigma: float = 1.0) -> np.ndarray:
        """(H, W) int32 instance ids at frame resolution (0 = background; 1..K, largest
        vote first).

        Ids are grown by one cell into unassigned cells, upsampled nearest, and cut by the
        bilinearly upsampled foreground probability, so outlines follow the foreground at
        frame resolution rather than the 4-pixel grid.
        """
        from scipy import ndimage

        key = ("labels", threshold, min_cells, nms_size, sigma)
        if key in self._memo:
            return self._memo[key]
        ids = self.instance_ids(threshold, min_cells, nms_size, sigma)
        W, H = self.frame_size
        if int(ids.max()) == 0:
            labels = np.zeros((H, W), np.int32)
        else:
            grown = np.where(ids > 0, ids, ndimage.grey_dilation(ids, size=3)).astype(np.int32)
            labels = cv2.resize(grown, (W, H), interpolation=cv2.INTER_NEAREST)
            labels[self.upsample("foreground")[0] <= threshold] = 0
        self._memo[key] = labels
        return labels

    def instance_masks(self, threshold: float = 0.5, min_cells: int = 8, nms_size: int = 5,
                       sigma: float = 1.0) -> list[np.ndarray]:
        """Frame-resolution bool masks of ``instance_labels``, one per id 1..K."""
        labels = self.instance_labels(threshold, min_cells, nms_size, sigma)
        return [labels == k for k in range(1, int(labels.max()) + 1)]

    # -- per-pixel probabilities -----------------------------------------------------------
    def upsample(self, name: str, window: tuple[int, int, int, int] | None = None
                 ) -> np.ndarray:
        """(C, h, w) bilinear values of output ``name`` at frame resolution, over the pixel
        ``window`` (x0, y0, x1, y1; default the whole frame)."""
        grid = self._map(name)
        W, H = self.frame_size
        x0, y0, x1, y1 = window if window is not None else (0, 0, W, H)
        gh, gw = grid.shape[1:]
        xs = ((np.arange(x0, x1, dtype=np.float32) + 0.5) * gw / W - 0.5).astype(np.float32)
        ys = ((np.arange(y0, y1, dtype=np.float32) + 0.5) * gh / H - 0.5).astype(np.float32)
        mx, my = np.meshgrid(xs, ys)
        hwc = np.ascontiguousarray(grid.transpose(1, 2, 0))
        out = cv2.remap(hwc, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        out = out.reshape(y1 - y0, x1 - x0, grid.shape[0])
        return np.ascontiguousarray(out.transpose(2, 0, 1))

    def cells(self, grid_shape: tuple[int, int]) -> np.ndarray:
        """(H, W) int64: the index (r * w + c) of each frame pixel's cell on an (h, w) grid."""
        W, H = self.frame_size
        return cell_index(H, W, int(grid_shape[0]), int(grid_shape[1]))

    def pool(self, name: str, mask: np.ndarray) -> np.ndarray:
        """(C,) mean of output ``name`` over the pixels of ``mask`` (frame resolution),
        each pixel taking its grid cell's value; zeros for an empty mask."""
        grid = self._map(name)
        return cell_mean(grid, mask, self.cells(grid.shape[1:]))

    def pool_labels(self, name: str, labels: np.ndarray) -> np.ndarray:
        """(K + 1, C): ``pool`` over every id 0..K of a label image at once (zeros where
        an id has no pixels)."""
        grid = self._map(name)
        flat = grid.reshape(grid.shape[0], -1)
        n_cells = flat.shape[1]
        lab = np.asarray(labels, np.int64)
        k = int(lab.max()) + 1 if lab.size else 1
        counts = np.bincount((lab * n_cells + self.cells(grid.shape[1:])).ravel(),
                             minlength=k * n_cells).reshape(k, n_cells).astype(np.float32)
        sizes = np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
        return (counts @ flat.T / sizes).astype(np.float32)

    def embedding(self, mask: np.ndarray) -> np.ndarray:
        """Masked average pooling of ``features`` over ``mask`` (``pooling.py``, the
        paper's MAP); zeros for an empty mask."""
        feat = self._map("features")
        return masked_average_pool(feat, mask, self.cells(feat.shape[1:]))


class LearnedRuntime:
    """One onnxruntime session on one PerceptionNet export, with a per-frame output cache."""

    def __init__(self, path: Path, session: Any, *, cache_frames: int = 8) -> None:
        self.path = path
        self.session = session
        inputs = {i.name: i for i in session.get_inputs()}
        missing = [n for n in ("rgb", "depth") if n not in inputs]
        outputs = [o.name for o in session.get_outputs()]
        absent = [n for n in OUTPUT_NAMES if n not in outputs]
        if missing or absent:
            raise ConfigError(f"{path} is not a PerceptionNet export: it lacks "
                              f"{missing + absent}; it has inputs {list(inputs)} and outputs "
                              f"{outputs} (export with plugins/learned/export.py)")
        shape = list(inputs["rgb"].shape)
        if len(shape) != 4 or not all(isinstance(d, int) and d > 0 for d in shape[2:]):
            raise ConfigError(f"{path}: the rgb input has shape {shape}; the learned backends "
                              "need an export at one fixed size (1, 3, h, w)")
        self.input_size = (int(shape[3]), int(shape[2]))  # (w, h)
        self._check_classes(path, {o.name: o.shape for o in session.get_outputs()})
        feat = next(o for o in session.get_outputs() if o.name == "features")
        self.feature_dim = int(feat.shape[1]) if isinstance(feat.shape[1], int) else 0
        self.cache_frames = max(1, int(cache_frames))
        self._cache: OrderedDict[tuple[Any, ...], FrameOutputs] = OrderedDict()
        self._lock = threading.Lock()
        self.forward_passes = 0  # how many frames actually ran (the rest were cache hits)

    @staticmethod
    def _check_classes(path: Path, shapes: dict[str, Any]) -> None:
        """The class heads must match ``labels.py`` (the knowledge base's categories)."""
        from .labels import CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES

        for name, classes in (("part", PART_CLASSES), ("motion", MOTION_CLASSES),
                              ("category", CATEGORY_CLASSES)):
            shape = shapes.get(name)
            n = shape[1] if shape is not None and len(shape) == 4 else None
            if isinstance(n, int) and n != len(classes):
                raise ConfigError(f"{path}: its {name} head has {n} classes but this version "
                                  f"has {len(classes)} ({name} classes in "
                                  "plugins/learned/labels.py); retrain with `physgraph train`")

    # -- input -----------------------------------------------------------------------------
    def prepare(self, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
        """The model inputs for ``frame``: rgb (1, 3, h, w) in [0, 1], depth (1, 1, h, w) m."""
        from ..detectors.onnx_detector import rgb_uint8

        rgb = rgb_uint8(frame)
        w, h = self.input_size
        small = resize_rgb(rgb, w, h)  # as in training (inputs.py)
        depth = resize_nearest(np.asarray(frame.depth, np.float32), w, h)
        depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.float32(0.0))
        x = (small.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        return np.ascontiguousarray(x), np.ascontiguousarray(depth[None, None])

    # -- inference -------------------------------------------------------------------------
    def outputs(self, frame: Frame) -> FrameOutputs:
        """The decoded outputs for ``frame``, computed once per frame (LRU cache)."""
        rgb, depth = self.prepare(frame)
        digest = hashlib.blake2b(rgb.tobytes(), digest_size=16)
        digest.update(depth.tobytes())
        H, W = frame.depth.shape
        key = (int(frame.index), W, H, digest.hexdigest())
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
            raw = self.session.run(list(OUTPUT_NAMES), {"rgb": rgb, "depth": depth})
            self.forward_passes += 1
            out = self.decode(dict(zip(OUTPUT_NAMES, raw)), (W, H))
            self._cache[key] = out
            while len(self._cache) > self.cache_frames:
                self._cache.popitem(last=False)
            return out

    @staticmethod
    def decode(raw: dict[str, np.ndarray], frame_size: tuple[int, int]) -> FrameOutputs:
        """Probabilities from the network's logits (batch 1)."""
        get: Callable[[str], np.ndarray] = lambda n: np.asarray(raw[n][0], np.float32)  # noqa: E731
        return FrameOutputs(
            frame_size=(int(frame_size[0]), int(frame_size[1])),
            foreground=_sigmoid(get("foreground")[0]),
            boundary=_sigmoid(get("boundary")[0]),
            offset=get("offset"),
            part=_softmax(get("part")),
            motion=_softmax(get("motion")),
            category=_softmax(get("category")),
            features=get("features"),
        )

    def clear(self) -> None:
        """Forget the cached frames."""
        with self._lock:
            self._cache.clear()


_RUNTIMES: dict[tuple[str, int, int], LearnedRuntime] = {}
_RUNTIMES_LOCK = threading.Lock()


def get_runtime(model: str, *, threads: int = 0, key: str = "model",
                cache_frames: int = 8) -> LearnedRuntime:
    """The shared runtime of the model file ``model`` ('' = the shipped one).

    One runtime per file (by resolved path, size and mtime, so a re-exported file is
    reloaded): the first backend to ask sets its ``threads``. ``key`` is the config key
    that holds the path (``detector.model``), named by the errors.
    """
    require_onnxruntime()
    path = resolve_model_path(model)
    if not path.is_file():
        raise ConfigError(f"{key}: the learned perception model {path} does not exist; train "
                          f"one with `physgraph train` or pass {key}=PATH to an exported "
                          "model.onnx")
    if threads < 0:
        prefix = key.rsplit(".", 1)[0]
        raise ConfigError(f"{prefix}.threads must be >= 0 (0 = onnxruntime's default), got "
                          f"{threads}")
    stat = path.stat()
    ident = (str(path.resolve()), int(stat.st_size), int(stat.st_mtime_ns))
    with _RUNTIMES_LOCK:
        runtime = _RUNTIMES.get(ident)
        if runtime is None:
            from ..onnx_session import open_session

            session = open_session(str(path), key, "learned perception", providers=[],
                                   threads=threads, prefix=key.rsplit(".", 1)[0])
            runtime = LearnedRuntime(path, session, cache_frames=cache_frames)
            _RUNTIMES[ident] = runtime
        return runtime


def clear_runtimes() -> None:
    """Drop every shared runtime (tests; a long-lived process swapping models)."""
    with _RUNTIMES_LOCK:
        _RUNTIMES.clear()
