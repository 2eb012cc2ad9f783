"""Object-centric perception: detect, embed, lift, associate, keep key frames.

``Perception`` is an incremental builder: feed frames one at a time with ``add_frame``
(from a data source or a live stream) and read the mapped objects with ``objects()``.
Association is the paper's: ``S = lambda * IoU(B_j, box of lifted points)
+ (1 - lambda) * cos(f_k, f_j)`` over the objects that overlap in space; below
``delta_s`` a new object starts, else features are averaged by detection count and the
Gaussians united. Candidates come from a grid index over the object boxes
(``spatial_index.py``), so the cost per detection does not grow with the map.
"""

from __future__ import annotations

import heapq
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import check_rigid
from ..interfaces import Detector, Embedder, MapBackend
from ..types import AABB, Detection, Frame, Gaussians
from .keyframes import KeyframeCandidate, select_keyframes, surface_voxels
from .params import AssociationParams, KeyframeParams
from .spatial_index import AABBGrid


@dataclass
class TrackedObject:
    """An object being mapped: its Gaussians, running feature and key frames."""

    id: int
    gaussians: Gaussians
    feature: np.ndarray
    aabb: AABB
    n_detections: int = 1
    labels: Counter[str] = field(default_factory=Counter)
    track_ids: set[int] = field(default_factory=set)  # detector identities merged in
    keyframes: list[KeyframeCandidate] = field(default_factory=list)  # min-heap by area
    # (the candidate pool while mapping; objects() returns the selected key frames)

    @property
    def label(self) -> str:
        return self.labels.most_common(1)[0][0] if self.labels else "object"


@dataclass
class PerceptionStats:
    """What perception saw and skipped, for the run's provenance."""

    frames: int = 0
    detections: int = 0
    dropped_few_points: int = 0
    frames_without_detections: int = 0
    new_objects: int = 0
    merges: int = 0
    removed_noise: int = 0
    post_merged: int = 0
    frames_with_invalid_depth: int = 0  # NaN / inf / negative depth values (treated as holes)
    frames_with_little_depth: int = 0  # valid depth on under MIN_VALID_DEPTH_SHARE of pixels
    pose_jumps: int = 0  # camera moved farther than a handheld scan can between two frames


# A frame with valid depth (finite, > 0) on fewer pixels than this share maps next to
# nothing: counted, and the run warns (an all-zero depth, a wrong depth scale or format).
MIN_VALID_DEPTH_SHARE = 0.05


def input_warnings(stats: PerceptionStats, n_objects: int,
                   little_depth_sources: list[str]) -> list[str]:
    """What the run should warn about the input it was given (empty when all is well)."""
    out = []
    if stats.frames_with_little_depth:
        first = ", ".join(little_depth_sources[:3])
        out.append(f"{stats.frames_with_little_depth} of {stats.frames} frames have valid "
                   f"depth on under {MIN_VALID_DEPTH_SHARE:.0%} of their pixels (first: "
                   f"{first}); check the depth images and their depth scale")
    if stats.frames and n_objects == 0:
        out.append(f"the scene graph has no objects after {stats.frames} frames "
                   f"({stats.detections} detections, {stats.dropped_few_points} dropped for "
                   f"too few depth points)")
    return out


def cosine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cosine similarity of a vector against rows (safe for zero vectors)."""
    na = np.linalg.norm(a) + 1e-12
    nb = np.linalg.norm(b, axis=-1) + 1e-12
    return (b @ a) / (na * nb)


def boxes_iou(box: AABB, mins: np.ndarray, maxs: np.ndarray) -> np.ndarray:
    """3D IoU of one box against many (vectorised)."""
    lo = np.maximum(mins, box.min)
    hi = np.minimum(maxs, box.max)
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=1)
    vol = np.prod(np.clip(maxs - mins, 0.0, None), axis=1)
    union = vol + box.volume - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def pose_change(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """How far the camera moved (m) and turned (deg) between two camera-to-world poses."""
    step = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
    cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return step, float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _compatible(tracks: set[int], track_id: int | None) -> bool:
    """A detection may join an object unless both carry identities and they differ."""
    return track_id is None or not tracks or track_id in tracks


def _tracks_agree(a: set[int], b: set[int]) -> bool:
    return not a or not b or bool(a & b)


class Perception:
    """The incremental object map built from a stream of frames."""

    def __init__(
        self,
        detector: Detector,
        embedder: Embedder,
        map_backend: MapBackend,
        association: AssociationParams | None = None,
        keyframes: KeyframeParams | None = None,
    ) -> None:
        self.detector = detector
        self.embedder = embedder
        self.map = map_backend
        self.assoc = association or AssociationParams()
        self.kf = keyframes or KeyframeParams()
        self.stats = PerceptionStats()
        self.little_depth_sources: list[str] = []  # the first frames counted as such
        self.stage_seconds: dict[str, float] = defaultdict(float)  # detect, embed, lift, associate
        self._objects: dict[int, TrackedObject] = {}
        self._index = AABBGrid(self.assoc.index_cell_m)
        self._last_pose: np.ndarray | None = None
        self._track_owner: dict[int, int] = {}  # detector track id -> object id
        self._next_id = 1
        # every detection as (frame index, object id at association or None when dropped,
        # label, score, box); ids are followed through post-merges (``detection_records``)
        self._detections: list[tuple[int, int | None, str, float, tuple[int, ...]]] = []
        self._merged_into: dict[int, int] = {}

    # -- streaming -----------------------------------------------------------------------
    def add_frame(self, frame: Frame) -> list[int]:
        """Detect and associate one frame; return the object id of each kept detection."""
        self.stats.frames += 1
        self._check_input(frame)
        clock = self.stage_seconds
        t0 = time.perf_counter()
        detections = self.detector.detect(frame)
        t1 = time.perf_counter()
        clock["detect"] += t1 - t0
        if not detections:
            self.stats.frames_without_detections += 1
            return []
        self.stats.detections += len(detections)
        features = self.embedder.embed(frame, detections)
        t2 = time.perf_counter()
        clock["embed"] += t2 - t1
        assigned: list[int] = []
        for det, feat in zip(detections, features):
            t3 = time.perf_counter()
            g = self.map.lift(frame, det, feat)
            t4 = time.perf_counter()
            clock["lift"] += t4 - t3
            if len(g) < self.assoc.min_points:
                self.stats.dropped_few_points += 1
                self._detections.append((frame.index, None, det.label, float(det.score),
                                         tuple(int(v) for v in det.box)))
                continue
            oid = self._associate(frame, det, feat, g)
            self._detections.append((frame.index, oid, det.label, float(det.score),
                                     tuple(int(v) for v in det.box)))
            assigned.append(oid)
            clock["associate"] += time.perf_counter() - t4
        return assigned

    def detection_records(self, kept: set[int]) -> list[dict[str, Any]]:
        """Each frame's detections (``detections.json``): label, score, box and the id of
        the graph object it went into, followed through post-merges; None for one dropped
        (too few points) or whose object was removed as noise."""
        def final(oid: int | None) -> int | None:
            while oid is not None and oid in self._merged_into:
                oid = self._merged_into[oid]
            return oid if oid in kept else None

        frames: dict[int, list[dict[str, Any]]] = {}
        for index, oid, label, score, box in self._detections:
            owner = final(oid)
            frames.setdefault(index, []).append(
                {"object": None if owner is None else str(owner), "label": label,
                 "score": score, "box": list(box)})
        return [{"frame": i, "detections": d} for i, d in sorted(frames.items())]

    def _check_input(self, frame: Frame) -> None:
        """Count what a frame gets wrong; nothing here stops the run: invalid depth is
        a hole (the lift keeps finite depth > 0 only), and after a pose jump association
        still works in the world frame, but the jump is worth reporting."""
        reason = check_rigid(frame.pose, atol=1e-3)
        if reason is not None:  # the readers check too; this covers frames fed from Python
            raise InputError(f"frame {frame.index} ({frame.source or 'in memory'}): the pose "
                             f"is not a rigid camera-to-world transform: {reason}")
        d = frame.depth
        if not np.all(np.isfinite(d)) or (d < 0).any():
            self.stats.frames_with_invalid_depth += 1
        if np.count_nonzero(np.isfinite(d) & (d > 0)) < MIN_VALID_DEPTH_SHARE * d.size:
            self.stats.frames_with_little_depth += 1
            if len(self.little_depth_sources) < 3:
                self.little_depth_sources.append(
                    f"frame {frame.index}" + (f" ({frame.source})" if frame.source else ""))
        prev = self._last_pose
        if prev is not None:
            step, angle = pose_change(prev, frame.pose)
            if step > self.assoc.pose_jump_m or angle > self.assoc.pose_jump_deg:
                self.stats.pose_jumps += 1
        self._last_pose = frame.pose

    def _associate(self, frame: Frame, det: Detection, feat: np.ndarray, g: Gaussians) -> int:
        box = self.map.aabb(g)
        match = self._track_owner.get(det.track_id) if det.track_id is not None else None
        if match is None:  # an identity the detector knows is authoritative; else the score
            match = self._best_match(box, feat, det.track_id)
        if match is None:
            obj = TrackedObject(self._next_id, g, feat.astype(np.float32), box)
            self._objects[obj.id] = obj
            self._index.insert(obj.id, box)
            self._next_id += 1
            self.stats.new_objects += 1
        else:
            obj = self._objects[match]
            n = obj.n_detections
            obj.feature = ((n * obj.feature + feat) / (n + 1)).astype(np.float32)
            obj.gaussians = self.map.merge(obj.gaussians, g)
            obj.aabb = self.map.aabb(obj.gaussians)
            self._index.insert(obj.id, obj.aabb)
            obj.n_detections += 1
            self.stats.merges += 1
        obj.labels[det.label] += 1
        if det.track_id is not None:
            obj.track_ids.add(det.track_id)
            self._track_owner.setdefault(det.track_id, obj.id)
        self._offer_keyframe(obj, frame, det, g)
        return obj.id

    def _best_match(self, box: AABB, feat: np.ndarray, track_id: int | None = None
                    ) -> int | None:
        m = self.assoc.box_margin  # a flat patch seen head-on has a zero-volume box
        ids = np.asarray([i for i in self._index.query(box, 2 * m)
                          if _compatible(self._objects[i].track_ids, track_id)], dtype=np.int64)
        if len(ids) == 0:
            return None
        objs = [self._objects[i] for i in ids]
        mins = np.stack([o.aabb.min for o in objs])
        maxs = np.stack([o.aabb.max for o in objs])
        iou = boxes_iou(AABB(box.min - m, box.max + m), mins - m, maxs + m)
        overlapping = iou > 0
        if not overlapping.any():
            return None
        feats = np.stack([objs[i].feature for i in np.nonzero(overlapping)[0]])
        s = self.assoc.lambda_geo * iou[overlapping] + (1 - self.assoc.lambda_geo) * cosine(
            feat, feats
        )
        best = int(np.argmax(s))
        if s[best] < self.assoc.delta_s:
            return None
        return int(ids[overlapping][best])

    def _offer_keyframe(self, obj: TrackedObject, frame: Frame, det: Detection,
                        g: Gaussians) -> None:
        if det.score < self.kf.min_score:
            return
        cand = KeyframeCandidate(det.area, frame.index, det.score, det.mask,
                                 np.asarray(frame.pose))
        if self._push_keyframe(obj, cand) and self.kf.selection == "coverage":
            # only a kept candidate's surface is ever compared
            cand.voxels = surface_voxels(g.means, self.kf.coverage_voxel_m)

    def _push_keyframe(self, obj: TrackedObject, cand: KeyframeCandidate) -> bool:
        """Keep the ``candidates`` largest-mask detections (a min-heap by area) from views
        that differ (``min_view_change_m`` / ``_deg``): neighbouring frames of a scan show
        the same parts from the same side, while other views show the parts one hides.
        Whether ``cand`` was kept."""
        near = [k for k in obj.keyframes if self._same_view(k, cand)]
        if near:
            if not all(cand > k for k in near):
                return False
            # a better view of the same moment
            obj.keyframes = [k for k in obj.keyframes if all(k is not n for n in near)]
            heapq.heapify(obj.keyframes)
            heapq.heappush(obj.keyframes, cand)
            return True
        if len(obj.keyframes) < max(self.kf.candidates, self.kf.count):
            heapq.heappush(obj.keyframes, cand)
            return True
        if cand > obj.keyframes[0]:
            heapq.heapreplace(obj.keyframes, cand)
            return True
        return False

    def _same_view(self, a: KeyframeCandidate, b: KeyframeCandidate) -> bool:
        if a.pose is None or b.pose is None:
            return False
        step, turn = pose_change(a.pose, b.pose)
        return step < self.kf.min_view_change_m and turn < self.kf.min_view_change_deg

    def keyframe_indices(self) -> set[int]:
        """Frame indices some object currently holds as a key frame candidate."""
        return {c.frame_index for o in self._objects.values() for c in o.keyframes}

    # -- results -------------------------------------------------------------------------
    @property
    def n_mapped(self) -> int:
        """Objects in the map now (before noise removal and post-merge): what the
        association searches, so what its cost grows with."""
        return len(self._objects)

    def objects(self) -> list[TrackedObject]:
        """Mapped objects after noise removal and post-merge of duplicates, each with its
        ``count`` key frames chosen from its candidates (the map keeps the candidates, so
        more frames can follow)."""
        kept = [o for o in self._objects.values() if o.n_detections >= self.assoc.min_detections]
        self.stats.removed_noise = len(self._objects) - len(kept)
        return [replace(o, keyframes=select_keyframes(o.keyframes, self.kf))
                for o in self._post_merge(kept)]

    def _post_merge(self, objs: list[TrackedObject]) -> list[TrackedObject]:
        """Merge objects that mostly contain one another and look alike."""
        objs = sorted(objs, key=lambda o: -o.aabb.volume)
        merged = True
        while merged:
            merged = False
            for i, big in enumerate(objs):
                for small in objs[i + 1:]:
                    inter = AABB(np.maximum(big.aabb.min, small.aabb.min),
                                 np.minimum(big.aabb.max, small.aabb.max))
                    ratio = inter.volume / max(small.aabb.volume, 1e-12)
                    cos = float(cosine(big.feature, small.feature[None])[0])
                    if ratio > self.assoc.merge_overlap and cos > self.assoc.merge_cosine \
                            and _tracks_agree(big.track_ids, small.track_ids):
                        self._absorb(big, small)
                        objs.remove(small)
                        self.stats.post_merged += 1
                        merged = True
                        break
                if merged:
                    break
        return sorted(objs, key=lambda o: o.id)

    def _absorb(self, big: TrackedObject, small: TrackedObject) -> None:
        n, m = big.n_detections, small.n_detections
        big.feature = ((n * big.feature + m * small.feature) / (n + m)).astype(np.float32)
        big.gaussians = self.map.merge(big.gaussians, small.gaussians)
        big.aabb = self.map.aabb(big.gaussians)
        big.n_detections = n + m
        big.labels.update(small.labels)
        big.track_ids |= small.track_ids
        for cand in small.keyframes:
            self._push_keyframe(big, cand)
        # the map holds the merged object only: a later objects() call (the builder's
        # finish after a count, or more streamed frames) must not absorb it again
        del self._objects[small.id]
        self._merged_into[small.id] = big.id
        self._index.remove(small.id)
        self._index.insert(big.id, big.aabb)
        for track, owner in self._track_owner.items():
            if owner == small.id:
                self._track_owner[track] = big.id
