"""The rule reasoner's fronts and hinges: which upright panel is a front, whether a front
is a door (hinged on which edge) or a drawer, from its handle, its shape, the controls
beside it and the body it meets."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.geometry import in_plane_axes
from physgraph_core.types import PartAnswer, PartView, ReasoningView

from .rules_config import RulesReasonerConfig


@dataclass
class FrontContext:
    """What one view says about all its fronts: the handles, knobs and structure parts
    seen, the category's prior for an ambiguous front (``front_prior``), whether its doors
    need a cue (``door_needs_cue``) and the direction the short fronts share."""

    view: ReasoningView
    handles: list[PartView] = field(default_factory=list)
    knobs: list[PartView] = field(default_factory=list)
    structure: list[PartView] = field(default_factory=list)
    prior: str = "drawer"
    needs_cue: bool = False
    fronts_face: np.ndarray | None = None


def handle_shaped(cfg: RulesReasonerConfig, p: PartView) -> bool:
    """Thin, or small, and not long: a handle's patch (if it is not the biggest)."""
    c = cfg
    w, h = p.extent_2d
    return (min(w, h) < c.handle_thickness or max(w, h) < c.handle_max_size) \
        and max(w, h) < c.handle_max_length


def is_front(cfg: RulesReasonerConfig, p: PartView, view: ReasoningView, cat: dict[str, Any],
             handles: Sequence[PartView] = ()) -> bool:
    """A front does not span its face in both directions (an appliance's side panel
    does) and covers less than ``front_share`` of it, unless a handle stands on it:
    a fridge's lower door is most of its front, and sides carry no handles."""
    share, cover_w, cover_h = face_cover(p, view)
    if min(cover_w, cover_h) >= cfg.full_cover:
        return False
    if np.count_nonzero(p.mask) >= cfg.whole_view_share * max(
            int(np.count_nonzero(view.object_mask)), 1):
        return False  # the object seen from its side or back shows one face, no front
    return share < cat.get("front_share", cfg.max_front_share) \
        or handle_on(p, handles) is not None  # (a panel is never handle-shaped)


def front_answer(cfg: RulesReasonerConfig, ctx: FrontContext, part: PartView,
                 kind: str = "auto") -> PartAnswer:
    """Door or drawer, from where its handle is and its shape; a category whose fronts
    slide (``fronts: "slide"``) has sliding doors, moving along the front's
    horizontal edge. A short front cut off by the image border or an occluder is
    what the category's fronts usually are (``front_prior``: a fridge's are doors)."""
    view, handles, knobs, structure = ctx.view, ctx.handles, ctx.knobs, ctx.structure
    h_axis, v_axis = in_plane_axes(part.normal, view.up, view.frame.pose)
    w, h = part.extent_2d
    up = view.up / np.linalg.norm(view.up)
    short = h < cfg.drawer_height_share * object_height(view)  # drawers are short
    # a drawer slides along the way the object faces: a short patch turned across
    # it is the side wall of a drawer pulled out, or of the carcass
    sideways = ctx.fronts_face is not None \
        and abs(float(part.normal @ ctx.fronts_face)) < cfg.drawer_turn_cos
    if kind == "drawer":  # a chest of drawers: every front slides out; a tall panel
        #                   is its side
        drawer = short and not sideways
        return PartAnswer(part.index, "drawer" if drawer else "body",
                          "prismatic" if drawer else "fixed")
    if kind == "slide":
        return PartAnswer(part.index, "door", "prismatic", slide_edge=edge_along(part, h_axis))
    if not short and depth(part) > cfg.leaf_max_depth:
        # a door is a leaf; a tall mask reaching far behind its own plane is the body
        # seen into through an open front (its frame, inner walls and back)
        return PartAnswer(part.index, "body", "fixed")
    if kind == "drop":  # an oven door: hinged along its bottom edge, opening down
        down = -(up - (up @ part.normal) * part.normal)
        if np.linalg.norm(down) < 0.3:  # open flat: the hinge is the edge at the body
            down = -front_normal(view, up)
        return door_answer(part.index, hinge(part, down, part.normal))
    handle = handle_on(part, handles)
    offset: float | None = None
    if handle is not None:
        offset = float((handle.centroid - part.centroid) @ h_axis) / max(w, 1e-6)
    else:  # a handle of the front's own part (one mesh, one mask): what stands out
        offset = protrusion_offset(part, h_axis)
    if offset is not None and abs(offset) > cfg.side_offset:
        hinge_side = -np.sign(offset)  # hinge on the edge away from the handle
        return door_answer(part.index, hinge(part, hinge_side * h_axis, part.normal))
    # a front cut off by the image border or by something in front of it shows
    # less than its width: its shape says nothing
    cut = short and cut_off(part, view)
    if cut and ctx.prior == "door":
        pass  # a door's slice: hinged as below
    elif short and (w >= 1.2 * h or offset is not None or cut):
        if sideways and offset is None:
            return PartAnswer(part.index, "body", "fixed")
        return PartAnswer(part.index, "drawer", "prismatic")
    # a tall front with no telling handle: hinged away from the controls beside it
    # (a microwave's knobs); on a fridge, no handle means no door; else on the side
    # edge that meets the body, else (a guess) on the side nearer the object's edge
    beside = [float((k.centroid - part.centroid) @ h_axis) / max(w, 1e-6) for k in knobs]
    beside = [b for b in beside if abs(b) > 0.5]
    if beside:
        return door_answer(part.index, hinge(part, -float(np.sign(np.mean(beside))) * h_axis,
                                        part.normal))
    if ctx.needs_cue and not cut:  # an appliance's door shows its handle or controls
        return PartAnswer(part.index, "body", "fixed", confidence=cfg.guess_confidence)
    side = contact_side(part, structure, h_axis)
    if side is not None:  # open part-way: hinged on the edge that meets the body
        return door_answer(part.index, hinge(part, side * h_axis, part.normal))
    rel = (part.centroid - view.object_aabb.center) @ h_axis
    door = door_answer(part.index, hinge(part, (1.0 if rel > 0 else -1.0) * h_axis, part.normal))
    door.confidence = cfg.guess_confidence  # nothing seen says door, nor which side
    return door


def object_height(view: ReasoningView) -> float:
    """The object's extent along up (m)."""
    return float(np.abs(view.object_aabb.extent) @ np.abs(view.up / np.linalg.norm(view.up)))


def is_panel(p: PartView) -> bool:
    """An upright, roughly rectangular patch big enough to be a door or drawer front
    (the smallest fronts of the assets, microwave doors, are 0.29 m across; a slice of
    a front cut off by the image border is still as long as the front)."""
    w, h = p.extent_2d
    if min(w, h) < 0.08 or max(w, h) < 0.15 or max(w, h) / max(min(w, h), 1e-6) > 6:
        return False
    return len(p.vertices_2d) <= 8


def depth(p: PartView) -> float:
    """How far the part's points reach along its normal (5th to 95th percentile, m): a
    panel's thickness, or a drawer's box, or the inside of a body seen through its
    opening."""
    if p.points is None or len(p.points) < 10:
        return 0.0
    d = (np.asarray(p.points, np.float64) - p.centroid) @ p.normal
    lo, hi = np.percentile(d, [5.0, 95.0])
    return float(hi - lo)


def face_cover(p: PartView, view: ReasoningView) -> tuple[float, float, float]:
    """(area share, width cover, height cover) of the part on the object's face it looks
    out of, in the object's own axes when known (an AABB of a turned object is larger
    than the object), else in its AABB.

    A door or drawer front is a piece of a face; a patch as big as the whole face, or
    spanning it in both directions, is the object's side or back. A patch turned away
    from every face (a door open part-way) covers none in either direction.
    """
    if view.object_axes is not None and view.object_extent is not None:
        axes, ext = view.object_axes, np.maximum(view.object_extent, 1e-3)
    else:
        axes, ext = np.eye(3), np.maximum(np.abs(view.object_aabb.extent), 1e-3)
    cos = np.abs(axes.T @ p.normal)
    k = int(np.argmax(cos))
    others = [i for i in range(3) if i != k]
    aligned = cos[k] > np.cos(np.radians(20.0))  # a door open part-way faces no face
    h_axis, v_axis = in_plane_axes(p.normal, view.up / np.linalg.norm(view.up), view.frame.pose)
    face_w = sum(float(ext[i] * abs(axes[:, i] @ h_axis)) for i in others)
    face_h = sum(float(ext[i] * abs(axes[:, i] @ v_axis)) for i in others)
    w, h = p.extent_2d
    share = w * h / float(np.prod(ext[others]))
    if not aligned:
        return share, 0.0, 0.0
    return share, w / max(face_w, 1e-3), h / max(face_h, 1e-3)


def handle_on(part: PartView, handles: list[PartView]) -> PartView | None:
    """The handle standing in front of the part, its centre within the part's 2D box."""
    ys, xs = np.nonzero(part.mask)
    for hd in handles:
        if (hd.centroid - part.centroid) @ part.normal < 0.003:
            continue  # behind the front's plane: a glimpse through a gap, not a handle
        hy, hx = np.nonzero(hd.mask)
        cy, cx = hy.mean(), hx.mean()
        if xs.min() - 3 <= cx <= xs.max() + 3 and ys.min() - 3 <= cy <= ys.max() + 3:
            return hd
    return None


def door_answer(index: int, hinge: tuple[int, int] | None, label: str = "door") -> PartAnswer:
    """A hinged part; when its hinge edge is not in view it still turns (``unseen``)."""
    return PartAnswer(index, label, "revolute", hinge=hinge,
                      spin_axis="normal" if hinge is not None else "unseen")


def protrusion_offset(part: PartView, h_axis: np.ndarray, depth: tuple[float, float] = (0.015, 0.12),
                       min_points: int = 10, max_spread: float = 0.25) -> float | None:
    """Where a handle moulded into the front sits, as a signed fraction of the front's
    width along ``h_axis``: the part's points standing 1.5 to 12 cm out of its plane,
    when they are enough and form one narrow cluster; None otherwise."""
    if part.points is None or len(part.points) < 3 * min_points:
        return None
    rel = part.points - part.centroid
    out = rel @ part.normal
    out = out - np.median(out)  # the front's plane: most of its points lie on it
    knob = rel[(out > depth[0]) & (out < depth[1])] @ h_axis
    w = max(part.extent_2d[0], 1e-6)
    if len(knob) < min_points or float(np.ptp(knob)) > max_spread * w:
        return None
    return float(np.mean(knob)) / w


def cut_off(part: PartView, view: ReasoningView, ring_px: int = 3, near_m: float = 0.05,
             min_share: float = 0.1) -> bool:
    """Whether the part is seen only in part: at least ``min_share`` of the pixels just
    outside its mask are off the image or belong to a nearer surface that is not the
    object (an occluder)."""
    mask = part.mask.astype(np.uint8)
    H, W = mask.shape
    padded = cv2.copyMakeBorder(mask, ring_px, ring_px, ring_px, ring_px, cv2.BORDER_CONSTANT, value=0)
    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = (cv2.dilate(padded, kernel) > 0) & (padded == 0)
    inside = np.zeros_like(ring)
    inside[ring_px:ring_px + H, ring_px:ring_px + W] = True
    n_ring = int(ring.sum())
    if n_ring == 0:
        return False
    off_image = int((ring & ~inside).sum())
    ys, xs = np.nonzero(ring & inside)
    ys, xs = ys - ring_px, xs - ring_px
    depth = view.frame.depth
    part_depth = float(np.median(depth[part.mask & (depth > 0)])) if (part.mask & (depth > 0)).any() else 0.0
    d = depth[ys, xs]
    occluded = int(np.sum((d > 0) & (d < part_depth - near_m) & ~view.object_mask[ys, xs]))
    return (off_image + occluded) >= min_share * n_ring


def hinge(part: PartView, toward: np.ndarray, opening: np.ndarray) -> tuple[int, int] | None:
    """Start and end vertices of the part's edge farthest along ``toward``, ordered by the
    right-hand rule so that the part swings out along ``opening``:
    ``(axis x (centroid - origin)) . opening > 0``."""
    v3 = part.vertices_3d
    ok = np.nonzero(np.all(np.isfinite(v3), axis=1))[0]
    if len(ok) < 2:
        return None
    toward = toward / np.linalg.norm(toward)
    along = (v3[ok] - part.centroid) @ toward
    span = float(np.ptp(along))
    across = np.cross(opening, toward)
    across = across / max(float(np.linalg.norm(across)), 1e-9)
    extent = float(np.ptp((v3[ok] - part.centroid) @ across))
    for band in (0.2, 0.35, 0.5):  # widen until the edge spans most of the part
        edge = ok[along > along.max() - band * max(span, 1e-6)]
        if len(edge) < 2:
            continue
        pos = (v3[edge] - part.centroid) @ across
        if np.ptp(pos) >= 0.6 * extent:
            break
    if len(edge) >= 2:
        pos = (v3[edge] - part.centroid) @ across
        s, e = int(edge[np.argmin(pos)]), int(edge[np.argmax(pos)])
    else:  # one corner stands out (a door open part-way, half out of view): the polygon
        #    side at that corner that runs along the hinge direction
        corner = int(ok[np.argmax(along)])
        sides = [j for j in ((corner - 1) % len(v3), (corner + 1) % len(v3)) if j in ok]
        cos = [abs(float(_unit_or_zero(v3[j] - v3[corner]) @ across)) for j in sides]
        if not sides or max(cos) < np.cos(np.radians(30.0)):
            return None
        s, e = corner, sides[int(np.argmax(cos))]
    axis = v3[e] - v3[s]
    if np.cross(axis, part.centroid - v3[s]) @ opening < 0:
        s, e = e, s
    return s, e


def contact_side(part: PartView, structure: list[PartView], h_axis: np.ndarray,
                  touch_m: float = 0.03, free_m: float = 0.08) -> float | None:
    """+1 or -1 along ``h_axis``: the side edge of the part that meets the rest of the
    object (``structure``: its patches but handles and knobs), when only one does.
    Hinges lie where parts meet (the paper's hinge candidates); a door open part-way
    touches the body at its hinge only, a closed one along both sides (None). Patches
    parallel to the part are left out: the leaves of a closed double door, or fronts
    side by side, meet each other where no hinge is."""
    pts = part.points
    others = [p.points for p in structure if p.index != part.index and p.points is not None
              and len(p.points) and abs(float(p.normal @ part.normal)) < np.cos(np.radians(15))]
    if pts is None or len(pts) < 20 or not others:
        return None
    along = (pts - part.centroid) @ h_axis
    span = float(np.ptp(along))
    if span < 0.1:  # too narrow to tell its sides apart
        return None
    tree = cKDTree(np.concatenate(others)[::4])
    gaps = []
    for side in (1.0, -1.0):
        edge = pts[side * along >= float(np.max(side * along)) - 0.1 * span]
        gaps.append(float(np.percentile(tree.query(edge)[0], 10)))  # where it meets
    near, far = min(gaps), max(gaps)
    if near > touch_m or far < free_m:
        return None
    return 1.0 if gaps[0] < gaps[1] else -1.0


def _unit_or_zero(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.zeros_like(v)


def sliding_pairs(fronts: list[PartView], up: np.ndarray, gap: tuple[float, float] = (0.008, 0.06)
                   ) -> set[int]:
    """Fronts that are sliding doors: two parallel upright panels a finger's depth apart
    (one runs in front of the other) side by side (the rear one is partly hidden, so its
    extent is short: 15 cm of slack). Hinged double doors are flush (no depth offset);
    drawers stack vertically."""
    out: set[int] = set()
    for i, a in enumerate(fronts):
        for b in fronts[i + 1:]:
            if float(a.normal @ b.normal) < 0.97 or abs(float(a.normal @ up)) > 0.3:
                continue
            depth = abs(float((b.centroid - a.centroid) @ a.normal))
            side = np.cross(up, a.normal)
            side = side / max(float(np.linalg.norm(side)), 1e-9)
            half = 0.5 * (a.extent_2d[0] + b.extent_2d[0])
            apart = abs(float((b.centroid - a.centroid) @ side))
            level = abs(float((b.centroid - a.centroid) @ up)) < 0.25 * max(a.extent_2d[1], 1e-6)
            if gap[0] <= depth <= gap[1] and apart <= half + 0.15 and level:
                out |= {a.index, b.index}
    return out


def front_normal(view: ReasoningView, up: np.ndarray) -> np.ndarray:
    """The way the object faces: the normal of its largest upright patch (its fronts and
    drawers slide along it); the direction to the camera when no patch is upright."""
    upright = [p for p in view.parts if abs(float(p.normal @ up)) < 0.3]
    if upright:
        n = max(upright, key=lambda p: p.area_px).normal
    else:
        n = view.frame.pose[:3, 3] - view.object_aabb.center
    n = n - (n @ up) * up
    return n / max(float(np.linalg.norm(n)), 1e-9)


def shared_facing(fronts: list[PartView], cos: float = 0.9) -> np.ndarray | None:
    """The way most of the short fronts' area faces (either sense): a carcass's drawer
    fronts share it; a drawer pulled out adds side walls, smaller, turned across it."""
    if not fronts:
        return None
    area = np.array([p.extent_2d[0] * p.extent_2d[1] for p in fronts])
    normals = np.array([p.normal for p in fronts], np.float64)
    support = (np.abs(normals @ normals.T) > cos).astype(np.float64) @ area
    return normals[int(np.argmax(support))]


def in_front_of(p: PartView, top: PartView | None, facing: np.ndarray,
                 margin: float = 0.05) -> bool:
    """The patch's centre lies out in front of the object's top (along ``facing``): a
    drawer pulled out, whose sides rise almost to the top."""
    if top is None or top.points is None or not len(top.points):
        return False
    return float(p.centroid @ facing) > float(np.percentile(top.points @ facing, 98)) + margin


def edge_along(part: PartView, direction: np.ndarray) -> int | None:
    """Index of the polygon edge most parallel to ``direction`` (the slide candidates)."""
    e = part.edge_directions
    if len(e) == 0:
        return None
    cos = np.abs(np.nan_to_num(e) @ direction)
    return int(np.argmax(cos)) if cos.max() > 0.5 else None
