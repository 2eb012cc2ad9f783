"""``part_segmenter=learned``: part masks from PerceptionNet's part and motion heads.

Why: the geometric segmenter splits a mask wherever colour or depth changes, so wood grain
and plaster become dozens of ``handle`` fragments. The model instead says, per pixel, what
kind of part it sees (body, door, drawer, lid, handle, knob, button, other) and how it
moves (fixed, hinged on one edge, turning, sliding), so texture no longer cuts parts.

Inside the object mask, on the key frame, each pixel takes its likeliest part class and
(``split_motion``) motion class from the bilinearly upsampled probabilities; parts are the
connected regions of one (class, motion) pair. Two parts of one class and motion that
touch (a stack of drawers) are told apart by geometry (``split_geometry``): depth gaps and
creases, never colour. Regions under ``min_area`` join their nearest neighbour, and edge
pixels the nearest part, so the parts tile the object mask.

The ``PartSegmenter`` interface returns bare masks; :meth:`LearnedPartSegmenter.parts`
also gives each part's pooled part-class and motion-class distributions. The learned
reasoner does not need them passed on: it pools the same cached outputs over whatever part
masks it is shown (from this segmenter or any other).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import normals_from_depth
from physgraph_core.interfaces import PartSegmenter
from physgraph_core.toolkit.segmentation import edge_pixels
from physgraph_core.types import Frame

from .detector import LearnedConfig
from .runtime import FrameOutputs, best_class, get_runtime

__all__ = ["LearnedPart", "LearnedPartConfig", "LearnedPartSegmenter", "register"]


@dataclass
class LearnedPartConfig(LearnedConfig):
    name: str = "learned"
    split_motion: bool = True  # one class, two motions (double doors' hinges) -> two parts
    split_geometry: bool = True  # also cut at depth gaps and creases (stacked drawers)
    depth_edge: float = 0.012  # relative depth jump between parts
    normal_edge_deg: float = 35.0  # crease angle between parts
    min_area_fraction: float = 0.002  # of the object mask: smaller regions join a neighbour
    min_area_px: int = 20


@dataclass
class LearnedPart:
    """One part mask with the model's pooled class distributions over it."""

    mask: np.ndarray  # (H, W) bool
    part_class: str  # likeliest of PART_CLASSES (background left out)
    part_probability: float  # its probability, renormalised without background
    motion_class: str  # likeliest of MOTION_CLASSES ("ignore" left out)
    motion_probability: float
    part_probs: np.ndarray  # (P,) mean over the mask, PART_CLASSES order
    motion_probs: np.ndarray  # (M,) mean over the mask, MOTION_CLASSES order


class LearnedPartSegmenter(PartSegmenter):
    """Regions of one predicted (part class, motion class), cut at depth gaps and creases."""

    def __init__(self, cfg: LearnedPartConfig) -> None:
        if not 0.0 <= cfg.min_area_fraction <= 1.0 or cfg.min_area_px < 1:
            raise ConfigError("part_segmenter.min_area_fraction must be in [0, 1] and "
                              f"part_segmenter.min_area_px >= 1, got {cfg.min_area_fraction} "
                              f"and {cfg.min_area_px}")
        if cfg.depth_edge <= 0 or not 0.0 < cfg.normal_edge_deg < 180.0:
            raise ConfigError("part_segmenter.depth_edge must be > 0 and "
                              "part_segmenter.normal_edge_deg in (0, 180)")
        self.cfg = cfg
        self.runtime = get_runtime(cfg.model, threads=cfg.threads, key="part_segmenter.model")
        from .labels import MOTION_CLASSES, PART_CLASSES

        self.part_classes, self.motion_classes = PART_CLASSES, MOTION_CLASSES

    def segment(self, frame: Frame, object_mask: np.ndarray) -> list[np.ndarray]:
        return [p.mask for p in self.parts(frame, object_mask)]

    def parts(self, frame: Frame, object_mask: np.ndarray) -> list[LearnedPart]:
        """The part masks of ``object_mask`` with their class distributions."""
        c = self.cfg
        mask = np.asarray(object_mask, bool)
        ys, xs = np.nonzero(mask)
        if len(ys) == 0:
            return []
        x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
        out = self.runtime.outputs(frame)
        local = mask[y0:y1, x0:x1]
        part = np.argmax(out.upsample("part", (x0, y0, x1, y1))[1:], axis=0) + 1
        key = part.astype(np.int64) * len(self.motion_classes)
        if c.split_motion:
            key += np.argmax(out.upsample("motion", (x0, y0, x1, y1))[1:], axis=0) + 1
        cut = self._edges(frame, local, (x0, y0, x1, y1)) if c.split_geometry else \
            np.zeros_like(local)
        min_area = max(c.min_area_px, int(np.ceil(c.min_area_fraction * len(ys))))
        labels = _regions(key, local & ~cut, min_area)
        full: list[np.ndarray] = []
        for k in range(1, int(labels.max()) + 1):
            m = np.zeros(mask.shape, bool)
            m[y0:y1, x0:x1] = (labels == k) & local
            if m.any():
                full.append(m)
        return [self._describe(out, m) for m in full]

    def _edges(self, frame: Frame, local: np.ndarray, window: tuple[int, int, int, int]
               ) -> np.ndarray:
        """Depth gaps and creases inside the (cropped) object mask; colour is ignored."""
        x0, y0, x1, y1 = window
        depth = np.nan_to_num(frame.depth[y0:y1, x0:x1].astype(np.float64))
        valid = local & (depth > 0)
        normals = normals_from_depth(np.where(valid, depth, 0.0),
                                     frame.intrinsics.cropped(x0, y0, x1, y1))
        zeros = np.zeros(local.shape + (2,), np.float32)
        crease = float(np.cos(np.deg2rad(self.cfg.normal_edge_deg)))
        edges = edge_pixels(valid, depth, zeros, np.zeros(local.shape, bool),
                            self.cfg.depth_edge, np.inf, normals, crease)
        # the outline of the valid pixels is no cut between parts, only where depth is
        interior = ndimage.binary_erosion(valid, iterations=1, border_value=0)
        return edges & interior

    def _describe(self, out: FrameOutputs, mask: np.ndarray) -> LearnedPart:
        pp, mp = out.pool("part", mask), out.pool("motion", mask)
        kp, p = best_class(pp)
        km, q = best_class(mp)
        return LearnedPart(mask, self.part_classes[kp], p, self.motion_classes[km], q, pp, mp)


def _regions(key: np.ndarray, keep: np.ndarray, min_area: int) -> np.ndarray:
    """Connected regions of equal ``key`` among ``keep`` pixels, ids 1..K in raster order;
    regions under ``min_area`` and the pixels outside ``keep`` take the id of the nearest
    kept region (all zeros if none is kept: then the caller gets one part)."""
    labels = np.zeros(key.shape, np.int32)
    nxt = 0
    for v in np.unique(key[keep]):
        comp, n = ndimage.label(keep & (key == v))
        if n == 0:
            continue
        sizes = np.bincount(comp.ravel(), minlength=n + 1)
        good = np.nonzero(sizes >= min_area)[0]
        good = good[good > 0]
        remap = np.zeros(n + 1, np.int32)
        remap[good] = np.arange(nxt + 1, nxt + 1 + len(good), dtype=np.int32)
        nxt += len(good)
        labels = np.where(comp > 0, remap[comp], labels)
    if nxt == 0:
        return np.ones(key.shape, np.int32)
    if (labels == 0).any():
        _, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        labels = labels[iy, ix]
    # raster order of first appearance: the same input gives the same part order
    _, first = np.unique(labels.ravel(), return_index=True)
    order = np.argsort(first)
    ids = np.unique(labels.ravel())[order]
    remap = np.zeros(int(labels.max()) + 1, np.int32)
    remap[ids] = np.arange(1, len(ids) + 1, dtype=np.int32)
    return remap[labels]


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="part_segmenter",
        name="learned",
        factory=LearnedPartSegmenter,
        config=LearnedPartConfig,
        requires=("onnxruntime",),
        description="PerceptionNet part and motion classes per pixel, regions cut at depth "
                    "gaps and creases (not colour); each part's class distributions",
    )
