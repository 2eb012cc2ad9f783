"""Per-detection features from an image-encoder ONNX (a CLIP or DINO visual tower).

Two modes (``mode``):

* ``dense`` -- the paper's MAP: the whole frame, letterboxed (top-left, aspect kept) to
  the model's SxS input, gives a feature map (B, D, h, w) or patch tokens (B, N, D)
  (leading CLS / register tokens are dropped: the last h*w tokens form the grid). Each
  image pixel takes the L2-normalised feature of the cell it falls in, and a detection's
  vector is the mean of those over its mask, L2-normalised -- exactly
  ``masked_average_pool`` on the nearest-upsampled map, computed per cell so no
  full-resolution (H, W, D) array is built and no mask is too small to count.
* ``crop`` -- each detection's box (grown by ``crop_margin``) is cropped, resized keeping
  aspect, padded to square with the mean colour, normalised with ``mean``/``std``, and
  encoded: one vector per crop (a (B, D) output as is, tokens' first (CLS) token, a map's
  spatial mean). Use it for towers that only return a pooled embedding (CLIP's).

The output is (N, dim) float32 with unit rows (zero rows for empty masks); ``dim`` comes
from the model's output shape, or from one dry run where the export left it symbolic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.toolkit.features import l2_normalize
from physgraph_core.types import Detection, Frame

from ..onnx_session import numpy_type, open_session, pick_name, static_dim

CLIP_MEAN = [0.48145466, 0.4578275, 0.40821073]
CLIP_STD = [0.26862954, 0.26130258, 0.27577711]
DEFAULT_INPUT_SIZE = 224
IMAGE_INPUTS = ("pixel_values", "images", "image", "input", "input_image", "x")
MODES = ("dense", "crop")


@dataclass
class OnnxEmbedderConfig(PluginConfig):
    name: str = "onnx"
    model_path: str = ""  # image encoder ONNX: input Bx3xSxS normalised RGB
    mode: str = "dense"  # dense (feature map + MAP) or crop (one vector per box crop)
    input_size: int = 0  # S; 0 = from the model (224 if it is dynamic)
    mean: list[float] = field(default_factory=lambda: list(CLIP_MEAN))  # RGB in [0, 1]
    std: list[float] = field(default_factory=lambda: list(CLIP_STD))
    output: str = ""  # output tensor to use; "" = the model's first output
    crop_margin: float = 0.1  # crop mode: grow each box by this fraction per side
    batch_size: int = 16  # crop mode: crops per run (1 if the export fixes batch 1)
    providers: list[str] = field(default_factory=lambda: ["CPUExecutionProvider"])
    threads: int = 0  # onnxruntime intra-op threads; 0 = its default

    def model_files(self) -> dict[str, str]:
        return {"model_path": self.model_path}


class OnnxEmbedder(Embedder):
    """An ONNX visual encoder, pooled over masks (dense) or run on box crops (crop)."""

    def __init__(self, cfg: OnnxEmbedderConfig) -> None:
        self.cfg = cfg
        _check_config(cfg)
        self.mean = np.array(cfg.mean, np.float32)
        self.std = np.array(cfg.std, np.float32)
        key = "embedder.model_path"
        self.session = open_session(cfg.model_path, key, "image encoder",
                                    providers=cfg.providers, threads=cfg.threads,
                                    prefix="embedder")
        inputs = {i.name: i for i in self.session.get_inputs()}
        self.input_name = pick_name(list(inputs), IMAGE_INPUTS, "image input", "image encoder",
                                    key)
        shape = list(inputs[self.input_name].shape)
        self.input_dtype = numpy_type(inputs[self.input_name].type)
        self.size = self._input_size(shape)
        self.max_batch = 1 if static_dim(shape[0]) == 1 else max(1, cfg.batch_size)
        outputs = {o.name: o for o in self.session.get_outputs()}
        if cfg.output and cfg.output not in outputs:
            raise ConfigError(f"embedder.output: the model at {cfg.model_path} has no output "
                              f"{cfg.output!r}; it has {list(outputs)}")
        self.output_name = cfg.output or next(iter(outputs))
        self._dim = self._output_dim(list(outputs[self.output_name].shape))

    # -- setup -----------------------------------------------------------------------------
    def _input_size(self, shape: list[object]) -> int:
        if len(shape) != 4 or static_dim(shape[1]) != 3:
            raise ConfigError(f"embedder.model_path: the encoder input {self.input_name!r} has "
                              f"shape {shape}; expected Bx3xSxS")
        fixed = {static_dim(d) for d in shape[2:]} - {None}
        if len(fixed) > 1:
            raise ConfigError(f"embedder.model_path: the encoder input {shape} is not square")
        model_size = fixed.pop() if fixed else None
        want = self.cfg.input_size
        if want and model_size and want != model_size:
            raise ConfigError(f"embedder.input_size is {want} but the model at "
                              f"{self.cfg.model_path} takes {model_size}x{model_size}")
        return want or model_size or DEFAULT_INPUT_SIZE

    def _output_dim(self, shape: list[object]) -> int:
        rank = len(shape)
        dense = self.cfg.mode == "dense"
        if dense and rank not in (3, 4):
            raise ConfigError(
                f"embedder.mode=dense needs a feature map (B, D, h, w) or patch tokens "
                f"(B, N, D), but output {self.output_name!r} of {self.cfg.model_path} has "
                f"shape {shape}: a pooled embedding; use embedder.mode=crop")
        if rank not in (2, 3, 4):
            raise ConfigError(f"embedder.model_path: output {self.output_name!r} has shape "
                              f"{shape}; expected (B, D), (B, N, D) or (B, D, h, w)")
        dim = static_dim(shape[1] if rank == 4 else shape[-1])
        if dim is None:  # symbolic in the export: one dry run tells
            probe = np.zeros((1, self.size, self.size, 3), np.float32)
            dim = int(self._vectors_or_map(probe).shape[1 if rank == 4 else -1])
        return dim

    @property
    def dim(self) -> int:
        return self._dim

    # -- inference -------------------------------------------------------------------------
    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        if not detections:
            return np.zeros((0, self.dim), np.float32)
        rgb = _rgb_unit(frame)
        if self.cfg.mode == "dense":
            return self._dense(rgb, [d.mask for d in detections])
        return self._crops(rgb, detections)

    def _vectors_or_map(self, images: np.ndarray) -> np.ndarray:
        """Run the encoder on (B, S, S, 3) images in [0, 1] (normalised here)."""
        x = ((images - self.mean) / self.std).transpose(0, 3, 1, 2)
        out = self.session.run([self.output_name],
                               {self.input_name: np.ascontiguousarray(x, self.input_dtype)})[0]
        return np.asarray(out, np.float32)

    def _dense(self, rgb: np.ndarray, masks: list[np.ndarray]) -> np.ndarray:
        H, W = rgb.shape[:2]
        r = self.size / max(H, W)
        nh, nw = max(1, int(round(H * r))), max(1, int(round(W * r)))
        canvas = np.empty((self.size, self.size, 3), np.float32)
        canvas[:] = self.mean  # pads to zero after normalisation
        canvas[:nh, :nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_AREA)
        fmap = self._grid(self._vectors_or_map(canvas[None]))  # (h, w, D)
        gh, gw, dim = fmap.shape
        unit = l2_normalize(fmap.reshape(-1, dim))
        # the cell each image pixel falls in (pixel centres through the letterbox)
        rows = np.minimum(((np.arange(H) + 0.5) * r * gh / self.size).astype(int), gh - 1)
        cols = np.minimum(((np.arange(W) + 0.5) * r * gw / self.size).astype(int), gw - 1)
        cell = rows[:, None] * gw + cols[None, :]
        out = np.zeros((len(masks), dim), np.float32)
        for i, mask in enumerate(masks):
            if mask.shape != (H, W):
                raise InputError(f"detection {i} mask has shape {mask.shape}, the frame is "
                                 f"{(H, W)}", field="mask")
            counts = np.bincount(cell[mask.astype(bool)], minlength=gh * gw).astype(np.float32)
            if counts.sum() > 0:
                out[i] = counts @ unit / counts.sum()
        return l2_normalize(out)

    def _grid(self, out: np.ndarray) -> np.ndarray:
        """The (h, w, D) feature grid of a dense output for one image."""
        if out.ndim == 4:
            return out[0].transpose(1, 2, 0)
        tokens = out[0]  # (N, D): maybe CLS / register tokens, then an h x w grid
        n = tokens.shape[0]
        for extra in range(0, min(n, 17)):
            side = int(round(np.sqrt(n - extra)))
            if side > 0 and side * side == n - extra:
                return tokens[extra:].reshape(side, side, -1)
        raise ConfigError(f"embedder.model_path: cannot read {n} output tokens as a square "
                          "patch grid (after up to 16 CLS/register tokens); export the "
                          "patch features as a (B, D, h, w) map")

    def _crops(self, rgb: np.ndarray, detections: list[Detection]) -> np.ndarray:
        out = np.zeros((len(detections), self.dim), np.float32)
        todo = [(i, d) for i, d in enumerate(detections) if d.mask.any()]
        crops = [self._crop(rgb, Detection.box_of(d.mask)) for _, d in todo]
        for start in range(0, len(crops), self.max_batch):
            batch = np.stack(crops[start:start + self.max_batch])
            vecs = self._pooled(self._vectors_or_map(batch))
            for (i, _), v in zip(todo[start:start + self.max_batch], vecs):
                out[i] = v
        return l2_normalize(out)

    def _crop(self, rgb: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
        """The box grown by ``crop_margin``, resized keeping aspect, padded with the mean."""
        H, W = rgb.shape[:2]
        x0, y0, x1, y1 = box
        mx, my = self.cfg.crop_margin * (x1 - x0), self.cfg.crop_margin * (y1 - y0)
        x0, y0 = max(0, int(x0 - mx)), max(0, int(y0 - my))
        x1, y1 = min(W, int(np.ceil(x1 + mx))), min(H, int(np.ceil(y1 + my)))
        patch = rgb[y0:y1, x0:x1]
        h, w = patch.shape[:2]
        r = self.size / max(h, w)
        nh, nw = max(1, int(round(h * r))), max(1, int(round(w * r)))
        canvas = np.empty((self.size, self.size, 3), np.float32)
        canvas[:] = self.mean
        top, left = (self.size - nh) // 2, (self.size - nw) // 2
        interp = cv2.INTER_AREA if r < 1 else cv2.INTER_LINEAR
        canvas[top:top + nh, left:left + nw] = cv2.resize(patch, (nw, nh), interpolation=interp)
        return canvas

    @staticmethod
    def _pooled(out: np.ndarray) -> np.ndarray:
        """One (B, D) vector per crop from any output rank."""
        if out.ndim == 2:
            return out
        if out.ndim == 3:
            return out[:, 0]  # CLS token
        return out.mean(axis=(2, 3))


def _check_config(c: OnnxEmbedderConfig) -> None:
    if c.mode not in MODES:
        raise ConfigError(f"embedder.mode must be one of {MODES}, got {c.mode!r}")
    if len(c.mean) != 3 or len(c.std) != 3 or min(c.std) <= 0:
        raise ConfigError(f"embedder.mean and embedder.std must be 3 numbers (RGB, std > 0), "
                          f"got mean={list(c.mean)} std={list(c.std)}")
    if c.input_size < 0:
        raise ConfigError(f"embedder.input_size must be >= 0 (0 = from the model), "
                          f"got {c.input_size}")
    if not 0.0 <= c.crop_margin <= 1.0:
        raise ConfigError(f"embedder.crop_margin must be in [0, 1], got {c.crop_margin}")
    if c.batch_size < 1:
        raise ConfigError(f"embedder.batch_size must be >= 1, got {c.batch_size}")


def _rgb_unit(frame: Frame) -> np.ndarray:
    """The frame's uint8 colour image as float32 in [0, 1]."""
    rgb = frame.rgb
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}",
                         path=frame.source or None, frame=frame.index, field="rgb")
    return rgb.astype(np.float32) / 255.0


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="onnx",
        factory=OnnxEmbedder,
        config=OnnxEmbedderConfig,
        requires=("onnxruntime",),
        description="CLIP/DINO-style ONNX image encoder: dense map + masked average pooling, "
                    "or one vector per box crop",
    )
