"""The rule reasoner's tops, lids and open drawers seen from above: level patches, the
height they sit at, the lid on top and the edge it hinges on."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.types import PartView, ReasoningView

from .rules_fronts import hinge


def level_height(p: PartView, up: np.ndarray, bin_m: float = 0.01) -> float:
    """Height of a level patch's main plane: the commonest height of its points (a body
    mask whose main plane is the worktop also holds the front panel below it, which
    pulls its centroid down)."""
    if p.points is None or len(p.points) < 10:
        return float(p.centroid @ up)
    h = np.asarray(p.points, np.float64) @ up
    k = np.floor((h - h.min()) / bin_m).astype(np.int64)
    return float(h.min() + (np.bincount(k).argmax() + 0.5) * bin_m)


def below_top(p: PartView, up: np.ndarray, top: float, margin: float = 0.03) -> bool:
    """The patch lies entirely below the object's top surface (inside it: a drawer's
    floor or a shelf, not the top itself)."""
    pts = p.points if p.points is not None and len(p.points) else p.centroid[None]
    return float(np.percentile(pts @ up, 98)) < top - margin


def lid_candidate(view: ReasoningView, up: np.ndarray, top_from: float) -> int | None:
    """The lid: the highest large patch reaching the object's top band, level when
    closed, tilted when open (so not found by orientation alone)."""
    ext = np.abs(view.object_aabb.extent)
    k = int(np.argmax(np.abs(up)))
    footprint = float(np.prod([ext[i] for i in range(3) if i != k]))
    best, best_h = None, -np.inf
    for p in view.parts:
        pts = p.points if p.points is not None and len(p.points) else p.centroid[None]
        top = float(np.percentile(pts @ up, 98))
        big = p.extent_2d[0] * p.extent_2d[1] > 0.3 * footprint
        if big and top > top_from and float(p.centroid @ up) > best_h:
            best, best_h = p.index, float(p.centroid @ up)
    return best


def handle_near(part: PartView, handles: list[PartView], reach: float = 0.03) -> PartView | None:
    """The handle or latch closest to the part, on it or at its edge (within ``reach``
    of its points), or None."""
    if part.points is None or len(part.points) == 0 or not handles:
        return None
    tree = cKDTree(part.points)
    best, best_d = None, reach
    for hd in handles:
        d = float(tree.query(hd.centroid)[0])
        if d <= best_d:
            best, best_d = hd, d
    return best


def lid_hinge(view: ReasoningView, part: PartView, handles: list[PartView] = ()
               ) -> tuple[int, int] | None:
    """A lid is hinged along its back edge. An open lid slopes up from it: the hinge is
    its lowest edge. A closed one with a handle or latch on it is hinged on the edge
    away from that; with none, the edge farthest from the camera (a box is opened from
    the side facing you). It opens upwards."""
    up = view.up / np.linalg.norm(view.up)
    downhill = -(up - (up @ part.normal) * part.normal)
    if np.linalg.norm(downhill) > 0.3:  # tilted by more than ~17 degrees: open
        return hinge(part, downhill, part.normal if part.normal @ up > 0 else -part.normal)
    handle = handle_near(part, list(handles))
    if handle is not None:
        away = part.centroid - handle.centroid
    else:
        away = part.centroid - view.frame.pose[:3, 3]
    away = away - (away @ up) * up
    if np.linalg.norm(away) < 1e-6:
        away = view.frame.pose[:3, 1] - (view.frame.pose[:3, 1] @ up) * up  # looking down
    return hinge(part, away, up)
