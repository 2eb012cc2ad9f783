"""The method's own computations on hand-made inputs: association, key frames, joints,
material field and mass, object relations."""

from __future__ import annotations

import numpy as np
import pytest

from physgraph_core.interfaces import Detector, Embedder
from physgraph_core.pipeline.articulation import axis_angle, lift_joint, line_distance, most_consistent
from physgraph_core.pipeline.keyframes import KeyframeCandidate, select_keyframes
from physgraph_core.pipeline.material_field import propagate_hidden, voxel_field, voxel_grid
from physgraph_core.pipeline.params import AssociationParams, KeyframeParams
from physgraph_core.pipeline.perception import Perception
from physgraph_core.pipeline.relations import object_edges
from physgraph_core.registry import load_registry
from physgraph_core.types import (
    AABB, Detection, Frame, Gaussians, Intrinsics, Joint, ObjectNode, PartAnswer, PartView,
)

K = Intrinsics(40, 30, 40.0, 40.0, 19.5, 14.5)


def _frame(index: int, depth: float = 2.0) -> Frame:
    return Frame(index, np.full((30, 40, 3), 128, np.uint8), np.full((30, 40), depth, np.float32),
                 K, np.eye(4))


class _Boxes(Detector):
    """Two fixed masks per frame; the second one grows with the frame index."""

    def detect(self, frame: Frame) -> list[Detection]:
        a = np.zeros((30, 40), bool)
        a[5:15, 5:15] = True
        b = np.zeros((30, 40), bool)
        b[5:15 + frame.index, 25:35] = True
        return [Detection(a, "left", 0.9, Detection.box_of(a)),
                Detection(b, "right", 0.9, Detection.box_of(b))]


class _Fixed(Embedder):
    def __init__(self, vecs: list[np.ndarray]) -> None:
        self.vecs = vecs

    @property
    def dim(self) -> int:
        return 2

    def embed(self, frame, detections):  # type: ignore[no-untyped-def]
        return np.stack(self.vecs[: len(detections)]).astype(np.float32)


def _perception(vecs: list[np.ndarray], **assoc: float) -> Perception:
    gmap = load_registry().create("map", {"name": "gaussian", "stride": 1})
    return Perception(_Boxes(), _Fixed(vecs), gmap, AssociationParams(**assoc),
                      KeyframeParams(count=3, min_view_change_m=0.0, min_view_change_deg=0.0))


def test_association_merges_overlapping_and_keeps_separate_objects() -> None:
    p = _perception([np.array([1.0, 0.0]), np.array([0.0, 1.0])])
    for i in range(5):
        p.add_frame(_frame(i))
    objs = p.objects()
    assert len(objs) == 2
    assert all(o.n_detections == 5 for o in objs)
    right = next(o for o in objs if o.label == "right")
    # key frames: the 3 largest masks (the right mask grows with the frame index)
    assert sorted(k.frame_index for k in right.keyframes) == [2, 3, 4]


def test_key_frames_come_from_different_views() -> None:
    """Of neighbouring views only the largest mask stays; other views take the other
    slots (the camera moves 0.1 m per frame here; views 0.25 m apart differ)."""
    from physgraph_core.pipeline.perception import TrackedObject

    p = _perception([np.array([1.0, 0.0]), np.array([0.0, 1.0])])
    p.kf = KeyframeParams(count=3, min_view_change_m=0.25, min_view_change_deg=15.0,
                          candidates=3)
    obj = TrackedObject(1, None, np.zeros(2), None)  # type: ignore[arg-type]
    mask = np.zeros((2, 2), bool)
    areas = {0: 50, 1: 80, 2: 70, 5: 40, 6: 45, 9: 30, 12: 10}
    for frame, area in areas.items():
        pose = np.eye(4)
        pose[0, 3] = 0.1 * frame
        p._push_keyframe(obj, KeyframeCandidate(area, frame, 1.0, mask, pose))
    # 0-2 are one view (1 is its best mask); 5-6 another (6); 9 alone; 12 too small
    assert sorted(k.frame_index for k in obj.keyframes) == [1, 6, 9]


def _candidate(area: int, frame: int, voxels: range | np.ndarray | None) -> KeyframeCandidate:
    keys = None if voxels is None else np.asarray(voxels, dtype=np.int64)
    return KeyframeCandidate(area, frame, 1.0, np.zeros((2, 2), bool), np.eye(4), keys)


def test_coverage_key_frames_add_the_views_that_show_unseen_surface() -> None:
    # A: the largest view, of the middle (voxels 0-99); B: a bit less of the same;
    # C: a smaller view of one end (100-149); D: 30 voxels of the middle, 10 of the
    # other end; E: no lifted points recorded
    a, b, c = _candidate(100, 0, range(100)), _candidate(90, 1, range(90)), \
        _candidate(50, 2, range(100, 150))
    d = _candidate(40, 3, np.r_[0:30, 150:160])
    e = _candidate(95, 4, None)
    pool = [d, b, e, a, c]

    def pick(n: int, how: str) -> list[int]:
        return [k.frame_index for k in select_keyframes(pool, KeyframeParams(count=n,
                                                                             selection=how))]

    assert pick(2, "largest") == [0, 4]
    assert pick(2, "coverage") == [0, 2]
    assert pick(3, "coverage") == [0, 2, 3]
    assert pick(4, "coverage") == [0, 2, 3, 4]  # no gain left: the larger mask first
    assert pick(9, "coverage") == [0, 4, 1, 2, 3]  # fewer candidates than count: all
    with pytest.raises(ValueError, match="selection"):
        pick(2, "random")


def test_surface_voxels_count_distinct_voxels_wherever_the_map_lies() -> None:
    from physgraph_core.pipeline.keyframes import surface_voxels

    cube = np.stack(np.meshgrid(*[np.arange(3) * 0.05 + 0.01] * 3, indexing="ij"), -1).reshape(-1, 3)
    near = surface_voxels(np.r_[cube, cube + 0.001], 0.05)
    assert len(near) == 27 and np.all(np.diff(near) > 0)
    for origin in ([-3.0, 2.0, -0.5], [512_000.0, 5_400_000.0, 80.0]):  # a room; UTM metres
        assert len(surface_voxels(cube + origin, 0.05)) == 27


def test_objects_get_count_key_frames_while_the_map_keeps_its_candidates() -> None:
    """Reading the map selects key frames without losing candidates: frames that follow
    are still ranked against all of them."""
    p = _perception([np.array([1.0, 0.0]), np.array([0.0, 1.0])])
    p.kf = KeyframeParams(count=2, min_view_change_m=0.0, min_view_change_deg=0.0,
                          candidates=4)
    for i in range(5):
        p.add_frame(_frame(i))
    right = next(o for o in p.objects() if o.label == "right")
    assert len(right.keyframes) == 2 and right.keyframes[0].frame_index == 4
    pooled = next(o for o in p._objects.values() if o.label == "right")
    assert sorted(k.frame_index for k in pooled.keyframes) == [1, 2, 3, 4]
    assert all(k.voxels is not None and len(k.voxels) > 0 for k in pooled.keyframes)


def test_score_below_delta_s_starts_a_new_object() -> None:
    # same place, orthogonal features: S = lambda * IoU + 0 < delta_s when lambda * 1 < delta_s
    p = _perception([np.array([1.0, 0.0])] * 2, lambda_geo=0.2, delta_s=0.25, min_detections=1)
    p.add_frame(_frame(0))
    p.embedder = _Fixed([np.array([0.0, 1.0])] * 2)
    p.add_frame(_frame(0))
    assert len(p._objects) == 4
    p2 = _perception([np.array([1.0, 0.0])] * 2, lambda_geo=0.3, delta_s=0.25, min_detections=1)
    p2.add_frame(_frame(0))
    p2.embedder = _Fixed([np.array([0.0, 1.0])] * 2)
    p2.add_frame(_frame(0))  # IoU = 1 -> S = 0.3 >= 0.25: merged
    assert len(p2._objects) == 2


def test_running_feature_mean_follows_detection_count() -> None:
    p = _perception([np.array([1.0, 0.0]), np.array([0.0, 1.0])], min_detections=1)
    p.add_frame(_frame(0))
    p.embedder = _Fixed([np.array([0.6, 0.8]), np.array([0.0, 1.0])])
    p.add_frame(_frame(0))
    left = next(o for o in p._objects.values() if o.label == "left")
    np.testing.assert_allclose(left.feature, [(1.0 + 0.6) / 2, 0.8 / 2], atol=1e-6)


def _view() -> PartView:
    verts = np.array([[0, 0], [10, 0], [10, 20], [0, 20]], float)
    v3 = np.array([[0, 0, 0], [0.5, 0, 0], [0.5, 0, 1.0], [0, 0, 1.0]])
    edges = np.roll(v3, -1, 0) - v3
    edges /= np.linalg.norm(edges, axis=1, keepdims=True)
    return PartView(0, np.ones((2, 2), bool), verts, v3, edges, np.array([0.25, 0, 0.5]),
                    np.array([0, -1.0, 0]), (0.5, 1.0), np.zeros(3), 100)


def test_lift_joint_from_vertices_normal_and_edges() -> None:
    box = AABB(np.zeros(3), np.array([0.5, 0.4, 1.0]))
    rev = lift_joint(_view(), PartAnswer(0, "door", "revolute", hinge=(0, 3)), box)
    assert rev is not None and rev.type == "revolute"
    np.testing.assert_allclose(rev.axis, [0, 0, 1]) and np.testing.assert_allclose(rev.origin, 0)
    pri = lift_joint(_view(), PartAnswer(0, "drawer", "prismatic"), box)
    assert pri is not None
    np.testing.assert_allclose(pri.axis, [0, -1, 0])
    assert pri.limits[1] == pytest.approx(0.8 * 0.4)
    slide = lift_joint(_view(), PartAnswer(0, "window", "prismatic", slide_edge=0), box)
    assert slide is not None
    np.testing.assert_allclose(slide.axis, [1, 0, 0])
    assert lift_joint(_view(), PartAnswer(0, "door", "revolute", hinge=(0, 9)), box) is None
    assert lift_joint(_view(), PartAnswer(0, "door", "revolute", hinge=(1, 1)), box) is None


def test_line_distance_and_axis_angle() -> None:
    assert line_distance(np.zeros(3), np.array([0, 0, 1.0]), np.array([1.0, 0, 0]),
                         np.array([0, 1.0, 0])) == pytest.approx(1.0)
    assert line_distance(np.zeros(3), np.array([0, 0, 1.0]), np.array([0, 2.0, 5]),
                         np.array([0, 0, -1.0])) == pytest.approx(2.0)
    assert np.degrees(axis_angle(np.array([0, 0, 1.0]), np.array([0, 0, -1.0]))) == pytest.approx(0, abs=1e-6)


def test_most_consistent_rejects_the_outlier() -> None:
    good = [Joint("revolute", np.array([0, 0, 1.0]), np.array([x, 0, 0]), (0, 1)) for x in (0, 0.01, 0.02)]
    bad = Joint("revolute", np.array([1.0, 0, 0]), np.array([3.0, 0, 0]), (0, 1))
    best = most_consistent([bad, *good])
    assert best is not bad


def _cube_gaussians(n_side: int = 12, size: float = 0.2) -> Gaussians:
    """Gaussians filling a solid cube, so its mass is volume x density."""
    ax = (np.arange(n_side) + 0.5) / n_side * size
    pts = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    s = (size / n_side / 2) ** 2
    n = len(pts)
    return Gaussians(pts.astype(np.float32), np.tile(np.eye(3, dtype=np.float32) * s, (n, 1, 1)),
                     np.ones(n, np.float32), np.zeros((n, 3), np.float32), np.ones((n, 1), np.float32))


def test_voxel_field_mass_of_a_solid_cube() -> None:
    g = _cube_gaussians()
    box = AABB(np.zeros(3), np.full(3, 0.2))
    centers, vol = voxel_grid(box, 64)
    assert len(centers) == 64 and vol == pytest.approx(0.2 ** 3 / 64)
    labels = np.zeros(len(g), np.int64)
    labels[g.means[:, 0] > 0.1] = 1  # two materials, half the cube each
    occ, lab, vol = voxel_field(g, labels, 2, box, 64)
    assert len(occ) == 64
    assert (lab == 1).sum() == 32
    rho = np.array([1000.0, 3000.0])
    assert vol * rho[lab].sum() == pytest.approx(0.2 ** 3 * 2000.0)


def test_hidden_gaussians_take_the_most_similar_neighbour_material() -> None:
    g = _cube_gaussians(4)
    g.features = np.zeros((len(g), 2), np.float32)
    g.features[:, 0] = 1.0
    g.features[g.means[:, 2] > 0.1] = [0.0, 1.0]
    labels = np.full(len(g), -1)
    top = g.means[:, 2] > 0.1
    seen = np.nonzero(g.means[:, 0] < 0.06)[0]
    labels[seen] = np.where(top[seen], 1, 0)
    out = propagate_hidden(g, labels, k=8, fallback=0)
    assert (out >= 0).all()
    assert (out[top] == 1).mean() > 0.9 and (out[~top] == 0).mean() > 0.9


def _obj(oid: str, lo: list[float], hi: list[float]) -> ObjectNode:
    return ObjectNode(oid, oid, AABB(np.array(lo, float), np.array(hi, float)), 1.0)


def test_mst_edges_are_labelled_by_the_rule_reasoner() -> None:
    reasoner = load_registry().create("reasoner", {"name": "rules"})
    table = _obj("table", [0, 0, 0], [1, 1, 0.75])
    mug = _obj("mug", [0.4, 0.4, 0.75], [0.5, 0.5, 0.85])
    chair = _obj("chair", [2.0, 0, 0], [2.5, 0.5, 0.9])
    edges = object_edges([table, mug, chair], reasoner, np.array([0, 0, 1.0]))
    assert len(edges) == 2
    rel = {(e.source, e.target): e.relation for e in edges}
    assert rel.get(("mug", "table")) == "on"
    assert any("chair" in k for k in rel)


def test_objects_is_idempotent_after_a_post_merge() -> None:
    """A duplicate absorbed by the post-merge leaves the map, so asking for the objects
    again (a count, then the builder's finish) does not absorb it a second time."""
    from physgraph_core.pipeline.perception import TrackedObject

    p = _perception([np.array([1.0, 0.0]), np.array([0.0, 1.0])])
    g1 = np.linspace(0, 1, 6)
    grid = np.stack(np.meshgrid(g1, g1, g1), -1)
    pts = grid.reshape(-1, 3).astype(np.float32)
    n = len(pts)

    def gaussians(points: np.ndarray) -> Gaussians:
        return Gaussians(points, np.repeat(np.eye(3, dtype=np.float32)[None] * 1e-4, len(points), 0),
                         np.full(len(points), 0.5, np.float32), np.zeros((len(points), 3), np.float32),
                         np.tile(np.array([1.0, 0.0], np.float32), (len(points), 1)))

    feat = np.array([1.0, 0.0], np.float32)
    for oid, g in ((1, gaussians(pts)), (2, gaussians(pts[: n // 2]))):
        obj = TrackedObject(oid, g, feat.copy(), p.map.aabb(g), n_detections=3)
        p._objects[oid] = obj
        p._index.insert(oid, obj.aabb)
    first = [(o.id, o.n_detections, len(o.gaussians)) for o in p.objects()]
    second = [(o.id, o.n_detections, len(o.gaussians)) for o in p.objects()]
    assert first == [(1, 6, first[0][2])] and second == first
    assert p.stats.post_merged == 1


def test_part_label_ties_go_to_the_view_that_shows_the_part_largest() -> None:
    """One key frame sees an oven front edge-on (knob-sized), another whole: with one
    vote each, the whole view's label wins, whatever the order of the key frames."""
    from types import SimpleNamespace

    from physgraph_core.pipeline.articulation import PartObservation, PartTrack, majority_label
    from physgraph_core.types import PartAnswer

    def obs(label: str, extent: tuple[float, float]) -> PartObservation:
        return PartObservation(SimpleNamespace(extent_2d=extent),  # type: ignore[arg-type]
                               PartAnswer(0, label, "fixed"), None, np.zeros((0, 3)))

    edge_on, whole = obs("knob", (0.05, 0.04)), obs("door", (0.7, 0.45))
    assert majority_label(PartTrack([edge_on, whole])) == "door"
    assert majority_label(PartTrack([whole, edge_on])) == "door"
    # a real majority still wins over size
    assert majority_label(PartTrack([obs("knob", (0.05, 0.05)), obs("knob", (0.06, 0.05)),
                                     whole])) == "knob"


def test_a_knob_on_its_panel_is_not_the_panel_but_a_half_seen_door_is_the_door() -> None:
    from types import SimpleNamespace

    from physgraph_core.pipeline.articulation import PartObservation, group_parts
    from physgraph_core.types import PartAnswer

    def obs(label: str, lo, hi, step: float = 0.01) -> PartObservation:
        xs, zs = np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step)
        pts = np.array([[x, 0.0, z] for x in xs for z in zs])
        extent = (hi[0] - lo[0], hi[1] - lo[1])
        return PartObservation(SimpleNamespace(extent_2d=extent, area_px=len(pts),  # type: ignore[arg-type]
                                               normal=np.array([0.0, -1.0, 0.0])),
                               PartAnswer(0, label, "fixed"), None, pts)

    panel = obs("front", (0.0, 0.0), (0.7, 0.6))
    knobs = [obs("knob", (x, 0.45), (x + 0.05, 0.5), 0.005) for x in (0.1, 0.3, 0.5)]
    tracks = group_parts([panel, *knobs, obs("knob", (0.1, 0.45), (0.15, 0.5), 0.005)])
    sizes = sorted(len(t.observations) for t in tracks)
    assert sizes == [1, 1, 1, 2]  # the panel alone; the first knob seen twice
    half_door = obs("door", (0.0, 0.0), (0.35, 0.6))
    assert len(group_parts([panel, half_door])) == 1

