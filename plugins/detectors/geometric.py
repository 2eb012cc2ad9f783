"""Offline instance detection from depth and colour, with no weights.

1. Structure removal: RANSAC planes in the world frame; a plane that has almost no
   points behind it (floor, walls) bounds the scene and is removed.
2. Over-segmentation: connected components of the rest, cut at depth discontinuities
   and chromaticity edges (chromaticity ignores shading).
3. Grouping: adjacent segments of one colour whose depths meet (a door and the frame
   around it, across the gap) are one object; thin segments standing just in front of a
   neighbour (handles, knobs) belong to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from physgraph_core.geometry import pixel_rays, transform_points
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.toolkit.segmentation import adjacent_pairs, chromaticity, edge_pixels, segments
from physgraph_core.types import Detection, Frame


@dataclass
class GeometricDetectorConfig(PluginConfig):
    scale: float = 0.5  # work at this fraction of the image resolution
    depth_edge: float = 0.04  # relative depth jump that separates two surfaces
    color_edge: float = 0.05  # chromaticity jump that separates two surfaces
    dark_value: float = 0.1  # below this intensity, colour is not trusted
    max_planes: int = 6
    plane_min_fraction: float = 0.02  # of valid pixels, for a plane to be considered
    plane_tolerance: float = 0.02  # metres
    structure_behind_fraction: float = 0.02  # points behind a plane for it to still bound
    ransac_iterations: int = 150
    min_area_fraction: float = 0.0005  # of the image, for a detection to be kept
    merge_depth: float = 0.04  # metres: same-colour neighbours closer than this join
    attach_thickness: float = 0.04  # metres: thinner segments join the surface behind
    seed: int = 0


class GeometricDetector(Detector):
    def __init__(self, cfg: GeometricDetectorConfig) -> None:
        if not 0 < cfg.scale <= 1:
            raise ValueError("detector.scale must be in (0, 1]")
        self.cfg = cfg

    # -- main ----------------------------------------------------------------------------
    def detect(self, frame: Frame) -> list[Detection]:
        c = self.cfg
        K = frame.intrinsics.scaled(c.scale)
        depth = cv2.resize(frame.depth, (K.width, K.height), interpolation=cv2.INTER_NEAREST)
        rgb = cv2.resize(frame.rgb, (K.width, K.height), interpolation=cv2.INTER_AREA)
        valid = np.isfinite(depth) & (depth > 0)
        if valid.sum() < 50:
            return []
        cam = pixel_rays(K) * np.where(valid, depth, 0)[..., None]
        world = transform_points(frame.pose, cam)
        fg = valid & ~self._structure(world, valid, frame.pose[:3, 3])
        chroma, bright = chromaticity(rgb, c.dark_value)
        labels = self._segments(depth, chroma, bright, fg)
        labels = self._group(labels, depth, chroma, world)
        labels = self._drop_structure(labels, world, valid, frame.pose[:3, 3])
        return self._detections(labels, frame, depth)

    # -- 1. structure ----------------------------------------------------------------------
    def _structure(self, world: np.ndarray, valid: np.ndarray, cam_center: np.ndarray) -> np.ndarray:
        c = self.cfg
        rng = np.random.default_rng(c.seed)
        pts = world[valid]
        n_valid = len(pts)
        searched = np.zeros(n_valid, bool)
        structure = np.zeros(n_valid, bool)
        for _ in range(c.max_planes):
            cand = np.flatnonzero(~searched)
            if len(cand) < c.plane_min_fraction * n_valid:
                break
            plane = _ransac_plane(pts, c.plane_tolerance, c.ransac_iterations, rng, cand)
            if plane is None:
                break
            normal, d = plane
            if normal @ cam_center + d < 0:
                normal, d = -normal, -d
            dist = pts @ normal + d
            inl = (np.abs(dist) < c.plane_tolerance) & ~searched
            if inl.sum() < c.plane_min_fraction * n_valid:
                break
            searched |= inl
            if np.mean(dist < -3 * c.plane_tolerance) < c.structure_behind_fraction:
                structure |= np.abs(dist) < c.plane_tolerance
        out = np.zeros(valid.shape, bool)
        out[valid] = structure
        return out

    def _drop_structure(self, labels: np.ndarray, world: np.ndarray, valid: np.ndarray,
                        cam_center: np.ndarray) -> np.ndarray:
        """Remove planar segments that bound the scene (wall pieces too small for RANSAC)."""
        c = self.cfg
        pts_all = world[valid][:: max(1, int(valid.sum()) // 5000)]
        for k in np.unique(labels[labels > 0]):
            pts = world[labels == k]
            if len(pts) < 20:
                continue
            centroid = pts.mean(axis=0)
            _, _, vt = np.linalg.svd(pts[:: max(1, len(pts) // 1000)] - centroid, full_matrices=False)
            normal = vt[-1]
            if np.sqrt(np.mean(((pts - centroid) @ normal) ** 2)) > c.plane_tolerance / 2:
                continue
            if normal @ (cam_center - centroid) < 0:
                normal = -normal
            behind = (pts_all - centroid) @ normal < -3 * c.plane_tolerance
            if behind.mean() < c.structure_behind_fraction:
                labels = np.where(labels == k, 0, labels)
        return labels

    # -- 2. segments -----------------------------------------------------------------------
    def _segments(self, depth: np.ndarray, chroma: np.ndarray, bright: np.ndarray,
                  fg: np.ndarray) -> np.ndarray:
        c = self.cfg
        boundary = edge_pixels(fg, depth, chroma, bright, c.depth_edge, c.color_edge)
        return segments(fg, boundary, depth, chroma, c.depth_edge, c.color_edge)

    # -- 3. grouping -----------------------------------------------------------------------
    def _group(self, labels: np.ndarray, depth: np.ndarray, chroma: np.ndarray,
               world: np.ndarray) -> np.ndarray:
        c = self.cfg
        n = int(labels.max())
        if n == 0:
            return labels
        idx = np.arange(1, n + 1)
        mean_chroma = np.stack(
            [ndimage.mean(chroma[..., k], labels, idx) for k in range(chroma.shape[-1])], axis=1
        )
        thickness = _second_extent(world, labels, n)
        parent = list(range(n + 1))

        def find(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for a, b, ddiff, a_in_front in adjacent_pairs(labels, depth):
            same_colour = np.linalg.norm(mean_chroma[a - 1] - mean_chroma[b - 1]) < 1.5 * c.color_edge
            joined = same_colour and ddiff < c.merge_depth
            attached = ddiff < 3 * c.merge_depth and (
                (thickness[a] < c.attach_thickness and a_in_front)
                or (thickness[b] < c.attach_thickness and not a_in_front)
            )
            if joined or attached:
                parent[find(a)] = find(b)
        roots = np.array([find(i) for i in range(n + 1)])
        return roots[labels] * (labels > 0)

    def _detections(self, labels: np.ndarray, frame: Frame, depth_small: np.ndarray) -> list[Detection]:
        c = self.cfg
        H, W = frame.depth.shape
        h, w = labels.shape
        ys = np.minimum((np.arange(H) * h / H).astype(int), h - 1)
        xs = np.minimum((np.arange(W) * w / W).astype(int), w - 1)
        full = labels[ys][:, xs]
        # a full-resolution pixel keeps its cell's label only if it lies on the same surface
        cell_depth = depth_small[ys][:, xs]
        same = np.abs(frame.depth - cell_depth) < c.depth_edge * np.maximum(cell_depth, 1e-6)
        full[~((frame.depth > 0) & same)] = 0
        ids, counts = np.unique(full[full > 0], return_counts=True)
        out: list[Detection] = []
        for k, count in zip(ids, counts):
            if count < c.min_area_fraction * H * W:
                continue
            mask = full == k
            box = Detection.box_of(mask)
            touches = box[0] == 0 or box[1] == 0 or box[2] == W or box[3] == H
            out.append(Detection(mask, "object", 0.6 if touches else 0.9, box))
        return out


RANSAC_SAMPLE = 2000  # points each plane hypothesis is scored on


def _ransac_plane(pts: np.ndarray, tol: float, iters: int, rng: np.random.Generator,
                  candidates: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The plane with most inliers among random 3-point hypotheses over
    ``pts[candidates]``, refit by SVD."""
    if len(candidates) < 3:
        return None
    # A subsample drawn with replacement: without it the draw permutes all the points.
    sub = pts[candidates[rng.integers(0, len(candidates), size=min(len(candidates),
                                                                   RANSAC_SAMPLE))]]
    tri = sub[rng.integers(0, len(sub), size=(iters, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    normals = normals[ok] / norm[ok, None]
    ds = -np.einsum("ij,ij->i", normals, tri[ok, 0])
    dist = sub.astype(np.float32) @ normals.T.astype(np.float32) + ds.astype(np.float32)
    counts = (np.abs(dist) < tol).sum(axis=0)
    best = int(np.argmax(counts))
    inl = sub[np.abs(sub @ normals[best] + ds[best]) < tol]
    centroid = inl.mean(axis=0)
    _, _, vt = np.linalg.svd(inl - centroid, full_matrices=False)
    normal = vt[-1]
    return normal, float(-normal @ centroid)


def _second_extent(world: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """Second-largest principal extent (m) of each segment: small for rods and handles."""
    out = np.full(n + 1, np.inf)
    flat = labels.reshape(-1)
    pts = world.reshape(-1, 3)
    order = np.argsort(flat, kind="stable")
    bounds = np.searchsorted(flat[order], np.arange(n + 2))
    for k in range(1, n + 1):
        sel = order[bounds[k]:bounds[k + 1]]
        if len(sel) < 5:
            out[k] = 0.0
            continue
        p = pts[sel] - pts[sel].mean(axis=0)
        _, _, vt = np.linalg.svd(p[:: max(1, len(p) // 500)], full_matrices=False)
        proj = p @ vt.T
        ext = np.sort(np.percentile(proj, 98, axis=0) - np.percentile(proj, 2, axis=0))[::-1]
        out[k] = ext[1]
    return out


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="detector",
        name="geometric",
        factory=GeometricDetector,
        config=GeometricDetectorConfig,
        description="Instances from depth and colour: structure planes removed, edges, grouping",
    )
