"""Tiny synthetic inputs for plugin tests: no data files, no renderer, only numpy.

The scene (world frame, metres, z up) is a cabinet on a floor: a box body
``[-0.4, 0.4] x [-0.225, 0.225] x [0, 0.9]``, a door panel proud of the left of its front (-y)
face, and a vertical handle near the door's right edge, seen from the front by a pinhole
camera. ``synthetic_frame`` ray-casts it analytically, so depth is exact (float32 metres,
0 where a ray hits nothing), and fills per-pixel ground truth: object id 1 for the cabinet
(0 = floor or nothing) and part ids 101 (body), 102 (door), 103 (handle).

``synthetic_view`` builds the reasoner's input from that frame exactly as the pipeline
does (``physgraph_core.pipeline.visual_prompt``), and ``synthetic_graph`` a small
hand-made scene graph (cabinet with a hinged door and a drawer, a table, a box on it)
for exporters and relation queries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import pixel_rays
from ..geometry import look_at
from ..types import (
    AABB,
    Detection,
    Frame,
    Intrinsics,
    Joint,
    Material,
    ObjectEdge,
    ObjectNode,
    PartEdge,
    PartNode,
    ReasoningView,
    RelationQuery,
    SceneGraph,
)

__all__ = [
    "CABINET_ID",
    "box_surface_points",
    "cabinet_aabb",
    "PART_IDS",
    "UP",
    "empty_frame",
    "look_at",
    "synthetic_detections",
    "synthetic_feature",
    "synthetic_frame",
    "synthetic_graph",
    "synthetic_intrinsics",
    "synthetic_pose",
    "synthetic_relation_query",
    "synthetic_view",
]

UP = np.array([0.0, 0.0, 1.0])
CABINET_ID = 1
PART_IDS = {"body": 101, "door": 102, "handle": 103}

WOOD = Material("wood", 1.1e10, 0.3, 600.0, "synthetic test value")
STEEL = Material("steel", 2.0e11, 0.29, 7850.0, "synthetic test value")
PLASTIC = Material("abs_plastic", 2.2e9, 0.35, 1050.0, "synthetic test value")


@dataclass(frozen=True)
class _Box:
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    color: tuple[float, float, float]  # linear RGB in [0, 1]
    instance: int
    part: int


_FLOOR_COLOR = (0.55, 0.55, 0.52)
_FLOOR_HALF = 3.0  # the floor is the square |x|, |y| <= 3 m at z = 0
_BOXES = (
    _Box((-0.4, -0.225, 0.0), (0.4, 0.225, 0.9), (0.62, 0.42, 0.26), CABINET_ID,
         PART_IDS["body"]),
    _Box((-0.37, -0.26, 0.05), (0.12, -0.225, 0.85), (0.80, 0.70, 0.45), CABINET_ID,
         PART_IDS["door"]),
    _Box((0.04, -0.30, 0.33), (0.08, -0.26, 0.60), (0.78, 0.80, 0.84), CABINET_ID,
         PART_IDS["handle"]),
)
_LIGHT = np.array([0.35, -0.6, 0.72]) / np.linalg.norm([0.35, -0.6, 0.72])


def cabinet_aabb() -> AABB:
    """World box of the synthetic cabinet (body, door and handle)."""
    lo = np.min([b.lo for b in _BOXES], axis=0).astype(np.float64)
    hi = np.max([b.hi for b in _BOXES], axis=0).astype(np.float64)
    return AABB(lo, hi)


def synthetic_intrinsics(width: int = 256, height: int = 192) -> Intrinsics:
    """A pinhole camera with a ~64 degree horizontal field of view, centred."""
    f = 0.8 * width
    return Intrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)


def synthetic_pose(angle_deg: float = 15.0, distance: float = 2.0,
                   height: float = 1.3) -> np.ndarray:
    """A camera in front of the cabinet (-y side), ``angle_deg`` around the vertical."""
    a = np.deg2rad(angle_deg)
    eye = np.array([distance * np.sin(a), -distance * np.cos(a), height])
    return look_at(eye, [0.0, 0.0, 0.45])


def _raycast(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, ...]:
    """Nearest hit of each ray: t (inf: none), normal, colour, instance id, part id."""
    n = len(dirs)
    t_best = np.full(n, np.inf)
    normal = np.zeros((n, 3))
    color = np.zeros((n, 3))
    inst = np.zeros(n, np.int32)
    part = np.zeros(n, np.int32)
    # floor z = 0, a finite square
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / dirs[:, 2]
    hit = (dirs[:, 2] < -1e-9) & (t > 0)
    p = origin + np.where(hit, t, 0.0)[:, None] * dirs
    hit &= (np.abs(p[:, 0]) <= _FLOOR_HALF) & (np.abs(p[:, 1]) <= _FLOOR_HALF)
    t_best[hit] = t[hit]
    normal[hit] = (0.0, 0.0, 1.0)
    color[hit] = _FLOOR_COLOR
    # boxes, slab method
    safe = np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)
    for box in _BOXES:
        t0 = (np.asarray(box.lo) - origin) / safe
        t1 = (np.asarray(box.hi) - origin) / safe
        near = np.minimum(t0, t1)
        far = np.maximum(t0, t1)
        t_near = near.max(axis=1)
        t_far = far.min(axis=1)
        hit = (t_near <= t_far) & (t_near > 1e-9) & (t_near < t_best)
        if not hit.any():
            continue
        axis = near.argmax(axis=1)[hit]
        nrm = np.zeros((int(hit.sum()), 3))
        nrm[np.arange(len(axis)), axis] = -np.sign(dirs[hit, axis])
        t_best[hit] = t_near[hit]
        normal[hit] = nrm
        color[hit] = box.color
        inst[hit] = box.instance
        part[hit] = box.part
    return t_best, normal, color, inst, part


def synthetic_frame(width: int = 256, height: int = 192, *, angle_deg: float = 15.0,
                    pose: np.ndarray | None = None, index: int = 0,
                    depth_noise: float = 0.0, seed: int = 0) -> Frame:
    """One RGB-D frame of the synthetic cabinet scene, with ground-truth ids.

    ``angle_deg`` moves the camera around the cabinet (ignored when ``pose`` is given);
    ``depth_noise`` adds seeded Gaussian noise (metres, std) to valid depth. The result
    honours the ``Frame`` contract: ``rgb`` uint8 (H, W, 3), ``depth`` float32 metres
    (0 = invalid), a rigid camera-to-world ``pose``, ``gt_instances``/``gt_parts`` int32.
    """
    K = synthetic_intrinsics(width, height)
    pose = synthetic_pose(angle_deg) if pose is None else np.asarray(pose, dtype=np.float64)
    rays_cam = pixel_rays(K).reshape(-1, 3)  # z = 1: ray parameter t is the z-depth
    dirs = rays_cam @ pose[:3, :3].T
    t, normal, color, inst, part = _raycast(pose[:3, 3], dirs)
    valid = np.isfinite(t)
    depth = np.where(valid, t, 0.0)
    if depth_noise > 0:
        rng = np.random.default_rng(seed)
        depth = np.where(valid, depth + rng.normal(0.0, depth_noise, depth.shape), 0.0)
        depth = np.maximum(depth, 0.0)
    shade = 0.35 + 0.65 * np.clip(normal @ _LIGHT, 0.0, 1.0)
    rgb = np.where(valid[:, None], color * shade[:, None], 0.0)
    return Frame(
        index=index,
        rgb=np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8).reshape(height, width, 3),
        depth=depth.astype(np.float32).reshape(height, width),
        intrinsics=K,
        pose=pose.copy(),
        source=f"synthetic:cabinet:{angle_deg:g}deg",
        gt_instances=inst.reshape(height, width),
        gt_parts=part.reshape(height, width),
    )


def empty_frame(width: int = 256, height: int = 192, index: int = 0) -> Frame:
    """A frame with no valid depth (all 0) and a black image: a sensor that saw nothing."""
    K = synthetic_intrinsics(width, height)
    return Frame(index=index, rgb=np.zeros((height, width, 3), np.uint8),
                 depth=np.zeros((height, width), np.float32), intrinsics=K,
                 pose=synthetic_pose(), source="synthetic:empty")


def synthetic_detections(frame: Frame | None = None) -> list[Detection]:
    """Ground-truth detections of a synthetic frame: the cabinet, then its door alone."""
    frame = synthetic_frame() if frame is None else frame
    if frame.gt_instances is None or frame.gt_parts is None:
        raise ValueError("synthetic_detections needs a frame with gt_instances and gt_parts")
    out = []
    for label, mask in (("cabinet", frame.gt_instances == CABINET_ID),
                        ("door", frame.gt_parts == PART_IDS["door"])):
        if mask.any():
            out.append(Detection(mask, label, 1.0, Detection.box_of(mask)))
    return out


def synthetic_feature(dim: int = 8, seed: int = 0) -> np.ndarray:
    """A unit float32 feature vector of length ``dim``."""
    v = np.random.default_rng(seed).normal(size=dim).astype(np.float32)
    return v / np.linalg.norm(v)


def synthetic_view(frame: Frame | None = None, *, label: str = "cabinet",
                   with_parts: bool = True) -> ReasoningView:
    """The reasoner's prompt for the synthetic cabinet, built as the pipeline builds it.

    Parts (in order body, door, handle) come from the ground-truth part ids; the hinge
    candidates are their polygon vertices. ``with_parts=False`` gives a view with no
    parts (a reasoner must still answer it).
    """
    from ..pipeline.visual_prompt import reasoning_view

    frame = synthetic_frame() if frame is None else frame
    if frame.gt_instances is None or frame.gt_parts is None:
        raise ValueError("synthetic_view needs a frame with gt_instances and gt_parts")
    obj_mask = frame.gt_instances == CABINET_ID
    part_masks = []
    if with_parts:
        part_masks = [frame.gt_parts == pid for pid in PART_IDS.values()
                      if (frame.gt_parts == pid).any()]
    return reasoning_view(str(CABINET_ID), label, frame, obj_mask, part_masks, cabinet_aabb(),
                          UP.copy())


def _box_points(lo: tuple[float, float, float] | np.ndarray,
                hi: tuple[float, float, float] | np.ndarray, n: int = 6) -> np.ndarray:
    """The corners and a grid on the faces of a box: points that span its volume."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    g = np.linspace(0.0, 1.0, n)
    pts = []
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        u, v = np.meshgrid(g, g)
        for side in (0.0, 1.0):
            p = np.empty((u.size, 3))
            p[:, axis] = side
            p[:, a], p[:, b] = u.ravel(), v.ravel()
            pts.append(p)
    unit = np.unique(np.concatenate(pts), axis=0)
    return lo + unit * (hi - lo)


def box_surface_points(lo: tuple[float, float, float] | np.ndarray,
                       hi: tuple[float, float, float] | np.ndarray,
                       step: float = 0.015) -> np.ndarray:
    """A regular grid of points ``step`` apart on the six faces of a box: a dense scan
    of every face (for exporters that mesh part points)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.linspace(lo[a], hi[a], max(int(np.ceil((hi[a] - lo[a]) / step)) + 1, 2))
            for a in range(3)]
    pts = []
    for a in range(3):
        b, c = [k for k in range(3) if k != a]
        u, v = np.meshgrid(axes[b], axes[c], indexing="ij")
        for side in (lo[a], hi[a]):
            p = np.empty((u.size, 3))
            p[:, a], p[:, b], p[:, c] = side, u.ravel(), v.ravel()
            pts.append(p)
    return np.unique(np.concatenate(pts), axis=0)


def synthetic_graph() -> SceneGraph:
    """A small valid scene graph: a cabinet (body, hinged door, drawer with a handle), a
    table and a box on the table, with materials, masses, part points and relations."""
    body_lo, body_hi = (-0.4, -0.225, 0.0), (0.4, 0.225, 0.9)
    door_lo, door_hi = (-0.37, -0.245, 0.35), (0.0, -0.225, 0.85)
    drawer_lo, drawer_hi = (0.02, -0.245, 0.35), (0.37, -0.225, 0.85)
    handle_lo, handle_hi = (0.15, -0.28, 0.58), (0.25, -0.245, 0.62)
    cabinet = ObjectNode(
        id="0", label="cabinet",
        aabb=AABB(np.array([-0.4, -0.28, 0.0]), np.array([0.4, 0.225, 0.9])),
        mass_kg=30.0, mass_range_kg=(20.0, 40.0), n_detections=4, keyframes=[0, 2],
        parts=[
            PartNode("0.0", "body", None, WOOD, [(WOOD, 0.8), (STEEL, 0.2)],
                     _box_points(body_lo, body_hi), 0.9),
            PartNode("0.1", "door",
                     Joint("revolute", np.array([0.0, 0.0, 1.0]), np.array([-0.37, -0.235, 0.6]),
                           (0.0, float(np.pi / 2))),
                     WOOD, [(WOOD, 1.0)], _box_points(door_lo, door_hi), 0.8),
            PartNode("0.2", "drawer",
                     Joint("prismatic", np.array([0.0, -1.0, 0.0]), np.array([0.2, -0.235, 0.6]),
                           (0.0, 0.35)),
                     WOOD, [(WOOD, 1.0)], _box_points(drawer_lo, drawer_hi), 0.8),
            PartNode("0.3", "handle", None, STEEL, [(STEEL, 1.0)],
                     _box_points(handle_lo, handle_hi), 0.7),
        ],
        part_edges=[PartEdge("0.1", "0.0", "hinged to"), PartEdge("0.2", "0.0", "slides in"),
                    PartEdge("0.3", "0.2", "attached to")],
        feature=np.ones(4, np.float32) / 2.0,
    )
    table = ObjectNode(
        id="1", label="table",
        aabb=AABB(np.array([0.6, -0.3, 0.0]), np.array([1.4, 0.3, 0.75])),
        mass_kg=15.0, n_detections=3, keyframes=[1],
        parts=[PartNode("1.0", "top", None, WOOD, [(WOOD, 1.0)],
                        _box_points((0.6, -0.3, 0.7), (1.4, 0.3, 0.75)), 0.9),
               PartNode("1.1", "leg", None, WOOD, [(WOOD, 1.0)], None, 0.5)],
        part_edges=[PartEdge("1.1", "1.0", "supports")],
    )
    box = ObjectNode(
        id="2", label="box",
        aabb=AABB(np.array([0.9, -0.1, 0.75]), np.array([1.2, 0.1, 0.95])),
        mass_kg=0.5, n_detections=2, keyframes=[1],
        parts=[PartNode("2.0", "body", None, PLASTIC, [(PLASTIC, 0.7), (WOOD, 0.3)],
                        _box_points((0.9, -0.1, 0.75), (1.2, 0.1, 0.95)), 0.9)],
    )
    return SceneGraph(
        objects=[cabinet, table, box],
        edges=[ObjectEdge("2", "1", "on", 0.9), ObjectEdge("0", "1", "next to", 0.6)],
        provenance={"source": "physgraph_core.testing.synthetic_graph", "up": [0.0, 0.0, 1.0]},
    )


def synthetic_relation_query(graph: SceneGraph | None = None) -> RelationQuery:
    """The box -> table pair of ``synthetic_graph`` (the box rests on the table)."""
    graph = synthetic_graph() if graph is None else graph
    return RelationQuery(graph.object("2"), graph.object("1"), UP.copy())
