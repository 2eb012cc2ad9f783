"""From reasoner answers to 3D joints, aggregated over an object's key frames.

Revolute: the picked start/end hinge vertices give axis and origin (a knob with no
hinge turns about its surface normal through its centre). Prismatic: along the outward
surface normal (drawers) or along the picked polygon edge (sliding parts). Parts seen in
several key frames are matched by their 3D centroids; the joint kept is the candidate
most consistent with the others (smallest summed axis angle and line distance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import dominant_plane
from ..types import AABB, Joint, Material, PartAnswer, PartView

DEFAULT_REVOLUTE_LIMITS = (0.0, float(np.pi / 2))


@dataclass
class PartObservation:
    """One part in one key frame with what the reasoner said about it."""

    view: PartView
    answer: PartAnswer
    joint: Joint | None
    points: np.ndarray


@dataclass
class PartTrack:
    """Observations of one physical part across key frames."""

    observations: list[PartObservation] = field(default_factory=list)

    @property
    def centroid(self) -> np.ndarray:
        return np.mean([o.view.centroid for o in self.observations], axis=0)

    @property
    def size(self) -> float:
        """The largest observation's ``patch_size``."""
        return max(patch_size(o.view) for o in self.observations)


def patch_size(view: PartView) -> float:
    """Square root of the part's area in its plane (m): a long thin handle is small
    beside its door, as a knob is beside its panel."""
    return float(np.sqrt(max(view.extent_2d[0] * view.extent_2d[1], 1e-12)))


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if np.isfinite(n) and n > 1e-6 else None


def lift_joint(view: PartView, answer: PartAnswer, aabb: AABB,
               up: np.ndarray | None = None, support_normal: np.ndarray | None = None,
               frame: np.ndarray | None = None) -> Joint | None:
    """The 3D joint an answer describes, or None when it is fixed or not liftable.
    ``support_normal``: the normal of the panel a knob sits on (better fitted than the
    knob's own few pixels); see ``support_normal``. ``frame``: the object's axes, which
    joint axes snap to (``snap_axis``)."""
    up_unit = None if up is None else np.asarray(up, np.float64) / np.linalg.norm(up)
    if answer.motion == "revolute":
        limits = answer.limits or DEFAULT_REVOLUTE_LIMITS
        if answer.hinge is None and answer.spin_axis == "unseen":
            return None
        if answer.hinge is None:  # knob or cap: axis normal to the supporting plane
            axis = view.normal.copy() if support_normal is None else support_normal.copy()
            if answer.spin_axis == "up" and up_unit is not None:
                axis = up_unit.copy()
            elif frame is not None and up_unit is not None:
                axis = snap_axis(axis, up_unit, frame=frame)
            return Joint("revolute", axis, view.centroid.copy(), limits)
        s, e = answer.hinge
        n_vert = len(view.vertices_3d)
        if not (0 <= s < n_vert and 0 <= e < n_vert) or s == e:
            return None
        axis = _unit(view.vertices_3d[e] - view.vertices_3d[s])
        if axis is None:
            return None
        if up_unit is not None:
            axis = snap_axis(axis, up_unit, frame=frame)
        return Joint("revolute", axis, view.vertices_3d[s].copy(), limits)
    if answer.motion == "prismatic":
        if answer.slide_edge is None:  # a drawer: out along the normal, about its depth
            axis = view.normal.copy()
            travel = 0.8 * float(np.abs(aabb.extent) @ np.abs(axis))
        else:  # a sliding door: in its plane, about its own width
            if not 0 <= answer.slide_edge < len(view.edge_directions):
                return None
            axis = _unit(view.edge_directions[answer.slide_edge])
            if axis is None:
                return None
            travel = 0.9 * _extent_along(view, axis)
        if up_unit is not None:
            axis = snap_axis(axis, up_unit, frame=frame)
        return Joint("prismatic", axis, view.centroid.copy(), answer.limits or (0.0, travel))
    return None


def snap_axis(axis: np.ndarray, up: np.ndarray, max_deg: float = 20.0,
              frame: np.ndarray | None = None, frame_deg: float = 30.0) -> np.ndarray:
    """Hinges of furniture and appliances are vertical (doors) or level (lids, oven
    doors), and drawers and sliding doors move level: an axis lifted from vertices or a
    fitted normal within ``max_deg`` of either is snapped to it, taking out the depth
    noise of the lift. With the object's ``frame`` (see ``object_frame``) an axis within
    ``frame_deg`` of one of its three axes is snapped to that axis first: furniture is
    box-shaped, and its joints turn and slide along its edges."""
    if frame is not None:
        cos = frame.T @ axis
        k = int(np.argmax(np.abs(cos)))
        if abs(float(cos[k])) >= np.cos(np.radians(frame_deg)):
            return np.sign(cos[k]) * frame[:, k]
    c = float(axis @ up)
    if abs(c) >= np.cos(np.radians(max_deg)):
        return np.sign(c) * up
    if abs(c) <= np.sin(np.radians(max_deg)):
        level = axis - c * up
        return level / np.linalg.norm(level)
    return axis


def object_frame(views: list[PartView], up: np.ndarray, max_tilt_deg: float = 15.0,
                 window_deg: float = 7.5, min_support: float = 0.4) -> np.ndarray | None:
    """The object's own axes (3x3, columns: two level directions and ``up``), or None.

    Box-shaped objects show upright faces whose normals are 90 degrees apart, so the
    headings of its upright patches agree modulo 90 degrees. The heading kept is the
    one most face area agrees with (within ``window_deg``; a door open at 45 degrees
    does not pull it), refined by the circular mean of four times the agreeing headings.
    None when that agreeing area is under ``min_support`` of all upright area (a round
    object) or no upright patch is seen.
    """
    up = np.asarray(up, np.float64) / np.linalg.norm(up)
    ref = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(ref) < 0.5:
        ref = np.cross(up, [0.0, 1.0, 0.0])
    ref = ref / np.linalg.norm(ref)
    ref2 = np.cross(up, ref)
    upright = [v for v in views if abs(float(v.normal @ up)) <= np.sin(np.radians(max_tilt_deg))]
    if not upright:
        return None
    quad = np.array([4.0 * np.arctan2(float(v.normal @ ref2), float(v.normal @ ref)) for v in upright])
    w = np.array([float(v.extent_2d[0] * v.extent_2d[1]) for v in upright])
    if w.sum() <= 0.0:
        return None
    # angular distances between headings, modulo 90 degrees (x4: modulo 360)
    gap = np.abs(np.angle(np.exp(1j * (quad[:, None] - quad[None, :]))))
    near = gap <= np.radians(4.0 * window_deg)
    support = near.astype(np.float64) @ w
    best = int(np.argmax(support))
    if support[best] < min_support * w.sum():
        return None
    agree = near[best]
    heading = float(np.angle(np.sum(w[agree] * np.exp(1j * quad[agree])))) / 4.0
    a = np.cos(heading) * ref + np.sin(heading) * ref2
    return np.stack([a, np.cross(up, a), up], axis=1)


def object_extent(points: np.ndarray | None, axes: np.ndarray | None) -> np.ndarray | None:
    """The object's size (3,) along its own ``axes``: 2nd to 98th percentile of its map
    points (a few stray Gaussians do not stretch it); None without axes or points."""
    if axes is None or points is None or len(points) < 10:
        return None
    t = np.asarray(points, np.float64) @ axes
    return np.percentile(t, 98, axis=0) - np.percentile(t, 2, axis=0)


def support_normal(view_parts: list[PartView], part: PartView,
                   max_angle_deg: float = 35.0, reach: float = 2.0) -> np.ndarray | None:
    """Normal of the surface a knob is mounted on, or None: the dominant plane of the
    other parts' points around the knob (within ``reach`` times its size), when it
    faces about the same way as the knob. Fitted locally, since the patch the knob sits
    on may wrap round the object's corner (a body mask shows front and side)."""
    if part.points is None or len(part.points) == 0:
        return None
    radius = max(reach * max(part.extent_2d), 0.05)
    near = [p.points[np.linalg.norm(p.points - part.centroid, axis=1) < radius]
            for p in view_parts if p.index != part.index and p.points is not None
            and p.area_px > 4 * part.area_px]
    pts = np.concatenate(near) if near else np.zeros((0, 3))
    if len(pts) < 30:
        return None
    normal, _, _ = dominant_plane(pts[:: max(1, len(pts) // 2000)], threshold=0.005)
    if normal @ part.normal < 0:
        normal = -normal
    return normal if float(normal @ part.normal) > np.cos(np.radians(max_angle_deg)) else None


def _extent_along(view: PartView, axis: np.ndarray) -> float:
    """The part's extent (98th - 2nd percentile of its points) along ``axis``."""
    if view.points is None or len(view.points) < 2:
        return float(max(view.extent_2d))
    t = (view.points - view.centroid) @ axis
    return float(np.percentile(t, 98) - np.percentile(t, 2))


def line_distance(o1: np.ndarray, a1: np.ndarray, o2: np.ndarray, a2: np.ndarray) -> float:
    """Minimum distance between two 3D lines (point, unit direction)."""
    cross = np.cross(a1, a2)
    n = np.linalg.norm(cross)
    d = o2 - o1
    if n < 1e-8:  # parallel
        return float(np.linalg.norm(np.cross(d, a1)))
    return float(abs(d @ cross) / n)


def axis_angle(a1: np.ndarray, a2: np.ndarray) -> float:
    """Angle between two axes up to sign, in radians (the articulation metric's OE)."""
    c = abs(float(np.clip(a1 @ a2, -1.0, 1.0)))
    return float(np.arccos(min(c, 1.0)))


def most_consistent(joints: list[Joint]) -> Joint:
    """The candidate with the smallest summed disagreement with the others."""
    if len(joints) <= 2:
        return joints[0]
    cost = []
    for j in joints:
        c = 0.0
        for k in joints:
            c += axis_angle(j.axis, k.axis)
            if j.type == "revolute":
                c += line_distance(j.origin, j.axis, k.origin, k.axis) / 0.05
        cost.append(c)
    return joints[int(np.argmin(cost))]


def overlap_fraction(points: np.ndarray, tree: cKDTree, radius: float) -> float:
    """Fraction of ``points`` within ``radius`` of the tree's points."""
    if len(points) == 0:
        return 0.0
    sample = points[:: max(1, len(points) // 500)]
    d, _ = tree.query(sample, k=1, distance_upper_bound=radius)
    return float(np.mean(np.isfinite(d)))


def group_parts(observations: list[PartObservation], radius: float = 0.03,
                min_overlap: float = 0.3, max_size_ratio: float = 3.0,
                max_turn_cos: float = 0.5, strip_overlap: float = 0.8) -> list[PartTrack]:
    """Match part observations across key frames by the overlap of their 3D points.

    Labels may differ between views (a door read as a drawer where its handle was hidden):
    the track's label and motion are then decided by majority vote. All body patches of an
    object form one body part. A part several times smaller or larger than a track is
    not that part, however much it overlaps: a knob lies on its panel (every knob point
    is near the panel), and four knobs seen in three views would outvote the panel.
    Neither is a patch facing another way (over 60 degrees) under another label: the
    top and the front it meets at an edge. (One label may show two faces: a drawer
    seen from the front and, open, from above.) Under the track's own label, a patch
    of another size joins when ``strip_overlap`` of its points lie on the track: a
    strip of a door cut off by the image border is that door, not a second one (a
    neighbouring front's strip touches the track only along their shared edge).
    """
    tracks: list[PartTrack] = []
    trees: list[cKDTree] = []
    for obs in sorted(observations, key=lambda o: -o.view.area_px):
        is_body = obs.answer.label == "body"
        best, best_overlap = None, min_overlap
        for k, t in enumerate(tracks):
            t_body = t.observations[0].answer.label == "body"
            if t_body != is_body:
                continue
            if t_body:
                best = k
                break
            size = patch_size(obs.view)
            first = t.observations[0]
            same = first.answer.label == obs.answer.label
            ratio = max(size, t.size) > max_size_ratio * min(size, t.size)
            if ratio and not same:
                continue
            if not same and abs(float(first.view.normal @ obs.view.normal)) < max_turn_cos:
                continue  # a door seen edge-on against the top it touches
            ov = overlap_fraction(obs.points, trees[k], radius)
            if ratio and ov < strip_overlap:
                continue
            if ov > best_overlap:
                best, best_overlap = k, ov
        if best is None:
            tracks.append(PartTrack([obs]))
            trees.append(cKDTree(obs.points if len(obs.points) else np.zeros((1, 3))))
        else:
            tracks[best].observations.append(obs)
            pts = np.concatenate([o.points for o in tracks[best].observations])
            trees[best] = cKDTree(pts[:: max(1, len(pts) // 5000)])
    return tracks


def majority_label(track: PartTrack) -> str:
    """The most voted part label over the track, each view counting its answer's
    ``confidence``; ties go to the view that shows the part largest in metres (the most
    complete view: a panel seen edge-on or half hidden looks knob-sized in one key
    frame)."""
    votes: dict[str, float] = {}
    for o in track.observations:
        votes[o.answer.label] = votes.get(o.answer.label, 0.0) + o.answer.confidence
    top = max(votes.values())
    tied = [o for o in track.observations if votes[o.answer.label] == top]
    return max(tied, key=lambda o: max(o.view.extent_2d)).answer.label


def aggregate_joint(track: PartTrack) -> Joint | None:
    """The majority motion among the observations that agree with the track's label (a
    part called a drawer moves like the views that called it a drawer), each view
    counting its answer's ``confidence``; ties go to the moving type, since a view that
    missed the motion says less than one that saw it. The joint kept is the most
    consistent of that type."""
    label = majority_label(track)
    agreeing = [o for o in track.observations if o.answer.label == label]
    votes: dict[str, float] = {}
    for o in agreeing:
        votes[o.answer.motion] = votes.get(o.answer.motion, 0.0) + o.answer.confidence
    motion = max(sorted(votes), key=lambda m: (votes[m], m != "fixed"))
    joints = [o.joint for o in agreeing if o.joint is not None and o.joint.type == motion]
    return most_consistent(joints) if joints else None


def aggregate_materials(track: PartTrack) -> list[tuple[Material, float]]:
    """Average the candidate material probabilities over the track's observations."""
    score: dict[str, float] = {}
    by_name: dict[str, Material] = {}
    for o in track.observations:
        for mat, p in o.answer.materials:
            score[mat.name] = score.get(mat.name, 0.0) + p / len(track.observations)
            by_name[mat.name] = mat
    ranked = sorted(score.items(), key=lambda kv: (-kv[1], kv[0]))
    return [(by_name[name], p) for name, p in ranked]
