"""The visual prompt of one key frame: part polygons, numbered hinge candidates, 3D lift.

Hinge candidates are the vertices of each part mask's simplified polygon; each is lifted
to the world with the depth around it, so whatever vertex pair a reasoner picks becomes
a 3D axis without the reasoner doing geometry.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import backproject, dominant_plane, in_plane_axes, transform_points
from ..types import AABB, Frame, PartView, ReasoningView


def polygon_vertices(mask: np.ndarray, epsilon_frac: float = 0.02) -> np.ndarray:
    """Vertices (V, 2) of the simplified outer contour of the mask's largest blob."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return np.zeros((0, 2), np.float64)
    contour = max(contours, key=cv2.contourArea)
    eps = epsilon_frac * cv2.arcLength(contour, True)
    poly = cv2.approxPolyDP(contour, eps, True).reshape(-1, 2)
    return poly.astype(np.float64)


def lift_pixels(frame: Frame, mask: np.ndarray, pixels: np.ndarray, window: int = 4) -> np.ndarray:
    """World points of pixels, from the median valid depth of the mask around each."""
    H, W = frame.depth.shape
    out = np.full((len(pixels), 3), np.nan)
    K = frame.intrinsics
    for i, (u, v) in enumerate(pixels):
        ui, vi = int(round(u)), int(round(v))
        y0, y1 = max(vi - window, 0), min(vi + window + 1, H)
        x0, x1 = max(ui - window, 0), min(ui + window + 1, W)
        d = frame.depth[y0:y1, x0:x1][mask[y0:y1, x0:x1]]
        d = d[d > 0]
        if len(d) == 0:
            continue
        z = float(np.median(d))
        cam = np.array([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z])
        out[i] = transform_points(frame.pose, cam[None])[0]
    return out


def part_view(frame: Frame, mask: np.ndarray, index: int, up: np.ndarray,
              stride: int = 2) -> PartView | None:
    """Describe one part mask; None when it lifts to too few points (small parts such as
    knobs are lifted at every pixel)."""
    if mask.sum() < 400:
        stride = 1
    pts = backproject(frame.depth, frame.intrinsics, frame.pose, mask, stride)
    if len(pts) < 10:
        return None
    cam_center = frame.pose[:3, 3]
    centroid = pts.mean(axis=0)
    # the part's main face: a mask showing a drawer's front and side tilts a
    # least-squares plane between them; depth noise grows with distance squared
    dist = float(np.linalg.norm(centroid - cam_center))
    normal, _, on_plane = dominant_plane(pts[:: max(1, len(pts) // 2000)],
                                         threshold=max(0.01, 0.003 * dist ** 2))
    if normal @ (cam_center - centroid) < 0:
        normal = -normal
    h, v = in_plane_axes(normal, up, frame.pose)
    rel = pts - centroid
    width = float(np.percentile(rel @ h, 98) - np.percentile(rel @ h, 2))
    height = float(np.percentile(rel @ v, 98) - np.percentile(rel @ v, 2))
    verts2d = polygon_vertices(mask)
    verts3d = lift_pixels(frame, mask, verts2d)
    edges = np.roll(verts3d, -1, axis=0) - verts3d
    norms = np.linalg.norm(edges, axis=1, keepdims=True)
    edges = np.where(norms > 1e-9, edges / np.maximum(norms, 1e-9), np.nan)
    colour = frame.rgb[mask].mean(axis=0) / 255.0
    return PartView(index, mask, verts2d, verts3d, edges, centroid, normal, (width, height),
                    colour, int(mask.sum()), pts, float(np.mean(on_plane)))


def annotate(frame: Frame, parts: list[PartView]) -> np.ndarray:
    """The key frame with each part outlined and its hinge candidates numbered."""
    img = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
    palette = [(0, 0, 255), (0, 200, 0), (255, 0, 0), (0, 200, 200), (200, 0, 200), (200, 200, 0)]
    for p in parts:
        col = palette[p.index % len(palette)]
        poly = p.vertices_2d.astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [poly], True, col, 1)
        for j, (u, v) in enumerate(p.vertices_2d.astype(int)):
            cv2.circle(img, (int(u), int(v)), 3, col, -1)
            cv2.putText(img, f"{p.index}.{j}", (int(u) + 3, int(v) - 3),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.35, col, 1, cv2.LINE_AA)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def reasoning_view(object_id: str, label: str, frame: Frame, object_mask: np.ndarray,
                   part_masks: list[np.ndarray], aabb: AABB, up: np.ndarray) -> ReasoningView:
    """Assemble the prompt for one key frame of one object."""
    parts: list[PartView] = []
    for m in part_masks:
        pv = part_view(frame, m, len(parts), up)
        if pv is not None:
            parts.append(pv)
    view = ReasoningView(object_id, label, frame, object_mask, parts, aabb, up)
    view.annotated_image = annotate(frame, parts)
    return view
