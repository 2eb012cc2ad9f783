"""CLIP image features per detection crop, plus CLIP text features for labels and queries.

Each detection becomes one square crop: its mask's box grown by ``crop_margin`` of the
longer side on every edge (at least ``min_crop`` pixels), filled with the network's mean
colour where it leaves the image. With ``mask_background`` (default) every pixel outside
the mask is set to that mean colour too ("greyed": it normalises to ~0), so the feature
describes the object, not what lies around it: the same object keeps its feature when
the clutter behind it changes between views, and two objects on one shelf do not share
one. The square crop is resized to the network's input without distortion or
centre-cropping, so elongated objects are seen whole.

Two backends behave the same: ``open_clip`` (``open_clip.create_model_and_transforms``
with a local weights file; needs ``open_clip_torch`` and torchvision) and
``transformers`` (a local Hugging Face ``CLIPModel`` folder). Image and text features are
L2-normalised, so ``encode_text(labels) @ embed(...).T`` are cosines.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.optional import require
from physgraph_core.toolkit.features import l2_normalize
from physgraph_core.types import Detection, Frame

from .dino import hf_model_dir, image_norm, torch_device

OPENAI_MEAN = (0.48145466, 0.4578275, 0.40821073)
OPENAI_STD = (0.26862954, 0.26130258, 0.27577711)
BACKENDS = ("open_clip", "transformers")


@dataclass
class ClipConfig(PluginConfig):
    name: str = "clip"
    backend: str = "transformers"  # open_clip | transformers
    model_name: str = "ViT-L-14-quickgelu"  # open_clip architecture (open_clip.list_models())
    checkpoint_path: str = ""  # open_clip: local weights file (.bin / .pt / .safetensors)
    model_path: str = ""  # transformers: local CLIPModel folder (config.json + weights)
    crop_margin: float = 0.1  # box growth on each side, as a fraction of its longer side
    min_crop: int = 32  # smallest crop side in pixels (tiny masks keep some context)
    mask_background: bool = True  # grey out everything outside the mask in the crop
    batch_size: int = 32
    device: str = "cpu"
    threads: int = 0  # torch CPU threads (0 = torch's default)

    def model_files(self) -> dict[str, str]:
        if self.backend == "open_clip":
            return {"checkpoint_path": self.checkpoint_path}
        return {"model_path": self.model_path}


def square_crop(rgb: np.ndarray, mask: np.ndarray, margin: float, min_side: int,
                fill: np.ndarray, mask_background: bool) -> np.ndarray:
    """The square (S, S, 3) uint8 window around ``mask``; outside the image = ``fill``."""
    ys, xs = np.nonzero(mask)
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
    side = max(x1 - x0, y1 - y0)
    side = int(max(min_side, round(side * (1.0 + 2.0 * margin))))
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    wx0, wy0 = cx - side // 2, cy - side // 2
    out = np.empty((side, side, 3), np.uint8)
    out[:] = fill
    H, W = mask.shape
    sx0, sy0 = max(wx0, 0), max(wy0, 0)
    sx1, sy1 = min(wx0 + side, W), min(wy0 + side, H)
    window = rgb[sy0:sy1, sx0:sx1]
    if mask_background:
        window = np.where(mask[sy0:sy1, sx0:sx1, None], window, fill).astype(np.uint8)
    out[sy0 - wy0:sy1 - wy0, sx0 - wx0:sx1 - wx0] = window
    return out


class ClipEmbedder(Embedder):
    """CLIP image features of greyed-background square crops, one per detection."""

    def __init__(self, cfg: ClipConfig) -> None:
        if cfg.backend not in BACKENDS:
            raise ConfigError(f"embedder.backend must be one of {BACKENDS}, got {cfg.backend!r}")
        if cfg.crop_margin < 0 or cfg.min_crop < 1 or cfg.batch_size < 1:
            raise ConfigError("embedder: crop_margin must be >= 0, min_crop and batch_size >= 1")
        torch = require("torch", "embedder 'clip'", extra="clip")
        self.cfg = cfg
        self._torch = torch
        self.device = torch_device(cfg.device, cfg.threads, "embedder")
        self._model: Any = None
        self._tokenizer: Any = None
        if cfg.backend == "transformers":
            self._load_transformers()
        else:
            self._load_open_clip()
        self._model.eval()
        self.fill = np.round(self.mean * 255.0).astype(np.uint8)

    # -- loading -------------------------------------------------------------------------
    def _load_transformers(self) -> None:
        require("transformers", "embedder 'clip' (backend transformers)", extra="clip")
        from transformers import AutoTokenizer, CLIPModel

        folder = hf_model_dir(self.cfg.model_path, "embedder.model_path", "CLIP")
        self._model = CLIPModel.from_pretrained(folder, local_files_only=True).to(self.device)
        self._tokenizer = AutoTokenizer.from_pretrained(folder, local_files_only=True)
        self.mean, self.std = image_norm(folder, OPENAI_MEAN, OPENAI_STD)
        self.size = int(self._model.config.vision_config.image_size)
        self._dim = int(self._model.config.projection_dim)

    def _load_open_clip(self) -> None:
        open_clip = require("open_clip", "embedder 'clip' (backend open_clip)",
                            note="or embedder.backend=transformers with a Hugging Face "
                                 "CLIP folder")
        key = "embedder.checkpoint_path"
        if not self.cfg.checkpoint_path:
            raise ConfigError(f"{key} is not set: give the local open_clip weights file for "
                              f"{self.cfg.model_name} (e.g. open_clip_pytorch_model.bin)")
        path = Path(self.cfg.checkpoint_path).expanduser()
        if not path.is_file():
            raise ConfigError(f"{key}: weights file {path} does not exist")
        if self.cfg.model_name not in open_clip.list_models():
            raise ConfigError(f"embedder.model_name {self.cfg.model_name!r} is not an open_clip "
                              "architecture (see open_clip.list_models())")
        model, _, _ = open_clip.create_model_and_transforms(
            self.cfg.model_name, pretrained=str(path), device=self.device)
        self._model = model
        self._tokenizer = open_clip.get_tokenizer(self.cfg.model_name)
        pre = open_clip.get_model_preprocess_cfg(model)
        size = pre.get("size", 224)
        self.size = int(size[0] if isinstance(size, (list, tuple)) else size)
        self.mean = np.asarray(pre.get("mean", OPENAI_MEAN), np.float32)
        self.std = np.asarray(pre.get("std", OPENAI_STD), np.float32)
        with self._torch.inference_mode():
            probe = model.encode_image(self._torch.zeros(1, 3, self.size, self.size,
                                                         device=self.device))
        self._dim = int(probe.shape[-1])

    # -- features ------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return self._dim

    def crops(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        """(M, S, S, 3) uint8 network-size crops of the detections with non-empty masks."""
        out = []
        for d in detections:
            if not d.mask.any():
                continue
            crop = square_crop(frame.rgb, d.mask, self.cfg.crop_margin, self.cfg.min_crop,
                               self.fill, self.cfg.mask_background)
            interp = cv2.INTER_AREA if crop.shape[0] > self.size else cv2.INTER_CUBIC
            out.append(cv2.resize(crop, (self.size, self.size), interpolation=interp))
        return np.stack(out) if out else np.zeros((0, self.size, self.size, 3), np.uint8)

    def encode_images(self, images: np.ndarray) -> np.ndarray:
        """(M, dim) unit image features of (M, S, S, 3) uint8 network-size images."""
        torch = self._torch
        x = (images.astype(np.float32) / 255.0 - self.mean) / self.std
        batch = torch.from_numpy(np.ascontiguousarray(x.transpose(0, 3, 1, 2)))
        feats = []
        with torch.inference_mode():
            for i in range(0, len(batch), self.cfg.batch_size):
                chunk = batch[i:i + self.cfg.batch_size].to(self.device)
                if self.cfg.backend == "transformers":
                    f = _features(self._model.get_image_features(pixel_values=chunk))
                else:
                    f = self._model.encode_image(chunk)
                feats.append(f.float().cpu().numpy())
        return l2_normalize(np.concatenate(feats)) if feats else np.zeros((0, self.dim),
                                                                          np.float32)

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        out = np.zeros((len(detections), self.dim), np.float32)
        keep = [i for i, d in enumerate(detections) if d.mask.any()]
        if keep:
            out[keep] = self.encode_images(self.crops(frame, detections))
        return out

    def encode_text(self, labels: list[str]) -> np.ndarray:
        """(N, dim) unit CLIP text features, comparable by cosine with ``embed``'s rows."""
        if not labels:
            return np.zeros((0, self.dim), np.float32)
        torch = self._torch
        with torch.inference_mode():
            if self.cfg.backend == "transformers":
                enc = self._tokenizer(list(labels), padding=True, truncation=True,
                                      return_tensors="pt").to(self.device)
                f = _features(self._model.get_text_features(**enc))
            else:
                f = self._model.encode_text(self._tokenizer(list(labels)).to(self.device))
        return l2_normalize(f.float().cpu().numpy())


def _features(out: Any) -> Any:
    """The projected features: transformers >= 5 returns an output object, 4.x a tensor."""
    return out.pooler_output if hasattr(out, "pooler_output") else out


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="clip",
        factory=ClipEmbedder,
        config=ClipConfig,
        requires=("torch", "transformers"),
        description="CLIP features of masked square crops (open_clip or HF checkpoint)",
    )
