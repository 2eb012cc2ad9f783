"""Bringing a frame to the model's working size: one implementation for training and serving.

Why a module of its own: the net must see at serving time exactly what it saw in
training, so the training targets (``labels.SceneTargets.frame``) and the runtime
(``runtime.LearnedRuntime.prepare``) resize through these two functions. RGB is
area-averaged when shrunk (linear when grown); depth and label maps take the nearest
pixel by pixel centres, so no depth or id is invented across an object's outline.
Numpy and OpenCV only (serving imports no torch).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["resize_nearest", "resize_rgb"]


def resize_nearest(img: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest-neighbour resize by pixel centres (exact for any dtype)."""
    h, w = img.shape[:2]
    if (w, h) == (width, height):
        return img
    ys = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.int64), h - 1)
    xs = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.int64), w - 1)
    return img[ys[:, None], xs[None, :]]


def resize_rgb(rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    """``rgb`` at (width, height): area average when shrinking, linear otherwise."""
    h, w = rgb.shape[:2]
    if (w, h) == (width, height):
        return rgb
    interp = cv2.INTER_AREA if (w > width and h > height) else cv2.INTER_LINEAR
    return cv2.resize(rgb, (width, height), interpolation=interp)
