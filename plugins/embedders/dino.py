"""DINOv2 / DINOv3 dense features, pooled per mask (the paper's MAP over DINO patches).

The ViT runs once per frame on the whole image; its patch tokens form an (h, w, D) grid
of L2-normalised features. Each mask is pooled **on the grid**: the mask is downsampled
by pixel area (``cv2.INTER_AREA``), so a patch counts by the fraction of it the mask
covers. That is exactly MAP over the grid upsampled (nearest) to the image, at grid cost
(no (H, W, D) map is ever built: 640x480x768 floats would be ~1 GB), and a one-pixel mask
still lands on its patch instead of vanishing. Checkpoints are Hugging Face folders
(``config.json`` + ``model.safetensors``); see docs/backends-embedders.md for converting.

This module also holds the small helpers the other model-backed embedders share
(checkpoint checks, device/thread set-up, area pooling); none imports torch at top level.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Embedder, PluginConfig
from physgraph_core.optional import require
from physgraph_core.toolkit.features import l2_normalize
from physgraph_core.types import Detection, Frame

if TYPE_CHECKING:
    import torch

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
WEIGHT_FILES = ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin",
                "pytorch_model.bin.index.json")
DINO_MODEL_TYPES = ("dinov2", "dinov2_with_registers", "dinov3_vit")


# --- shared helpers ---------------------------------------------------------------------


def hf_model_dir(path: str, key: str, what: str) -> Path:
    """The checked Hugging Face checkpoint folder at ``path`` (``key`` names the config key).

    Raises ``ConfigError`` naming the key and the missing file, so a user sees at once
    which setting to fix and what the folder lacks.
    """
    if not path:
        raise ConfigError(f"{key} is not set: give the folder of a Hugging Face {what} "
                          "checkpoint (config.json + model.safetensors); "
                          "see docs/backends-embedders.md")
    folder = Path(path).expanduser()
    if folder.is_file():
        raise ConfigError(f"{key}: {folder} is a file; a Hugging Face {what} checkpoint is "
                          "a folder with config.json + model.safetensors (convert a .pth as "
                          "docs/backends-embedders.md shows)")
    if not folder.is_dir():
        raise ConfigError(f"{key}: checkpoint folder {folder} does not exist")
    if not (folder / "config.json").is_file():
        raise ConfigError(f"{key}: {folder / 'config.json'} not found "
                          f"(not a Hugging Face {what} checkpoint folder)")
    if not any((folder / f).is_file() for f in WEIGHT_FILES):
        raise ConfigError(f"{key}: no weights in {folder}: expected {folder / WEIGHT_FILES[0]} "
                          f"(or {', '.join(WEIGHT_FILES[1:])})")
    return folder


def torch_device(device: str, threads: int, key: str) -> "torch.device":
    """The torch device ``device`` names; ``threads > 0`` sets torch's CPU thread count.

    ``torch.set_num_threads`` is process-wide: the last embedder built decides.
    """
    import torch

    if threads < 0:
        raise ConfigError(f"{key}.threads must be >= 0 (0 = torch's default), got {threads}")
    if threads > 0:
        torch.set_num_threads(threads)
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ConfigError(f"{key}.device: {device!r} is not a torch device ({exc})") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{key}.device is {device!r} but this torch has no CUDA device")
    return dev


def image_norm(folder: Path, default_mean: tuple[float, ...],
               default_std: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Mean/std from the checkpoint's ``preprocessor_config.json``, else the defaults.

    DINOv3's satellite models and some CLIPs use their own statistics; reading them keeps
    the input distribution the network was trained on.
    """
    mean, std = default_mean, default_std
    pre = folder / "preprocessor_config.json"
    if pre.is_file():
        data = json.loads(pre.read_text())
        mean = tuple(data.get("image_mean", mean))
        std = tuple(data.get("image_std", std))
    return np.asarray(mean, np.float32), np.asarray(std, np.float32)


def area_pool(unit_grid: np.ndarray, masks: list[np.ndarray]) -> np.ndarray:
    """MAP of a unit-feature grid (h, w, D) over full-resolution masks: (N, D) unit rows.

    Each mask is downsampled by area, so every grid cell weighs the fraction of it the
    mask covers: identical to MAP over the grid upsampled (nearest) to the mask
    resolution. Empty masks give zero rows.
    """
    h, w, dim = unit_grid.shape
    if not masks:
        return np.zeros((0, dim), np.float32)
    cover = np.stack([
        cv2.resize(m.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        if m.shape != (h, w) else m.astype(np.float32)
        for m in masks
    ]).reshape(len(masks), h * w)
    pooled = cover @ unit_grid.reshape(h * w, dim).astype(np.float32)
    pooled[~np.asarray([m.any() for m in masks])] = 0.0
    return l2_normalize(pooled)


def network_size(height: int, width: int, long_side: int, patch: int) -> tuple[int, int]:
    """(H', W'): the image's long side scaled to ``long_side``, both multiples of ``patch``."""
    scale = long_side / max(height, width)
    return (max(patch, int(round(height * scale / patch)) * patch),
            max(patch, int(round(width * scale / patch)) * patch))


def tensor_of(rgb: np.ndarray, mean: np.ndarray, std: np.ndarray) -> "torch.Tensor":
    """(1, 3, H, W) float32 tensor of a uint8 RGB image, normalised by ``mean``/``std``."""
    import torch

    x = (rgb.astype(np.float32) / 255.0 - mean) / std
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))[None]


# --- the embedder -----------------------------------------------------------------------


@dataclass
class DinoConfig(PluginConfig):
    name: str = "dino"
    model_path: str = ""  # Hugging Face folder: config.json + model.safetensors
    input_size: int = 448  # long side of the network input (px), rounded to the patch size
    device: str = "cpu"
    threads: int = 0  # torch CPU threads (0 = torch's default)

    def model_files(self) -> dict[str, str]:
        return {"model_path": self.model_path}


class DinoEmbedder(Embedder):
    """Masked Average Pooling of L2-normalised DINOv2/DINOv3 patch features."""

    def __init__(self, cfg: DinoConfig) -> None:
        torch = require("torch", "embedder 'dino'", extra="dino")
        require("transformers", "embedder 'dino'", extra="dino")
        from transformers import AutoConfig, AutoModel

        folder = hf_model_dir(cfg.model_path, "embedder.model_path", "DINOv2/DINOv3")
        self.device = torch_device(cfg.device, cfg.threads, "embedder")
        hf_cfg = AutoConfig.from_pretrained(folder, local_files_only=True)
        if hf_cfg.model_type not in DINO_MODEL_TYPES:
            raise ConfigError(
                f"embedder.model_path: {folder} holds a {hf_cfg.model_type!r} model; the dino "
                f"embedder takes a ViT of type {', '.join(DINO_MODEL_TYPES)}")
        patch = hf_cfg.patch_size
        self.patch = int(patch[0] if isinstance(patch, (list, tuple)) else patch)
        if cfg.input_size < self.patch:
            raise ConfigError(f"embedder.input_size must be >= the patch size {self.patch}, "
                              f"got {cfg.input_size}")
        self.cfg = cfg
        self.model: Any = AutoModel.from_pretrained(folder, local_files_only=True)
        self.model.eval().to(self.device)
        self.mean, self.std = image_norm(folder, IMAGENET_MEAN, IMAGENET_STD)
        self._dim = int(hf_cfg.hidden_size)
        self._torch = torch

    @property
    def dim(self) -> int:
        return self._dim

    def patch_grid(self, rgb: np.ndarray) -> np.ndarray:
        """(h, w, D) L2-normalised patch features of the whole image (last hidden state)."""
        hn, wn = network_size(rgb.shape[0], rgb.shape[1], self.cfg.input_size, self.patch)
        small = cv2.resize(rgb, (wn, hn), interpolation=cv2.INTER_AREA
                           if hn < rgb.shape[0] else cv2.INTER_CUBIC)
        x = tensor_of(small, self.mean, self.std).to(self.device)
        with self._torch.inference_mode():
            tokens = self.model(pixel_values=x).last_hidden_state[0]
        gh, gw = hn // self.patch, wn // self.patch
        # CLS and register tokens come first; the last gh * gw tokens are the patches.
        grid = tokens[-gh * gw:].float().cpu().numpy().reshape(gh, gw, -1)
        return l2_normalize(grid)

    def embed(self, frame: Frame, detections: list[Detection]) -> np.ndarray:
        if not detections:
            return np.zeros((0, self.dim), np.float32)
        return area_pool(self.patch_grid(frame.rgb), [d.mask for d in detections])


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="embedder",
        name="dino",
        factory=DinoEmbedder,
        config=DinoConfig,
        requires=("torch", "transformers"),
        description="DINOv2/DINOv3 patch features, masked average pooling (HF checkpoint)",
    )
