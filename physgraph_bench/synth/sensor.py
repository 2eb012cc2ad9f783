"""A structured-light depth-sensor model for the renderers' perfect depth.

The pipeline meets real RGB-D frames (Kinect / RealSense-like) whose depth is quantised,
noisy and full of holes at object outlines, on dark and on shiny surfaces; a benchmark
rendered with perfect depth would not exercise any of that. ``SensorModel.apply`` turns
a rendered depth map into such a measurement, seeded and reproducible, and records
itself as a plain dict in a scene recipe.

Defaults are Kinect v1-like: 7.5 cm baseline, disparity in 1/8 px steps (so the depth
step is z^2 / (8 b f): about 3 mm at 1 m, 2.6 cm at 3 m for f = 580 px), axial noise
sigma = a + b z^2 adapted from Nguyen, Izadi & Lovell 2012 (who fit 0.0012 + 0.0019
(z - 0.4)^2 m; here 0.0012 + 0.0019 z^2 m, a little noisier near the camera).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import cv2
import numpy as np

_MODEL = "structured_light"


@dataclass(frozen=True)
class SensorModel:
    """What a structured-light sensor does to true depth; 0 in the output = no depth.

    Steps, in order: Gaussian axial noise, disparity quantisation, then holes (depth
    edges, dark and saturated pixels, out of range). Any effect is off at 0.
    """

    baseline_m: float = 0.075  # projector-camera baseline (Kinect v1: 7.5 cm)
    disparity_step_px: float = 0.125  # disparity quantum, px (1/8 sub-pixel); 0: none
    noise_a_m: float = 0.0012  # axial noise sigma = noise_a_m + noise_b_per_m * z^2
    noise_b_per_m: float = 0.0019
    edge_rel_threshold: float = 0.05  # a depth jump > this x the nearer depth is an edge
    edge_band_px: int = 2  # pixels within this many px of an edge may lose depth
    edge_dropout: float = 0.8  # chance a pixel in the edge band loses depth
    edge_at_holes: bool = True  # a border with missing depth is an edge too
    dark_threshold: float = 0.15  # luminance (0-1) below which depth starts to drop
    dark_dropout: float = 0.9  # drop chance at luminance 0, falling linearly to 0 at threshold
    specular_threshold: float = 0.98  # all channels at least this bright: a saturated highlight
    specular_dropout: float = 0.9  # drop chance of a saturated pixel
    min_depth: float = 0.4  # metres; nearer: no depth
    max_depth: float = 4.5  # metres; farther: no depth

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, bool) and (not np.isfinite(v) or v < 0):
                raise ValueError(f"SensorModel.{f.name} must be finite and >= 0, got {v}")
        for name in ("edge_dropout", "dark_dropout", "specular_dropout"):
            if getattr(self, name) > 1:
                raise ValueError(f"SensorModel.{name} is a probability, got {getattr(self, name)}")
        if self.min_depth >= self.max_depth:
            raise ValueError(f"min_depth {self.min_depth} must be below max_depth {self.max_depth}")
        if self.disparity_step_px > 0 and self.baseline_m <= 0:
            raise ValueError("disparity quantisation needs a baseline_m > 0")

    def sigma(self, z: np.ndarray) -> np.ndarray:
        """Axial noise standard deviation (m) at depth ``z`` (m)."""
        z = np.asarray(z, dtype=np.float64)
        return self.noise_a_m + self.noise_b_per_m * z * z

    def depth_step(self, z: np.ndarray, fx: float) -> np.ndarray:
        """The quantisation step (m) at depth ``z``: z^2 x step / (baseline x fx)."""
        z = np.asarray(z, dtype=np.float64)
        return z * z * self.disparity_step_px / (self.baseline_m * fx)

    def edge_band(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels within ``edge_band_px`` of a depth discontinuity."""
        d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float64)
        valid = d > 0
        edge = np.zeros(d.shape, dtype=bool)
        if self.edge_band_px <= 0:
            return edge
        for axis in (0, 1):
            a = d[:-1, :] if axis == 0 else d[:, :-1]
            b = d[1:, :] if axis == 0 else d[:, 1:]
            va = valid[:-1, :] if axis == 0 else valid[:, :-1]
            vb = valid[1:, :] if axis == 0 else valid[:, 1:]
            near = np.where(va & vb, np.minimum(a, b), 1.0)
            jump = (va & vb) & (np.abs(a - b) > self.edge_rel_threshold * near)
            if self.edge_at_holes:
                jump |= va ^ vb
            if axis == 0:
                edge[:-1, :] |= jump
                edge[1:, :] |= jump
            else:
                edge[:, :-1] |= jump
                edge[:, 1:] |= jump
        r = int(self.edge_band_px) - 1
        if r > 0:
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
            edge = cv2.dilate(edge.astype(np.uint8), kernel).astype(bool)
        return edge & valid

    def apply(self, depth: np.ndarray, rgb: np.ndarray | None, fx: float,
              rng: np.random.Generator) -> np.ndarray:
        """The measured depth (H, W) float32 metres, 0 = missing, never NaN, for true
        ``depth`` (m; 0 or non-finite = none), the frame's ``rgb`` (uint8 or float 0-1;
        None: no dark/specular holes) and focal length ``fx`` (px). Inputs unchanged;
        a pure function of the rng state."""
        d = np.asarray(depth, dtype=np.float64)
        if d.ndim != 2:
            raise ValueError(f"depth must be (H, W), got {d.shape}")
        if fx <= 0:
            raise ValueError(f"fx must be > 0, got {fx}")
        h, w = d.shape
        valid = np.isfinite(d) & (d > 0)
        d = np.where(valid, d, 0.0)
        # Fixed draw order, whatever the content: the same rng state gives the same frame.
        gauss = rng.standard_normal((h, w))
        u_edge, u_dark, u_spec = rng.random((3, h, w))

        z = np.where(valid, d + self.sigma(d) * gauss, 0.0)
        if self.disparity_step_px > 0:
            bf = self.baseline_m * fx
            disp = np.divide(bf, z, out=np.zeros_like(z), where=z > 0)
            disp = np.round(disp / self.disparity_step_px) * self.disparity_step_px
            z = np.divide(bf, disp, out=np.zeros_like(z), where=disp > 0)
        keep = valid & (z > 0)
        keep &= (d >= self.min_depth) & (d <= self.max_depth)
        keep &= (z >= self.min_depth) & (z <= self.max_depth)
        if self.edge_dropout > 0:
            keep &= ~(self.edge_band(d) & (u_edge < self.edge_dropout))
        if rgb is not None and (self.dark_dropout > 0 or self.specular_dropout > 0):
            c = np.asarray(rgb)
            if c.shape[:2] != (h, w) or c.ndim != 3 or c.shape[2] < 3:
                raise ValueError(f"rgb must be (H, W, 3) for a {h}x{w} depth, got {c.shape}")
            c = c[..., :3].astype(np.float64)
            if np.issubdtype(np.asarray(rgb).dtype, np.integer):
                c = c / 255.0
            if self.dark_dropout > 0 and self.dark_threshold > 0:
                lum = c @ np.array([0.299, 0.587, 0.114])
                p = self.dark_dropout * np.clip(1.0 - lum / self.dark_threshold, 0.0, 1.0)
                keep &= ~(u_dark < p)
            if self.specular_dropout > 0:
                sat = c.min(axis=2) >= self.specular_threshold
                keep &= ~(sat & (u_spec < self.specular_dropout))
        return np.where(keep, z, 0.0).astype(np.float32)

    def to_json(self) -> dict[str, Any]:
        """A plain dict for a scene recipe (``from_json`` reads it back)."""
        return {"model": _MODEL, **asdict(self)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "SensorModel":
        """The model ``to_json`` wrote; missing fields take their defaults."""
        data = dict(data)
        model = data.pop("model", _MODEL)
        if model != _MODEL:
            raise ValueError(f"not a {_MODEL} sensor model: {model!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown SensorModel fields: {unknown}")
        return cls(**data)


__all__ = ["SensorModel"]
