"""Per-pixel training targets from a scene folder written by our generator.

The learned backends (issue 16) are trained on the generator's own frames, whose ground
truth is exact: object ids, part ids and the world joint of every part. This module turns
one frame of such a folder into the label maps the model learns, so training, evaluation
and the later geometry agree on one definition of every class:

* ``instance`` / ``part``: the ground-truth ids (0 = room / background), with their
  4-neighbour outlines (``boundary``, ``part_boundary``) for the class-agnostic heads;
* ``part_class``: the part's label mapped onto ``PART_CLASSES`` (``part_class``);
* ``category``: the object's label mapped onto the rules reasoner's knowledge-base
  categories (``CATEGORY_CLASSES``, read from ``knowledge_base.json`` at import);
* ``motion``: how the part moves, as the camera sees it in that frame (below).

Motion rule (``MOTION_CLASSES``; 0 "ignore" is the background and any part whose motion
cannot be decided). For each part and frame:

1. No joint: ``fixed`` (a handle or knob without a joint of its own rides on its parent).
2. The part's planes: seeded RANSAC + PCA planes (``dominant_planes``) of its
   ground-truth surface points (``gt/points.npz``: every frame's view of it, exact
   depth), so the decision does not flip with the view. A part with fewer than
   ``MIN_PLANE_PX`` such points uses this frame's back-projected pixels instead, and with
   fewer than ``MIN_PLANE_PX`` of those, the outward normal of its object's AABB face
   that the camera sees most of.
3. Prismatic: ``slide_normal`` if any of its planes (each holding >= ``PLANE_SHARE`` of
   the points) has its normal within ``NORMAL_DEG`` (45 deg) of the axis: drawers (their
   front; an open drawer seen from the side shows more side wall than front), push
   buttons, a lift-off lid. Else ``slide_plane``: sliding doors, sashes. No planes:
   ``ignore``.
4. Revolute: ``turn_normal`` if its largest plane's normal is within 45 deg of the axis
   (knob and dial faces; the largest only, so a thick door's top edge is no knob face),
   or if the part lies around its axis rather than to one side of it
   (``axis_coherence`` < ``TURN_COHERENCE``: a bottle cap seen from the side, whose
   planes say nothing). Else it is a hinge, and which one is read in this frame's image:
   the hinge line is projected at its point nearest the ray through the part's pixel
   centroid ``c``; ``v`` is the perpendicular from ``c`` to that image line;
   ``hinge_left`` / ``hinge_right`` when ``|v_x| >= |v_y|`` (x to the right), else
   ``hinge_top`` / ``hinge_bottom`` (y down). (Without depth for the coherence, a line
   closer to ``c`` than ``TURN_RATIO`` of the part's half-extent along ``v`` means
   ``turn_normal``.) The side is the image's: an oven door folded open and seen from
   above is ``hinge_top``, a door seen from behind swaps left and right.

The geometry later inverts this: ``turn_normal`` is an axis along the part's face normal
through its centre, ``slide_normal`` an axis along it, ``slide_plane`` one in its plane,
and a hinge class the part's boundary line on that side of its image region, lifted to
3D by its depth.
Numpy, OpenCV and SciPy only (no torch): data loaders import this.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from scipy import ndimage

from physgraph_core.errors import InputError, PhysGraphError
from physgraph_core.point_sets import load_points
from physgraph_core.types import AABB, Intrinsics, Joint, SceneGraph

from .inputs import resize_nearest, resize_rgb

# --- class tables -------------------------------------------------------------------------

PART_CLASSES: tuple[str, ...] = ("background", "body", "door", "drawer", "lid", "handle",
                                 "knob", "button", "other")
MOTION_CLASSES: tuple[str, ...] = ("ignore", "fixed", "hinge_left", "hinge_right",
                                   "hinge_top", "hinge_bottom", "turn_normal",
                                   "slide_normal", "slide_plane")

# Label words of the generator's parts (procedural furniture, habitat URDF links,
# Meta-World bodies, PartNet semantics) -> part class; in priority order, so a compound
# name ("top_door", "drawer1_bottom", "rotation_lid") takes its functional word.
_PART_WORDS: tuple[tuple[str, str], ...] = (
    ("door", "door"), ("sash", "door"), ("leaf", "door"), ("flap", "door"),
    ("drawer", "drawer"),
    ("lid", "lid"), ("cap", "lid"), ("cover", "lid"),
    ("handle", "handle"), ("lever", "handle"), ("pull", "handle"),
    ("knob", "knob"), ("dial", "knob"),
    ("button", "button"), ("switch", "button"), ("key", "button"),
    ("body", "body"), ("frame", "body"), ("base", "body"), ("top", "body"),
    ("shelf", "body"), ("leg", "body"), ("seat", "body"), ("carcass", "body"),
    ("case", "body"), ("housing", "body"), ("stand", "body"), ("back", "body"),
)
_PART_INDEX = {name: i for i, name in enumerate(PART_CLASSES)}
_MOTION_INDEX = {name: i for i, name in enumerate(MOTION_CLASSES)}

IGNORE, FIXED = _MOTION_INDEX["ignore"], _MOTION_INDEX["fixed"]
HINGE_LEFT, HINGE_RIGHT = _MOTION_INDEX["hinge_left"], _MOTION_INDEX["hinge_right"]
HINGE_TOP, HINGE_BOTTOM = _MOTION_INDEX["hinge_top"], _MOTION_INDEX["hinge_bottom"]
TURN_NORMAL = _MOTION_INDEX["turn_normal"]
SLIDE_NORMAL, SLIDE_PLANE = _MOTION_INDEX["slide_normal"], _MOTION_INDEX["slide_plane"]

MIN_PLANE_PX = 30  # visible pixels with depth needed to fit a part's plane
NORMAL_DEG = 45.0  # axis within this angle of the normal: along the normal
TURN_COHERENCE = 0.8  # a revolute part with axis_coherence below this turns in place
TURN_RATIO = 0.5  # without depth: image hinge line this close to the centroid: turns in place
MIN_COHERENCE_PX = 10  # pixels with depth needed to measure a part's axis coherence
_COS_NORMAL = math.cos(math.radians(NORMAL_DEG))
PLANE_SHARE = 0.1  # a part's planes: those holding this share of its points
_MAX_FIT_PX = 2048  # plane fits subsample larger parts (the normal does not change)
_RANSAC_ITERS = 64


def _load_kb() -> dict:
    text = resources.files("physgraph_plugins.reasoners").joinpath(
        "knowledge_base.json").read_text("utf-8")
    return json.loads(text)


def _norm_label(label: str) -> str:
    return re.sub(r"[\s\-]+", "_", str(label).strip().lower())


_KB = _load_kb()
CATEGORY_CLASSES: tuple[str, ...] = ("background", *_KB["categories"], "other")
_CATEGORY_INDEX = {name: i for i, name in enumerate(CATEGORY_CLASSES)}
# Generator labels the knowledge base has no alias for; a target the KB lacks is dropped,
# so these can never point outside CATEGORY_CLASSES. Meta-World's window, laptop,
# coffee_machine, faucet, dial, lever, safe ... have no KB category: they are "other".
_EXTRA_ALIASES: dict[str, str] = {
    "storagefurniture": "cabinet",  # PartNet-Mobility's model_cat, lower-cased
    "storage_furniture": "cabinet",
    "kitchen_cabinet": "cabinet",
    "can": "bottle",  # the composer's cylindrical clutter: closed round containers
    "jar": "bottle",
    "fridge_freezer": "refrigerator",
}
_CATEGORY_ALIASES: dict[str, str] = {
    _norm_label(k): v for k, v in {**_EXTRA_ALIASES, **_KB.get("aliases", {})}.items()
    if v in _CATEGORY_INDEX}


def part_class(label: str) -> int:
    """Index in ``PART_CLASSES`` of a part label ("cap" -> lid, "leg" -> body, ...).

    The highest-priority known word among the label's alphabetic tokens wins
    ("top_door" -> door); a label with none is "other". Never 0 (background)."""
    tokens = set(t for t in re.split(r"[^a-z]+", str(label).lower()) if t)
    for word, cls in _PART_WORDS:
        if word in tokens:
            return _PART_INDEX[cls]
    return _PART_INDEX["other"]


def category_class(label: str) -> int:
    """Index in ``CATEGORY_CLASSES`` of an object label: a knowledge-base category, one of
    its aliases ("fridge" -> refrigerator, "drawer_cabinet" -> chest_of_drawers) or a
    generator synonym ("jar" -> bottle); anything else is "other". Never 0."""
    key = _norm_label(label)
    if key in _CATEGORY_INDEX and key != "background":
        return _CATEGORY_INDEX[key]
    target = _CATEGORY_ALIASES.get(key)
    return _CATEGORY_INDEX[target] if target else _CATEGORY_INDEX["other"]


# --- motion -------------------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if not math.isfinite(n) or n < 1e-12 else v / n


def plane_normal(points: np.ndarray) -> np.ndarray | None:
    """Unit normal of the PCA plane of points (eigenvector of the smallest eigenvalue);
    None for fewer than 3 points or a degenerate spread (a line). Sign arbitrary."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 3:
        return None
    x = pts - pts.mean(axis=0)
    w, v = np.linalg.eigh(x.T @ x / len(pts))
    if not np.all(np.isfinite(w)) or w[1] <= 1e-12:
        return None
    return v[:, 0]


def dominant_planes(points: np.ndarray, tol: float = 0.01, max_planes: int = 3,
                    min_share: float = PLANE_SHARE) -> list[tuple[np.ndarray, float]]:
    """The planes of a point set, largest first, as (unit normal, share of the points).

    Seeded RANSAC (inliers within ``tol`` metres), refined by PCA on the inliers and
    repeated on the rest while a plane holds ``min_share`` of the points and at least
    ``MIN_PLANE_PX``. A drawer's back seen through the gap above its front does not tilt
    the front's normal, as a plain PCA of all its pixels would. Normals' sign arbitrary."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) > _MAX_FIT_PX:
        pts = pts[:: int(math.ceil(len(pts) / _MAX_FIT_PX))]
    n_all = len(pts)
    rng = np.random.default_rng(0)
    out: list[tuple[np.ndarray, float]] = []
    rest = pts
    while len(out) < max_planes and len(rest) >= MIN_PLANE_PX:
        idx = rng.integers(0, len(rest), size=(_RANSAC_ITERS, 3))
        a, b, c = rest[idx[:, 0]], rest[idx[:, 1]], rest[idx[:, 2]]
        normals = np.cross(b - a, c - a)
        length = np.linalg.norm(normals, axis=1)
        good = length > 1e-12
        if not good.any():
            break
        normals, a = normals[good] / length[good, None], a[good]
        resid = np.abs(np.einsum("knj,kj->kn", rest[None, :, :] - a[:, None, :], normals))
        inliers = resid < tol
        best = int(np.argmax(inliers.sum(axis=1)))
        mask = inliers[best]
        if mask.sum() < max(MIN_PLANE_PX, min_share * n_all):
            break
        n = plane_normal(rest[mask])
        if n is None:
            n = normals[best]
        mask = np.abs((rest - rest[mask].mean(axis=0)) @ n) < tol  # the refined plane's
        if mask.sum() < max(MIN_PLANE_PX, min_share * n_all):
            break
        out.append((n, float(mask.sum()) / n_all))
        rest = rest[~mask]
    return out


def aabb_normal(aabb: AABB, pose: np.ndarray) -> np.ndarray | None:
    """World outward normal of the AABB face the camera sees most of (area x obliquity,
    over the faces it is outside of); None with the camera inside the box."""
    lo, hi = np.asarray(aabb.min, float), np.asarray(aabb.max, float)
    ext = np.maximum(hi - lo, 1e-9)
    d = np.asarray(pose, float)[:3, 3] - (lo + hi) / 2
    outside = np.abs(d) > ext / 2
    if not outside.any():
        return None
    area = np.array([ext[1] * ext[2], ext[0] * ext[2], ext[0] * ext[1]])
    score = np.where(outside, area * np.abs(d) / max(float(np.linalg.norm(d)), 1e-12), -1.0)
    i = int(np.argmax(score))
    n = np.zeros(3)
    n[i] = math.copysign(1.0, float(d[i]))
    return n


def _hinge_class(axis_c: np.ndarray, origin_c: np.ndarray, uv: np.ndarray,
                 intrinsics: Intrinsics, turn_test: bool = True) -> int:
    """The hinge side from the image line of a revolute axis (camera-frame axis and
    origin); with ``turn_test`` (no depth to tell), turn_normal when the line runs
    through the middle of the part's pixels."""
    k = intrinsics
    c = uv.mean(axis=0)
    ray = np.array([(c[0] - k.cx) / k.fx, (c[1] - k.cy) / k.fy, 1.0])
    b, rr = float(axis_c @ ray), float(ray @ ray)
    denom = rr - b * b
    if denom < 1e-12 * rr:  # the axis runs along the centroid's ray: it projects onto c
        return TURN_NORMAL if turn_test else IGNORE
    ao = float(axis_c @ origin_c)
    lam = (float(ray @ origin_c) - ao * b) / denom
    p0 = origin_c + (lam * b - ao) * axis_c  # the axis point nearest the centroid's ray
    if p0[2] <= 1e-3:
        return IGNORE  # the line passes behind the camera near this part
    step = 0.05 * p0[2]
    p1 = p0 + step * axis_c if (p0 + step * axis_c)[2] > 1e-3 else p0 - step * axis_c

    def proj(p: np.ndarray) -> np.ndarray:
        return np.array([k.fx * p[0] / p[2] + k.cx, k.fy * p[1] / p[2] + k.cy])

    q0, q1 = proj(p0), proj(p1)
    rel, d = q0 - c, q1 - q0
    dd = float(d @ d)
    v = rel if dd < 1e-18 else rel - float(rel @ d) / dd * d
    dist = float(np.linalg.norm(v))
    if dist < 1e-9:
        return TURN_NORMAL if turn_test else IGNORE
    if turn_test:
        along = (uv - c) @ (v / dist)
        lo, hi = np.percentile(along, [5.0, 95.0])
        if dist < TURN_RATIO * max(0.5 * float(hi - lo), 0.5):
            return TURN_NORMAL
    if abs(v[0]) >= abs(v[1]):
        return HINGE_RIGHT if v[0] > 0 else HINGE_LEFT
    return HINGE_BOTTOM if v[1] > 0 else HINGE_TOP


def frame_points(uv: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics,
                 pose: np.ndarray) -> np.ndarray:
    """World points (M, 3) of the pixels ``uv`` (column, row) with valid ``depth``."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    z = np.asarray(depth, dtype=np.float64).reshape(-1)
    ok = np.isfinite(z) & (z > 0)
    k, zz = intrinsics, z[ok]
    cam = np.stack([(uv[ok, 0] - k.cx) / k.fx * zz, (uv[ok, 1] - k.cy) / k.fy * zz, zz], 1)
    pose = np.asarray(pose, dtype=np.float64)
    return cam @ pose[:3, :3].T + pose[:3, 3]


def axis_coherence(points: np.ndarray, joint: Joint) -> float | None:
    """How one-sided a part lies about its joint axis: |sum of the points' perpendicular
    offsets from the axis line| / sum of their lengths. About 1 for a part on one side
    of its axis (a door, a lid, a lever), near 0 for one around it (a knob seen whole; a
    cap or knob seen from one side: about 2/pi). None for fewer than 3 points."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    axis = _unit(np.asarray(joint.axis, dtype=np.float64))
    if axis is None or len(pts) < 3:
        return None
    w = pts - np.asarray(joint.origin, dtype=np.float64)
    w -= np.outer(w @ axis, axis)
    total = float(np.linalg.norm(w, axis=1).sum())
    return None if total < 1e-12 else float(np.linalg.norm(w.sum(axis=0))) / total


def joint_class(joint: Joint | None, normals: Sequence[np.ndarray] | None,
                coherence: float | None = None) -> int | None:
    """The motion class that the joint, the part's plane normals (world) and its
    ``axis_coherence`` decide alone: fixed; slide_normal / slide_plane (ignore with no
    normals); turn_normal (a plane normal within ``NORMAL_DEG`` of the axis, or coherence
    under ``TURN_COHERENCE``); None for a hinge, whose side the image must tell."""
    if joint is None:
        return FIXED
    axis = _unit(np.asarray(joint.axis, dtype=np.float64))
    if axis is None:
        return IGNORE
    normals = list(normals or ())
    if joint.type == "prismatic":  # any of its planes: an open drawer's front may be small
        if not normals:
            return IGNORE
        along = any(abs(float(axis @ n)) >= _COS_NORMAL for n in normals)
        return SLIDE_NORMAL if along else SLIDE_PLANE
    # its largest plane only: a thick door's top edge is no knob face
    along = bool(normals) and abs(float(axis @ normals[0])) >= _COS_NORMAL
    if along or (coherence is not None and coherence < TURN_COHERENCE):
        return TURN_NORMAL
    return None


def part_normals(points: np.ndarray, tol: float = 0.01) -> list[np.ndarray]:
    """The normals of a part's planes (``dominant_planes`` of its world points)."""
    return [n for n, _ in dominant_planes(points, tol)]


def motion_class(joint: Joint | None, uv: np.ndarray, depth: np.ndarray,
                 intrinsics: Intrinsics, pose: np.ndarray, aabb: AABB | None = None,
                 normals: Sequence[np.ndarray] | None = None,
                 coherence: float | None = None) -> int:
    """Index in ``MOTION_CLASSES`` of one part in one frame (the module's motion rule).

    ``uv``: (N, 2) pixel coordinates (column, row) of the part's visible pixels; ``depth``:
    (N,) their metric depth (0 = invalid); ``pose``: camera-to-world; ``aabb``: the part's
    object box (the fallback normal of a part with too few pixels). ``normals`` (world)
    and ``coherence``: the part's plane normals and ``axis_coherence`` when known for the
    whole scene; when both are None they come from this frame's pixels. ``joint`` is in
    world axes."""
    if joint is None:
        return FIXED
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    axis = _unit(np.asarray(joint.axis, dtype=np.float64))
    if axis is None or len(uv) == 0:
        return IGNORE
    pose = np.asarray(pose, dtype=np.float64)
    if normals is None and coherence is None:
        pts = frame_points(uv, depth, intrinsics, pose)
        normals = []
        if len(pts) >= MIN_PLANE_PX:
            z = np.asarray(depth, dtype=np.float64).reshape(-1)
            tol = 0.01 + 0.005 * float(np.median(z[np.isfinite(z) & (z > 0)]))
            normals = part_normals(pts, tol)
        if not normals and aabb is not None:
            n_box = aabb_normal(aabb, pose)
            normals = [] if n_box is None else [n_box]
        coherence = axis_coherence(pts, joint) if len(pts) >= MIN_COHERENCE_PX else None
    m = joint_class(joint, normals, coherence)
    if m is not None:
        return m
    rot, t = pose[:3, :3], pose[:3, 3]
    return _hinge_class(rot.T @ axis, rot.T @ (np.asarray(joint.origin, float) - t), uv,
                        intrinsics, turn_test=coherence is None)


# --- targets ------------------------------------------------------------------------------


@dataclass
class FrameTargets:
    """The label maps of one frame (all (H, W); 0 = background in every label map).

    ``part_motion``: part id -> motion class in this frame (the per-part decision the
    ``motion`` map paints); ``intrinsics`` are those of the returned resolution."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, 0 = invalid
    instance: np.ndarray  # (H, W) int32 object ids
    part: np.ndarray  # (H, W) int32 part ids
    part_class: np.ndarray  # (H, W) uint8, PART_CLASSES
    motion: np.ndarray  # (H, W) uint8, MOTION_CLASSES
    category: np.ndarray  # (H, W) uint8, CATEGORY_CLASSES
    boundary: np.ndarray  # (H, W) uint8, 1 where the object id differs from a 4-neighbour
    part_boundary: np.ndarray  # (H, W) uint8, the same for part ids
    intrinsics: Intrinsics
    pose: np.ndarray  # (4, 4) camera-to-world
    index: int = 0
    part_motion: dict[int, int] = field(default_factory=dict)


@dataclass(frozen=True)
class PartInfo:
    """What the scene graph says of one part: its object, label, class, joint, object box."""

    object_id: int
    label: str
    part_class: int
    joint: Joint | None
    aabb: AABB


def outline(ids: np.ndarray) -> np.ndarray:
    """uint8 map, 1 on pixels whose id differs from a 4-neighbour (both sides of an edge;
    the image border is no edge)."""
    ids = np.asarray(ids)
    out = np.zeros(ids.shape, dtype=bool)
    dv = ids[1:, :] != ids[:-1, :]
    dh = ids[:, 1:] != ids[:, :-1]
    out[1:, :] |= dv
    out[:-1, :] |= dv
    out[:, 1:] |= dh
    out[:, :-1] |= dh
    return out.astype(np.uint8)


def _resized_intrinsics(k: Intrinsics, width: int, height: int) -> Intrinsics:
    sx, sy = width / k.width, height / k.height
    return Intrinsics(width, height, k.fx * sx, k.fy * sy, (k.cx + 0.5) * sx - 0.5,
                      (k.cy + 0.5) * sy - 0.5)


def _lut(table: dict[int, int], default: int, dtype: type) -> np.ndarray:
    n = max(table, default=0) + 2  # last entry: ids the graph does not know
    lut = np.full(n, default, dtype=dtype)
    lut[0] = 0
    for key, value in table.items():
        lut[key] = value
    return lut


def _lookup(lut: np.ndarray, ids: np.ndarray) -> np.ndarray:
    return lut[np.clip(ids, 0, len(lut) - 1)]


class SceneTargets:
    """The training targets of one generated scene folder, frame by frame.

    Opening checks that every file a frame needs exists (``InputError`` naming the first
    missing one) and reads once what does not depend on the frame: the scene graph
    (``graph``), per part its ``PartInfo`` (``parts``), plane normals and axis coherence
    from ``gt/points.npz`` (``normals``, ``coherence``) and every motion class they decide
    (fixed, slides, turns); per frame only a hinge's image side is left to compute.
    ``frame(i, size)`` decodes frame ``i``.
    """

    def __init__(self, root: str | Path) -> None:
        from physgraph_core.scene_io import load_graph
        from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError("scene folder not found", path=self.root)
        meta = self.root / "scene.json"
        if not meta.is_file():
            raise InputError("scene.json is missing", path=meta)
        self._source = SceneFolderSource(SceneFolderConfig(path=str(self.root)))
        for fid in self._source.frame_ids:
            p = self._source.paths(fid)
            for what, path in (("rgb image", p.rgb), ("depth image", p.depth),
                               ("instance ids", p.instances), ("part ids", p.parts)):
                if path is None or not Path(path).is_file():
                    raise InputError(f"{what} is missing", path=path, frame=fid)
        graph_path = self.root / "gt" / "scene_graph.json"
        if not graph_path.is_file():
            raise InputError("ground-truth scene graph is missing", path=graph_path)
        try:
            self.graph: SceneGraph = load_graph(graph_path)
        except PhysGraphError:
            raise
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"invalid ground-truth scene graph: {exc}",
                             path=graph_path) from exc
        self.parts: dict[int, PartInfo] = {}
        categories: dict[int, int] = {}
        for obj in self.graph.objects:
            oid = int(obj.id)
            categories[oid] = category_class(obj.label)
            for p in obj.parts:
                self.parts[int(p.id)] = PartInfo(oid, p.label, part_class(p.label), p.joint,
                                                  obj.aabb)
        # Frame-independent decisions: a part's front normal from all its ground-truth
        # points (every frame's view of it), so an open drawer seen from the side in one
        # frame keeps the class its other views show; slides and turns are then fixed per
        # part, only a hinge's image side is decided per frame.
        points_path = self.root / "gt" / "points.npz"
        gt_points = load_points(points_path).parts if points_path.is_file() else {}
        self.normals: dict[int, list[np.ndarray]] = {}
        self.coherence: dict[int, float | None] = {}
        self._static_motion: dict[int, int] = {}
        for pid, info in self.parts.items():
            pts = gt_points.get(str(pid))
            if info.joint is None or pts is None or len(pts) < MIN_PLANE_PX:
                continue
            normals = part_normals(pts)
            if not normals and info.joint.type == "prismatic":
                continue  # no plane in its points: this frame's pixels decide
            self.normals[pid] = normals
            self.coherence[pid] = axis_coherence(pts, info.joint)
            m = joint_class(info.joint, self.normals[pid], self.coherence[pid])
            if m is not None:
                self._static_motion[pid] = m
        other = _PART_INDEX["other"]
        self._part_lut = _lut({pid: i.part_class for pid, i in self.parts.items()}, other,
                              np.uint8)
        self._motion_lut = _lut({**{pid: FIXED for pid, i in self.parts.items()
                                    if i.joint is None}, **self._static_motion}, IGNORE,
                                np.uint8)
        self._category_lut = _lut(categories, _CATEGORY_INDEX["other"], np.uint8)
        self.jointed = sorted(pid for pid, i in self.parts.items() if i.joint is not None)
        # jointed parts whose class depends on the view (a hinge's side), or on the frame's
        # own pixels (parts the ground-truth points do not hold)
        self._per_frame = frozenset(pid for pid, i in self.parts.items()
                                    if i.joint is not None and pid not in self._static_motion)

    @property
    def intrinsics(self) -> Intrinsics:
        """The camera of the stored frames."""
        return self._source.intrinsics

    @property
    def poses(self) -> np.ndarray:
        """Camera-to-world poses (N, 4, 4)."""
        return self._source.poses

    def __len__(self) -> int:
        return len(self._source)

    def frame(self, i: int, size: tuple[int, int] | None = None) -> FrameTargets:
        """The targets of frame ``i``; ``size`` = (width, height) resizes them (labels and
        depth nearest, rgb by area; outlines are redrawn at the new size)."""
        f = self._source.frame(i)
        k = f.intrinsics
        if f.gt_instances is None or f.gt_parts is None:  # removed since opening
            raise InputError("ground-truth id image is missing", path=self.root / "gt",
                             frame=i)
        inst = f.gt_instances.astype(np.int32)
        part = f.gt_parts.astype(np.int32)
        part_cls = _lookup(self._part_lut, part)
        motion = _lookup(self._motion_lut, part)
        category = _lookup(self._category_lut, inst)
        present = np.unique(part)
        present = present[present > 0].tolist()
        part_motion = {pid: int(self._motion_lut[min(pid, len(self._motion_lut) - 1)])
                       for pid in present}
        pending = [pid for pid in present if pid in self._per_frame]
        if pending:
            boxes = ndimage.find_objects(part, max_label=max(pending))
            for pid in pending:
                sl = boxes[pid - 1]
                rows, cols = np.nonzero(part[sl] == pid)
                rows, cols = rows + sl[0].start, cols + sl[1].start
                info = self.parts[pid]
                m = motion_class(info.joint, np.stack([cols, rows], 1), f.depth[rows, cols],
                                 k, f.pose, info.aabb, self.normals.get(pid),
                                 self.coherence.get(pid))
                part_motion[pid] = m
                motion[rows, cols] = m
        part_cls[part == 0] = 0
        motion[part == 0] = 0
        rgb, depth = f.rgb, f.depth.astype(np.float32)
        if size is not None and tuple(size) != (k.width, k.height):
            w, h = int(size[0]), int(size[1])
            if w <= 0 or h <= 0:
                raise ValueError(f"size must be positive (width, height), got {size}")
            rgb = resize_rgb(rgb, w, h)
            depth = resize_nearest(depth, w, h)
            inst, part, part_cls, motion, category = (
                resize_nearest(a, w, h) for a in (inst, part, part_cls, motion, category))
            k = _resized_intrinsics(k, w, h)
        return FrameTargets(rgb=np.ascontiguousarray(rgb), depth=np.ascontiguousarray(depth),
                            instance=inst, part=part, part_class=part_cls, motion=motion,
                            category=category, boundary=outline(inst),
                            part_boundary=outline(part), intrinsics=k, pose=f.pose,
                            index=int(i), part_motion=part_motion)


__all__ = ["CATEGORY_CLASSES", "FIXED", "FrameTargets", "HINGE_BOTTOM", "HINGE_LEFT",
           "HINGE_RIGHT", "HINGE_TOP", "IGNORE", "MIN_COHERENCE_PX", "MIN_PLANE_PX",
           "MOTION_CLASSES", "NORMAL_DEG", "PART_CLASSES", "PLANE_SHARE", "PartInfo",
           "SLIDE_NORMAL", "SLIDE_PLANE", "SceneTargets", "TURN_COHERENCE", "TURN_NORMAL",
           "TURN_RATIO", "aabb_normal", "axis_coherence", "category_class", "dominant_planes",
           "frame_points", "joint_class", "motion_class", "outline", "part_class",
           "part_normals", "plane_normal"]
