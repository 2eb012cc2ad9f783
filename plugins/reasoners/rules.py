"""Offline rule reasoner: a knowledge base of category priors plus geometric tests.

Objects: the detector's label when the knowledge base knows it, else the category whose
typical dimensions (and mask fill: a table's legs leave holes) fit best. Parts, on
articulated categories: level patches are tops, thin patches are handles, upright
rectangular panels are fronts; a front whose handle sits near one side edge is a door
hinged on the other edge, a wide front with a centred handle is a drawer. Materials are
the category's candidates with cited constants.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Any

import cv2
import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.geometry import in_plane_axes
from physgraph_core.interfaces import PluginConfig, Reasoner
from physgraph_core.types import Material, PartAnswer, PartView, ReasoningView, RelationQuery, ViewAnswer


@dataclass
class RulesReasonerConfig(PluginConfig):
    level_cos: float = 0.8  # |normal . up| above this: a level patch (top, shelf)
    handle_thickness: float = 0.05  # m: patches thinner than this are handles
    handle_max_length: float = 0.4  # m
    handle_max_size: float = 0.1  # m: smaller patches are handles whatever their shape
    side_offset: float = 0.2  # handle offset (fraction of width) that marks a door
    contact: float = 0.05  # m: gap under which two boxes touch
    drawer_height_share: float = 0.4  # a drawer front is lower than this share of its object
    max_front_share: float = 0.75  # a front covers less than this of its object face
    full_cover: float = 0.85  # a patch spanning this share of its face both ways is a side
    knob_max_size: float = 0.09  # m: on a category with knobs, smaller round patches are knobs
    knob_max_elongation: float = 2.0  # longest / shortest side of a knob patch
    cap_max_size: float = 0.07  # m: a patch this small at a capped object's top is its cap
    top_band: float = 0.15  # share of the object's height counted as its top
    drawer_max_plane_share: float = 0.85  # an open drawer's floor comes with its walls
    worktop_band: float = 0.25  # the largest level patch in this top share is the top
    guess_confidence: float = 0.5  # vote of a door hinged on its nearer edge for want of a cue
    leaf_max_depth: float = 0.2  # m: a door leaf's points (panel, bins, handle) lie this deep
    whole_view_share: float = 0.9  # a patch this much of the object's mask is all it shows
    drawer_turn_cos: float = 0.5  # a short patch turned further from the fronts is a wall


def load_knowledge_base() -> dict[str, Any]:
    text = resources.files(__package__).joinpath("knowledge_base.json").read_text("utf-8")
    return json.loads(text)


UNINFORMATIVE_LABELS = frozenset({"", "object", "thing", "unknown"})


class RulesReasoner(Reasoner):
    def __init__(self, cfg: RulesReasonerConfig) -> None:
        self.cfg = cfg
        self.kb = load_knowledge_base()
        self.materials = {
            name: Material(name, m["youngs_modulus_pa"], m["poisson_ratio"], m["density_kg_m3"],
                           m["source"])
            for name, m in self.kb["materials"].items()
        }

    # -- objects ---------------------------------------------------------------------------
    def categorize(self, view: ReasoningView) -> tuple[str, str]:
        """(object label, knowledge-base category for the priors).

        A detector's own label (an oracle's or an open-vocabulary detector's) is kept as
        the object's name; its priors come from the category it is, an alias of
        (``aliases`` in the knowledge base: "drawer_cabinet" -> cabinet), or else the
        category nearest in size and shape. Uninformative labels ("object") are replaced
        by that category."""
        label = view.detector_label.strip().lower()
        if label in self.kb["categories"]:
            return label, label
        prior = self.kb.get("aliases", {}).get(label) or self._nearest_category(view)
        return (prior if label in UNINFORMATIVE_LABELS else label), prior

    def shell_prior(self, label: str, view: ReasoningView) -> tuple[float | None, bool]:
        """Wall thickness (None: solid) and closedness of ``label``'s category (its alias;
        else the category nearest in size), for the shell mass of any reasoner's answer."""
        key = label.strip().lower()
        key = key if key in self.kb["categories"] else \
            self.kb.get("aliases", {}).get(key) or self._nearest_category(view)
        cat = self.kb["categories"].get(key, {})
        wall = cat.get("wall_m")
        return (float(wall) if wall is not None else None), bool(cat.get("closed", False))

    def _nearest_category(self, view: ReasoningView) -> str:
        """The category whose typical dimensions and mask fill are closest."""
        ext = view.object_aabb.extent
        up = np.abs(view.up) / np.linalg.norm(view.up)
        height = float(ext @ up)
        horiz = sorted(_horizontal(ext, up), reverse=True)
        ys, xs = np.nonzero(view.object_mask)
        box_area = max((xs.max() - xs.min() + 1) * (ys.max() - ys.min() + 1), 1)
        fill = float(view.object_mask.sum() / box_area)
        dims = np.log(np.maximum([horiz[0], horiz[1], height], 0.01))
        best, best_cost = "object", np.inf
        for name, cat in self.kb["categories"].items():
            if cat.get("named_only"):
                continue
            proto = np.log(np.asarray(cat["dims"]))
            cost = float(np.abs(dims - proto).sum()) + 2.0 * abs(fill - cat["fill"])
            if cost < best_cost:
                best, best_cost = name, cost
        return best

    # -- parts -----------------------------------------------------------------------------
    def reason(self, view: ReasoningView) -> ViewAnswer:
        name, category = self.categorize(view)
        cat = self.kb["categories"].get(category, {})
        labels = self._part_labels(view, cat)
        answers = []
        handles = [p for p in view.parts if labels[p.index] == "handle"]
        knobs = [p for p in view.parts if labels[p.index] == "knob"]
        structure = [p for p in view.parts if labels[p.index] not in ("handle", "knob")]
        limits = cat.get("limits", {})
        up = view.up / np.linalg.norm(view.up)
        facing = _front_normal(view, up)
        tall = self.cfg.drawer_height_share * _object_height(view)
        sliding = _sliding_pairs([p for p in view.parts if labels[p.index] == "front"
                                  and p.extent_2d[1] >= tall],
                                 up)  # drawers are short; sliding doors are not
        fronts_face = _shared_facing([p for p in view.parts if labels[p.index] == "front"
                                      and p.extent_2d[1] < tall])
        for part in view.parts:
            label = labels[part.index]
            answer = PartAnswer(part.index, label, "fixed")
            if label == "front":
                kind = cat.get("fronts", "auto")
                if part.index in sliding and kind == "auto" and cat.get("sliding", True):
                    kind = "slide"
                answer = self._front(view, part, handles, kind, knobs,
                                     cat.get("front_prior", "drawer"), structure,
                                     bool(cat.get("door_needs_cue")), fronts_face)
            elif label == "knob":
                answer = PartAnswer(part.index, "knob", "revolute")
            elif label == "cap":
                answer = PartAnswer(part.index, "cap", "revolute", spin_axis="up")
            elif label == "lid":
                answer = _door(part.index, _lid_hinge(view, part, handles), "lid")
            elif label == "open_drawer":  # seen from above: slides along the front's normal
                answer = PartAnswer(part.index, "drawer", "prismatic",
                                    slide_edge=_edge_along(part, facing))
            if answer.motion == "revolute" and answer.label in limits:  # angles (rad)
                answer.limits = (float(limits[answer.label][0]), float(limits[answer.label][1]))
            answer.materials = self._materials(cat, answer.label)
            answers.append(answer)
        wall, closed = self.shell_prior(category, view)
        return ViewAnswer(name, answers, {"reasoner": "rules", "prior_category": category},
                          wall_thickness_m=wall, closed_shell=closed)

    def _part_labels(self, view: ReasoningView, cat: dict[str, Any]) -> dict[int, str]:
        """Each part's label from its size, shape, orientation and place on the object;
        the category says which movable parts to look for (``knobs``, ``top``)."""
        c = self.cfg
        articulated = bool(cat.get("articulated"))
        up = view.up / np.linalg.norm(view.up)
        facing = _front_normal(view, up)  # drawers slide along it
        labels: dict[int, str] = {}
        biggest = max(view.parts, key=lambda p: p.area_px).index if view.parts else -1
        top_part = cat.get("top")  # "lid" or "cap": the movable part on top
        lo, hi = float(view.object_aabb.min @ up), float(view.object_aabb.max @ up)
        lo, hi = min(lo, hi), max(lo, hi)  # up may point along a negative axis
        lid_index = _lid_candidate(view, up, hi - c.top_band * max(hi - lo, 1e-6)) \
            if top_part == "lid" else None
        # the largest level patch high on the object is its top, not an open drawer's
        # floor, even below a higher backsplash or sink
        high = [p for p in view.parts if abs(p.normal @ up) > c.level_cos
                and _level_height(p, up) > hi - c.worktop_band * max(hi - lo, 1e-6)]
        top_patch = max(high, key=lambda p: p.area_px) if high else None
        worktop = top_patch.index if top_patch is not None else None
        handle_shaped = [p for p in view.parts if self._handle_shaped(p)]
        for p in view.parts:
            w, h = p.extent_2d
            level = abs(p.normal @ up) > c.level_cos
            height = float(p.centroid @ up)
            at_top = height > hi - c.top_band * max(hi - lo, 1e-6)
            if top_part == "cap" and at_top and max(w, h) < c.cap_max_size \
                    and p.index != biggest:
                labels[p.index] = "cap"
            elif top_part == "lid" and p.index == lid_index:
                labels[p.index] = "lid"
            elif cat.get("leaf") and p.index == biggest and not level:
                labels[p.index] = "front"  # a door leaf is the object itself
            elif cat.get("knobs") and p.index != biggest and max(w, h) < c.knob_max_size \
                    and max(w, h) < c.knob_max_elongation * max(min(w, h), 1e-6) and not level:
                labels[p.index] = "knob"
            elif self._handle_shaped(p) and p.index != biggest:
                labels[p.index] = "handle"
            elif level and cat.get("drawers") and p.index != worktop \
                    and (_below_top(p, up, hi) or _in_front_of(p, top_patch, facing)) \
                    and p.plane_share < c.drawer_max_plane_share \
                    and _edge_along(p, facing) is not None:
                labels[p.index] = "open_drawer"  # an open drawer: below the top or out
                #                                  in front of it
            elif level:
                labels[p.index] = "top"
            elif articulated and cat.get("fronts") != "none" and _is_panel(p) \
                    and self._is_front(p, view, cat, handle_shaped):
                labels[p.index] = "front"
            else:
                labels[p.index] = "body"
        if not articulated:
            # a plain object: its biggest patch is the body, upright rods are legs
            for p in view.parts:
                if labels[p.index] == "body" and p.index != biggest and p.extent_2d[1] > 2.5 * p.extent_2d[0]:
                    labels[p.index] = "leg"
        return labels

    def _handle_shaped(self, p: PartView) -> bool:
        """Thin, or small, and not long: a handle's patch (if it is not the biggest)."""
        c = self.cfg
        w, h = p.extent_2d
        return (min(w, h) < c.handle_thickness or max(w, h) < c.handle_max_size) \
            and max(w, h) < c.handle_max_length

    def _is_front(self, p: PartView, view: ReasoningView, cat: dict[str, Any],
                  handles: list[PartView] = ()) -> bool:
        """A front does not span its face in both directions (an appliance's side panel
        does) and covers less than ``front_share`` of it, unless a handle stands on it:
        a fridge's lower door is most of its front, and sides carry no handles."""
        share, cover_w, cover_h = _face_cover(p, view)
        if min(cover_w, cover_h) >= self.cfg.full_cover:
            return False
        if np.count_nonzero(p.mask) >= self.cfg.whole_view_share * max(
                int(np.count_nonzero(view.object_mask)), 1):
            return False  # the object seen from its side or back shows one face, no front
        return share < cat.get("front_share", self.cfg.max_front_share) \
            or _handle_on(p, handles) is not None  # (a panel is never handle-shaped)

    def _front(self, view: ReasoningView, part: PartView, handles: list[PartView],
               kind: str = "auto", knobs: list[PartView] = (), prior: str = "drawer",
               structure: list[PartView] = (), needs_cue: bool = False,
               fronts_face: np.ndarray | None = None) -> PartAnswer:
        """Door or drawer, from where its handle is and its shape; a category whose fronts
        slide (``fronts: "slide"``) has sliding doors, moving along the front's
        horizontal edge. A short front cut off by the image border or an occluder is
        what the category's fronts usually are (``front_prior``: a fridge's are doors)."""
        h_axis, v_axis = in_plane_axes(part.normal, view.up, view.frame.pose)
        w, h = part.extent_2d
        up = view.up / np.linalg.norm(view.up)
        short = h < self.cfg.drawer_height_share * _object_height(view)  # drawers are short
        # a drawer slides along the way the object faces: a short patch turned across
        # it is the side wall of a drawer pulled out, or of the carcass
        sideways = fronts_face is not None \
            and abs(float(part.normal @ fronts_face)) < self.cfg.drawer_turn_cos
        if kind == "drawer":  # a chest of drawers: every front slides out; a tall panel
            #                   is its side
            drawer = short and not sideways
            return PartAnswer(part.index, "drawer" if drawer else "body",
                              "prismatic" if drawer else "fixed")
        if kind == "slide":
            return PartAnswer(part.index, "door", "prismatic", slide_edge=_edge_along(part, h_axis))
        if not short and _depth(part) > self.cfg.leaf_max_depth:
            # a door is a leaf; a tall mask reaching far behind its own plane is the body
            # seen into through an open front (its frame, inner walls and back)
            return PartAnswer(part.index, "body", "fixed")
        if kind == "drop":  # an oven door: hinged along its bottom edge, opening down
            down = -(up - (up @ part.normal) * part.normal)
            if np.linalg.norm(down) < 0.3:  # open flat: the hinge is the edge at the body
                down = -_front_normal(view, up)
            return _door(part.index, _hinge(part, down, part.normal))
        handle = _handle_on(part, handles)
        offset: float | None = None
        if handle is not None:
            offset = float((handle.centroid - part.centroid) @ h_axis) / max(w, 1e-6)
        else:  # a handle of the front's own part (one mesh, one mask): what stands out
            offset = _protrusion_offset(part, h_axis)
        if offset is not None and abs(offset) > self.cfg.side_offset:
            hinge_side = -np.sign(offset)  # hinge on the edge away from the handle
            return _door(part.index, _hinge(part, hinge_side * h_axis, part.normal))
        # a front cut off by the image border or by something in front of it shows
        # less than its width: its shape says nothing
        cut = short and _cut_off(part, view)
        if cut and prior == "door":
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
            return _door(part.index, _hinge(part, -float(np.sign(np.mean(beside))) * h_axis,
                                            part.normal))
        if needs_cue and not cut:  # an appliance's door shows its handle or controls
            return PartAnswer(part.index, "body", "fixed", confidence=self.cfg.guess_confidence)
        side = _contact_side(part, structure, h_axis)
        if side is not None:  # open part-way: hinged on the edge that meets the body
            return _door(part.index, _hinge(part, side * h_axis, part.normal))
        rel = (part.centroid - view.object_aabb.center) @ h_axis
        door = _door(part.index, _hinge(part, (1.0 if rel > 0 else -1.0) * h_axis, part.normal))
        door.confidence = self.cfg.guess_confidence  # nothing seen says door, nor which side
        return door

    def _materials(self, cat: dict[str, Any], label: str) -> list[tuple[Material, float]]:
        table = cat.get("materials", {})
        probs = table.get(label) or table.get("body") or self.kb["default_materials"]
        return [(self.materials[m], float(p)) for m, p in sorted(probs.items(), key=lambda kv: -kv[1])]

    # -- relations -------------------------------------------------------------------------
    def relate(self, query: RelationQuery) -> tuple[str, float]:
        a, b = query.source.aabb, query.target.aabb
        up = query.up / np.linalg.norm(query.up)
        k = int(np.argmax(np.abs(up)))
        sign = np.sign(up[k])
        a_lo, a_hi = (a.min[k], a.max[k]) if sign > 0 else (-a.max[k], -a.min[k])
        b_lo, b_hi = (b.min[k], b.max[k]) if sign > 0 else (-b.max[k], -b.min[k])
        other = [i for i in range(3) if i != k]
        overlap = all(a.min[i] < b.max[i] and b.min[i] < a.max[i] for i in other)
        if overlap and abs(a_lo - b_hi) < self.cfg.contact:
            return "on", 0.9
        if overlap and abs(b_lo - a_hi) < self.cfg.contact:
            return "under", 0.85  # the same contact read as "on" from the other side wins
        inside = np.all(a.min >= b.min - self.cfg.contact) and np.all(a.max <= b.max + self.cfg.contact)
        if inside:
            return "in", 0.7
        gap = np.maximum(np.maximum(a.min - b.max, b.min - a.max), 0.0)
        if float(np.linalg.norm(gap)) < self.cfg.contact:
            return "attached to", 0.5
        return "next to", 0.6


def _horizontal(ext: np.ndarray, up: np.ndarray) -> list[float]:
    k = int(np.argmax(up))
    return [float(ext[i]) for i in range(3) if i != k]


def _object_height(view: ReasoningView) -> float:
    """The object's extent along up (m)."""
    return float(np.abs(view.object_aabb.extent) @ np.abs(view.up / np.linalg.norm(view.up)))


def _is_panel(p: PartView) -> bool:
    """An upright, roughly rectangular patch big enough to be a door or drawer front
    (the smallest fronts of the assets, microwave doors, are 0.29 m across; a slice of
    a front cut off by the image border is still as long as the front)."""
    w, h = p.extent_2d
    if min(w, h) < 0.08 or max(w, h) < 0.15 or max(w, h) / max(min(w, h), 1e-6) > 6:
        return False
    return len(p.vertices_2d) <= 8


def _depth(p: PartView) -> float:
    """How far the part's points reach along its normal (5th to 95th percentile, m): a
    panel's thickness, or a drawer's box, or the inside of a body seen through its
    opening."""
    if p.points is None or len(p.points) < 10:
        return 0.0
    d = (np.asarray(p.points, np.float64) - p.centroid) @ p.normal
    lo, hi = np.percentile(d, [5.0, 95.0])
    return float(hi - lo)


def _face_cover(p: PartView, view: ReasoningView) -> tuple[float, float, float]:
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


def _handle_on(part: PartView, handles: list[PartView]) -> PartView | None:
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


def _door(index: int, hinge: tuple[int, int] | None, label: str = "door") -> PartAnswer:
    """A hinged part; when its hinge edge is not in view it still turns (``unseen``)."""
    return PartAnswer(index, label, "revolute", hinge=hinge,
                      spin_axis="normal" if hinge is not None else "unseen")


def _protrusion_offset(part: PartView, h_axis: np.ndarray, depth: tuple[float, float] = (0.015, 0.12),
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


def _cut_off(part: PartView, view: ReasoningView, ring_px: int = 3, near_m: float = 0.05,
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


def _hinge(part: PartView, toward: np.ndarray, opening: np.ndarray) -> tuple[int, int] | None:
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


def _contact_side(part: PartView, structure: list[PartView], h_axis: np.ndarray,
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


def _sliding_pairs(fronts: list[PartView], up: np.ndarray, gap: tuple[float, float] = (0.008, 0.06)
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


def _front_normal(view: ReasoningView, up: np.ndarray) -> np.ndarray:
    """The way the object faces: the normal of its largest upright patch (its fronts and
    drawers slide along it); the direction to the camera when no patch is upright."""
    upright = [p for p in view.parts if abs(float(p.normal @ up)) < 0.3]
    if upright:
        n = max(upright, key=lambda p: p.area_px).normal
    else:
        n = view.frame.pose[:3, 3] - view.object_aabb.center
    n = n - (n @ up) * up
    return n / max(float(np.linalg.norm(n)), 1e-9)


def _shared_facing(fronts: list[PartView], cos: float = 0.9) -> np.ndarray | None:
    """The way most of the short fronts' area faces (either sense): a carcass's drawer
    fronts share it; a drawer pulled out adds side walls, smaller, turned across it."""
    if not fronts:
        return None
    area = np.array([p.extent_2d[0] * p.extent_2d[1] for p in fronts])
    normals = np.array([p.normal for p in fronts], np.float64)
    support = (np.abs(normals @ normals.T) > cos).astype(np.float64) @ area
    return normals[int(np.argmax(support))]


def _in_front_of(p: PartView, top: PartView | None, facing: np.ndarray,
                 margin: float = 0.05) -> bool:
    """The patch's centre lies out in front of the object's top (along ``facing``): a
    drawer pulled out, whose sides rise almost to the top."""
    if top is None or top.points is None or not len(top.points):
        return False
    return float(p.centroid @ facing) > float(np.percentile(top.points @ facing, 98)) + margin


def _level_height(p: PartView, up: np.ndarray, bin_m: float = 0.01) -> float:
    """Height of a level patch's main plane: the commonest height of its points (a body
    mask whose main plane is the worktop also holds the front panel below it, which
    pulls its centroid down)."""
    if p.points is None or len(p.points) < 10:
        return float(p.centroid @ up)
    h = np.asarray(p.points, np.float64) @ up
    k = np.floor((h - h.min()) / bin_m).astype(np.int64)
    return float(h.min() + (np.bincount(k).argmax() + 0.5) * bin_m)


def _below_top(p: PartView, up: np.ndarray, top: float, margin: float = 0.03) -> bool:
    """The patch lies entirely below the object's top surface (inside it: a drawer's
    floor or a shelf, not the top itself)."""
    pts = p.points if p.points is not None and len(p.points) else p.centroid[None]
    return float(np.percentile(pts @ up, 98)) < top - margin


def _lid_candidate(view: ReasoningView, up: np.ndarray, top_from: float) -> int | None:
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


def _handle_near(part: PartView, handles: list[PartView], reach: float = 0.03) -> PartView | None:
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


def _lid_hinge(view: ReasoningView, part: PartView, handles: list[PartView] = ()
               ) -> tuple[int, int] | None:
    """A lid is hinged along its back edge. An open lid slopes up from it: the hinge is
    its lowest edge. A closed one with a handle or latch on it is hinged on the edge
    away from that; with none, the edge farthest from the camera (a box is opened from
    the side facing you). It opens upwards."""
    up = view.up / np.linalg.norm(view.up)
    downhill = -(up - (up @ part.normal) * part.normal)
    if np.linalg.norm(downhill) > 0.3:  # tilted by more than ~17 degrees: open
        return _hinge(part, downhill, part.normal if part.normal @ up > 0 else -part.normal)
    handle = _handle_near(part, list(handles))
    if handle is not None:
        away = part.centroid - handle.centroid
    else:
        away = part.centroid - view.frame.pose[:3, 3]
    away = away - (away @ up) * up
    if np.linalg.norm(away) < 1e-6:
        away = view.frame.pose[:3, 1] - (view.frame.pose[:3, 1] @ up) * up  # looking down
    return _hinge(part, away, up)


def _edge_along(part: PartView, direction: np.ndarray) -> int | None:
    """Index of the polygon edge most parallel to ``direction`` (the slide candidates)."""
    e = part.edge_directions
    if len(e) == 0:
        return None
    cos = np.abs(np.nan_to_num(e) @ direction)
    return int(np.argmax(cos)) if cos.max() > 0.5 else None


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="reasoner",
        name="rules",
        factory=RulesReasoner,
        config=RulesReasonerConfig,
        description="Knowledge-base priors and geometric tests; cited material constants (offline)",
    )
