"""Perception at scale and in streams: the spatial index, the streaming builder, the
oracle and baseline detectors, and lazy ground-truth ids."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.pipeline.params import AssociationParams, PipelineParams
from physgraph_core.pipeline.run import Components, SceneGraphBuilder, build_scene_graph
from physgraph_core.pipeline.spatial_index import AABBGrid
from physgraph_core.registry import load_registry
from physgraph_core.scene_io import graph_to_dict, load_graph
from physgraph_core.types import AABB
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource


def _box(lo, hi) -> AABB:
    return AABB(np.asarray(lo, float), np.asarray(hi, float))


def test_grid_query_is_a_superset_of_the_overlapping_boxes() -> None:
    rng = np.random.default_rng(0)
    grid = AABBGrid(0.5)
    boxes = {}
    for i in range(300):
        lo = rng.uniform(-10, 10, 3)
        boxes[i] = _box(lo, lo + rng.uniform(0.05, 1.5, 3))
        grid.insert(i, boxes[i])
    for _ in range(200):
        lo = rng.uniform(-10, 10, 3)
        q = _box(lo, lo + rng.uniform(0.05, 1.0, 3))
        found = set(grid.query(q))
        overlapping = {i for i, b in boxes.items()
                       if np.all(b.min <= q.max) and np.all(q.min <= b.max)}
        assert overlapping <= found
        assert len(found) < 40  # only the neighbourhood, not the 300 boxes


def test_grid_moves_and_removes_boxes() -> None:
    grid = AABBGrid(1.0)
    grid.insert(1, _box([0, 0, 0], [0.5, 0.5, 0.5]))
    assert grid.query(_box([0.1, 0.1, 0.1], [0.2, 0.2, 0.2])) == [1]
    grid.insert(1, _box([5, 5, 5], [5.5, 5.5, 5.5]))  # moved
    assert grid.query(_box([0.1, 0.1, 0.1], [0.2, 0.2, 0.2])) == []
    assert grid.query(_box([5.1, 5.1, 5.1], [5.2, 5.2, 5.2])) == [1]
    grid.insert(2, _box([-1e4, -1e4, -1e4], [1e4, 1e4, 1e4]))  # too many cells: "large"
    assert grid.query(_box([50, 50, 50], [51, 51, 51])) == [2]
    grid.remove(1)
    grid.remove(2)
    assert len(grid) == 0 and grid.query(_box([5.1, 5.1, 5.1], [5.2, 5.2, 5.2])) == []


def _components(detector: str = "geometric") -> Components:
    reg = load_registry()
    return Components(reg.create("detector", {"name": detector}),
                      reg.create("embedder", {"name": "color_hist"}),
                      reg.create("map", {"name": "gaussian"}),
                      reg.create("part_segmenter", {"name": "geometric"}),
                      reg.create("reasoner", {"name": "rules"}))


def _comparable(graph) -> dict:
    d = graph_to_dict(graph)
    d.pop("provenance", None)
    return d


def test_index_gives_the_same_map_as_comparing_every_object(small_scene: Path) -> None:
    """A grid cell bigger than the scene puts every object in one cell: brute force."""
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    a = build_scene_graph(src, _components(), PipelineParams(), progress=False)
    brute = PipelineParams(association=AssociationParams(index_cell_m=1e3))
    b = build_scene_graph(src, _components(), brute, progress=False)
    assert _comparable(a) == _comparable(b)
    assert a.objects


def test_streaming_builder_equals_the_batch_run(small_scene: Path) -> None:
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    batch = build_scene_graph(src, _components(), PipelineParams(), progress=False)
    builder = SceneGraphBuilder(_components(), PipelineParams(), up=src.up)  # no lookup
    kept = []
    for frame in src:  # frames arrive one at a time, as from a camera
        builder.add_frame(frame)
        kept.append(len(builder._kept))
    stream = builder.finish()
    assert _comparable(stream) == _comparable(batch)
    n_objects = len(builder.perception._objects)
    cands = PipelineParams().keyframes.candidates
    assert max(kept) <= cands * n_objects  # only frames held as candidates stay in memory


def test_streaming_builder_refuses_a_repeated_frame(small_scene: Path) -> None:
    from physgraph_core.errors import InputError

    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    builder = SceneGraphBuilder(_components())
    builder.add_frame(src.frame(0))
    builder.add_frame(src.frame(1))
    with pytest.raises(InputError, match="frame 0"):
        builder.add_frame(src.frame(0))


def test_oracle_detects_every_visible_gt_object_with_its_label(small_scene: Path) -> None:
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    gt = load_graph(small_scene / "gt" / "scene_graph.json")
    labels = {o.id: o.label for o in gt.objects}
    oracle = load_registry().create("detector", {"name": "oracle", "min_pixels": 20})
    frame = src.frame(2)
    dets = oracle.detect(frame)
    ids, counts = np.unique(frame.gt_instances[frame.gt_instances > 0], return_counts=True)
    assert len(dets) == int((counts >= 20).sum()) > 0
    for det in dets:
        oid = int(np.unique(frame.gt_instances[det.mask])[0])
        assert np.array_equal(det.mask, frame.gt_instances == oid)
        assert det.label == labels[str(oid)]


def test_oracle_run_turns_gt_ids_on_and_geometric_run_off(small_scene: Path) -> None:
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    graph = build_scene_graph(src, _components("oracle"), PipelineParams(), progress=False)
    assert src.load_gt_ids and src.frame(0).gt_instances is not None
    assert {o.label for o in graph.objects} >= {"cabinet", "table"}
    build_scene_graph(src, _components("geometric"), PipelineParams(), progress=False)
    assert not src.load_gt_ids and src.frame(0).gt_instances is None


def test_connected_components_baseline_splits_at_depth_edges() -> None:
    """Two boxes in front of a wall: three components, split exactly at the depth jumps;
    where a box touches the wall with no jump it is merged (the baseline's weakness)."""
    from physgraph_core.types import Frame, Intrinsics

    K = Intrinsics(80, 60, 60.0, 60.0, 39.5, 29.5)
    depth = np.full((60, 80), 3.0, np.float32)
    depth[10:30, 10:30] = 1.5
    depth[35:55, 45:75] = 2.0
    depth[0:5, 0:80] = 0.0  # a band with no depth
    frame = Frame(0, np.zeros((60, 80, 3), np.uint8), depth, K, np.eye(4))
    det = load_registry().create("detector", {"name": "connected_components", "scale": 1.0})
    dets = det.detect(frame)
    assert len(dets) == 3
    masks = np.stack([d.mask for d in dets])
    assert masks.sum(axis=0).max() == 1  # disjoint
    near = next(d for d in dets if d.mask[20, 20])
    assert near.mask[12:28, 12:28].all() and not near.mask[40, 60] and not near.mask[2, 2]
    touching = depth.copy()
    touching[10:30, 10:30] = np.linspace(1.5, 3.0, 20)[None, :]  # a ramp into the wall
    dets = det.detect(Frame(0, frame.rgb, touching, K, np.eye(4)))
    assert len(dets) == 2


def test_bad_frames_are_handled_and_counted(small_scene: Path) -> None:
    """NaN and negative depth, a frame with no depth at all, a one-pixel mask and a pose
    jump: the stream goes on, and each is counted in the perception stats."""
    import dataclasses

    from physgraph_core.interfaces import Detector
    from physgraph_core.pipeline.perception import Perception
    from physgraph_core.types import Detection

    class PlusOnePixel(Detector):
        def __init__(self, inner: Detector) -> None:
            self.inner = inner

        def detect(self, frame):  # type: ignore[no-untyped-def]
            found = self.inner.detect(frame)
            if not found:
                return []
            dots = np.zeros(frame.depth.shape, bool)
            dots[5, 5] = True
            return [*found, Detection(dots, "dot", 0.9, Detection.box_of(dots))]

    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    reg = load_registry()
    p = Perception(PlusOnePixel(reg.create("detector", {"name": "geometric"})),
                   reg.create("embedder", {"name": "color_hist"}),
                   reg.create("map", {"name": "gaussian"}))
    frames = [src.frame(i) for i in range(len(src))]
    holes = frames[1].depth.copy()
    holes[:, :40] = np.nan
    holes[:10] = -1.0
    frames[1] = dataclasses.replace(frames[1], depth=holes)
    frames[2] = dataclasses.replace(frames[2], depth=np.zeros_like(frames[2].depth))
    jumped = frames[4].pose.copy()
    jumped[:3, 3] += [3.0, 0.0, 0.0]
    frames[4] = dataclasses.replace(frames[4], pose=jumped)
    for f in frames:
        p.add_frame(f)
    s = p.stats
    assert s.frames == len(frames)
    assert s.frames_with_invalid_depth == 1
    assert s.frames_without_detections >= 1  # the frame with no depth
    assert s.dropped_few_points >= len(frames) - 2  # the one-pixel masks
    assert s.pose_jumps == 2  # into the jumped pose and back out of it
    assert p.objects()
    for obj in p.objects():
        assert np.isfinite(obj.gaussians.means).all()


def test_track_ids_keep_touching_look_alike_objects_apart() -> None:
    """Two same-coloured boxes side by side overlap in space and look alike, so feature
    association fuses them; with different track ids (an oracle's) it never does."""
    from physgraph_core.interfaces import Detector
    from physgraph_core.pipeline.perception import Perception
    from physgraph_core.types import Detection, Frame, Intrinsics

    K = Intrinsics(60, 40, 50.0, 50.0, 29.5, 19.5)

    class Two(Detector):
        def __init__(self, tracks: bool) -> None:
            self.tracks = tracks

        def detect(self, frame):  # type: ignore[no-untyped-def]
            a = np.zeros((40, 60), bool)
            a[10:30, 5:30] = True
            b = np.zeros((40, 60), bool)
            b[10:30, 30:55] = True
            return [Detection(m, "box", 0.9, Detection.box_of(m), (i + 1) if self.tracks else None)
                    for i, m in enumerate((a, b))]

    reg = load_registry()
    counts = {}
    for tracks in (False, True):
        p = Perception(Two(tracks), reg.create("embedder", {"name": "color_hist"}),
                       reg.create("map", {"name": "gaussian", "stride": 1}),
                       AssociationParams(box_margin=0.05))
        for i in range(3):
            frame = Frame(i, np.full((40, 60, 3), 90, np.uint8),
                          np.full((40, 60), 2.0, np.float32), K, np.eye(4))
            p.add_frame(frame)
        counts[tracks] = len(p.objects())
    assert counts == {False: 1, True: 2}


def test_a_known_track_id_joins_its_object_even_without_overlap() -> None:
    """An object seen in two places that never overlap (a big camera jump) stays one
    object when the detector says it is the same track; without the id it splits."""
    from physgraph_core.interfaces import Detector
    from physgraph_core.pipeline.perception import Perception
    from physgraph_core.types import Detection, Frame, Intrinsics

    K = Intrinsics(60, 40, 50.0, 50.0, 29.5, 19.5)

    class One(Detector):
        def __init__(self, track: int | None) -> None:
            self.track = track

        def detect(self, frame):  # type: ignore[no-untyped-def]
            m = np.zeros((40, 60), bool)
            m[10:30, 20:40] = True
            return [Detection(m, "box", 0.9, Detection.box_of(m), self.track)]

    reg = load_registry()
    counts = {}
    for track in (None, 7):
        p = Perception(One(track), reg.create("embedder", {"name": "color_hist"}),
                       reg.create("map", {"name": "gaussian", "stride": 1}),
                       AssociationParams(min_detections=1))
        for i, x in enumerate((0.0, 0.0, 5.0, 5.0)):  # the pose jumps 5 m sideways
            pose = np.eye(4)
            pose[0, 3] = x
            p.add_frame(Frame(i, np.full((40, 60, 3), 90, np.uint8),
                              np.full((40, 60), 2.0, np.float32), K, pose))
        counts[track] = len(p.objects())
    assert counts == {None: 2, 7: 1}


def test_every_detection_is_recorded_with_the_object_it_joined(small_scene: Path) -> None:
    """``detections.json``'s records: one per detection, and each graph object's count of
    records is its ``n_detections`` (ids followed through post-merges)."""
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    records: list[dict] = []
    graph = build_scene_graph(src, _components(), PipelineParams(), progress=False,
                              detections=records)
    flat = [d for f in records for d in f["detections"]]
    assert len(flat) == graph.provenance["perception"]["detections"]
    assert [f["frame"] for f in records] == sorted({f["frame"] for f in records})
    counts = Counter(d["object"] for d in flat)
    assert set(counts) - {None} <= {o.id for o in graph.objects}
    for obj in graph.objects:
        assert counts[obj.id] == obj.n_detections, obj.label
    for d in flat:
        x0, y0, x1, y1 = d["box"]
        assert 0 <= x0 < x1 and 0 <= y0 < y1 and 0.0 <= d["score"] <= 1.0
