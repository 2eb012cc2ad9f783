"""Part segmenters: the ground-truth ``oracle`` and the ONNX ``sam`` automatic masks.

The ``sam`` tests run the real loading code on the tiny models of
``fixtures_part_segmenters`` (a point decoder whose answer to a point is known), so the
expected parts are computed here independently of the segmenter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.registry import load_registry
from physgraph_core.testing import check_part_segmenter, synthetic_frame
from physgraph_core.testing.synthetic import (
    CABINET_ID,
    PART_IDS,
    synthetic_intrinsics,
    synthetic_pose,
)
from physgraph_core.types import Frame

from fixtures_part_segmenters import POINT_MASKS


def _frame(h: int = 120, w: int = 160, *, index: int = 0, instances=None, parts=None,
           source: str = "test:frame") -> Frame:
    rng = np.random.default_rng(0)
    return Frame(index=index, rgb=rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
                 depth=np.full((h, w), 2.0, np.float32), intrinsics=synthetic_intrinsics(w, h),
                 pose=synthetic_pose(), source=source, gt_instances=instances, gt_parts=parts)


# --- geometric ----------------------------------------------------------------------------


def _ridge(h: int = 120, w: int = 120) -> Frame:
    """A ridge: two faces tilted 40 degrees either way about row 60, one colour."""
    K = synthetic_intrinsics(w, h)
    rows = np.arange(h)[:, None] * np.ones((1, w))
    depth = 2.0 + np.abs(rows - 60) * (2.0 / K.fy) * np.tan(np.radians(40.0))
    return Frame(index=0, rgb=np.full((h, w, 3), 150, np.uint8),
                 depth=depth.astype(np.float32), intrinsics=K, pose=synthetic_pose())


def test_geometric_parts_do_not_join_through_the_gap_a_crease_leaves_at_the_outline():
    # a drawer front under the top: normals are undefined on the mask's outline, so the
    # crease edge stops one pixel short of it on both sides and the faces would join
    # round its ends
    frame = _ridge()
    mask = np.zeros(frame.depth.shape, bool)
    mask[10:-10, 10:-10] = True
    reg = load_registry()
    faces = reg.create("part_segmenter", {"name": "geometric"}).segment(frame, mask)
    assert len(faces) == 2 and sum(int(f.sum()) for f in faces) == mask.sum()  # none lost
    assert all(not (f[:59].any() and f[62:].any()) for f in faces)  # one side each
    leaky = reg.create("part_segmenter", {"name": "geometric", "close_edges_px": 0})
    assert len(leaky.segment(frame, mask)) == 1


def test_geometric_closing_keeps_a_face_two_pixels_wide():
    # the ridge's lower face two rows tall (a table top's front edge): widening the
    # whole crease ate the face, and the top absorbed its pixels
    frame = _ridge()
    mask = np.zeros(frame.depth.shape, bool)
    mask[10:63, 10:-10] = True
    faces = load_registry().create("part_segmenter", {"name": "geometric"}).segment(frame, mask)
    assert len(faces) == 2
    edge = min(faces, key=lambda f: int(f.sum()))
    assert edge[61:63].sum() >= 0.9 * mask[61:63].sum() and not edge[:59].any()


@pytest.mark.parametrize("cols", [slice(30, 33), slice(53, 55)], ids=["inside", "on-outline"])
def test_geometric_closing_keeps_a_thin_handle_on_its_door(cols):
    # a bar of another colour on a flat door, 3 px inside it or 2 px along the mask's
    # right edge: widening colour edges or the outline left it no pixel of its own
    h, w = 60, 60
    rgb = np.full((h, w, 3), (150, 110, 70), np.uint8)
    rgb[15:45, cols] = (40, 40, 160)
    frame = Frame(index=0, rgb=rgb, depth=np.full((h, w), 2.0, np.float32),
                  intrinsics=synthetic_intrinsics(w, h), pose=synthetic_pose())
    mask = np.zeros((h, w), bool)
    mask[5:-5, 5:-5] = True
    parts = load_registry().create("part_segmenter", {"name": "geometric"}).segment(frame, mask)
    bar = np.zeros((h, w), bool)
    bar[15:45, cols] = True
    assert len(parts) == 2
    assert any((p & bar).sum() >= 0.5 * bar.sum() and (p & ~bar).sum() < 10 for p in parts)


# --- oracle -------------------------------------------------------------------------------


def _oracle(**cfg):
    return load_registry().create("part_segmenter", {"name": "oracle", **cfg})


def test_oracle_returns_exactly_the_gt_parts_of_the_synthetic_cabinet():
    frame = synthetic_frame()
    cabinet = frame.gt_instances == CABINET_ID
    parts = check_part_segmenter(_oracle(), frame, cabinet, min_parts=3)
    expected = [frame.gt_parts == pid for pid in sorted(PART_IDS.values())]
    assert len(parts) == len(expected)
    for got, want in zip(parts, expected):
        assert np.array_equal(got, want & cabinet)


def _two_objects():
    """Object 1 (parts 101, 102) on the left, object 2 (parts 201, 202, 203) on the right."""
    inst = np.zeros((60, 80), np.uint16)
    parts = np.zeros((60, 80), np.uint16)
    inst[10:50, 5:35], inst[10:50, 40:75] = 1, 2
    parts[10:30, 5:35], parts[30:50, 5:35] = 101, 102
    parts[10:50, 40:55], parts[10:50, 55:70], parts[10:50, 70:75] = 201, 202, 203
    return inst, parts


def test_oracle_picks_the_majority_instance_and_cuts_to_the_mask():
    inst, parts = _two_objects()
    frame = _frame(60, 80, instances=inst, parts=parts)
    mask = np.zeros((60, 80), bool)
    mask[12:48, 30:72] = True  # mostly object 2, a strip of object 1 and of background
    got = check_part_segmenter(_oracle(min_pixels=20), frame, mask)
    want = [mask & (parts == pid) for pid in (201, 202, 203)]
    assert len(got) == 3 and all(np.array_equal(g, w) for g, w in zip(got, want))
    # the 2-pixel-wide strip of part 203 inside the mask: 72 pixels; a higher floor drops it
    got = _oracle(min_pixels=100).segment(frame, mask)
    assert len(got) == 2 and not any((g & (parts == 203)).any() for g in got)
    # with the left half of the mask on object 1, object 1 wins
    left = np.zeros((60, 80), bool)
    left[10:50, 5:45] = True
    got = _oracle().segment(frame, left)
    assert [int(np.unique(parts[g])[0]) for g in got] == [101, 102]


def test_oracle_without_gt_instances_reads_the_object_from_the_part_ids():
    inst, parts = _two_objects()
    frame = _frame(60, 80, parts=parts)
    mask = inst == 2
    got = _oracle().segment(frame, mask)
    assert [int(np.unique(parts[g])[0]) for g in got] == [201, 202, 203]
    assert _oracle().segment(frame, np.zeros_like(mask)) == []
    background = np.zeros_like(mask)
    background[52:58, 0:80] = True
    assert _oracle().segment(frame, background) == []


def test_oracle_without_gt_parts_names_the_frame():
    frame = _frame(index=7, source="/data/scene/rgb/000007.png")
    with pytest.raises(InputError, match=r"ground-truth part ids.*frame 7") as info:
        _oracle().segment(frame, np.ones((120, 160), bool))
    assert "000007.png" in str(info.value)


def test_oracle_asks_the_pipeline_for_gt_ids():
    from physgraph_core.pipeline.run import Components

    oracle = _oracle()
    assert oracle.needs_ground_truth
    comps = Components(load_registry().create("detector", {"name": "geometric"}), None, None,
                       oracle, None)  # type: ignore[arg-type]
    assert comps.need_ground_truth_ids()


def test_oracle_on_a_scene_folder_frame(small_scene: Path):
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    frame = src.frame(2)
    assert frame.gt_parts is not None and frame.gt_instances is not None
    oracle = _oracle(min_pixels=1)
    for oid in np.unique(frame.gt_instances[frame.gt_instances > 0]).tolist():
        mask = frame.gt_instances == oid
        got = check_part_segmenter(oracle, frame, mask, min_parts=1)
        pids = [int(np.unique(frame.gt_parts[g])[0]) for g in got]
        assert pids == sorted(pids) and all((p - 1) // 100 == oid for p in pids)
        assert np.array_equal(np.logical_or.reduce(got), mask & (frame.gt_parts > 0))


# --- sam ----------------------------------------------------------------------------------


def _sam(models, **cfg):
    node = {"name": "sam", "encoder_path": str(models.encoder),
            "decoder_path": str(models.point_decoder), "threads": 1, **cfg}
    return load_registry().create("part_segmenter", node)


H, W = 120, 160
Y0, Y1, X0, X1 = 20, 100, 30, 130  # the object rectangle; with no padding, also the crop


def _object_frame():
    mask = np.zeros((H, W), bool)
    mask[Y0:Y1, X0:X1] = True
    return _frame(H, W), mask


def _square(m: int, point=None) -> np.ndarray:
    """Mask ``m`` of the tiny decoder for a point (crop pixels) on the crop: pixel centres
    within the square's half side, in the resized 1024 frame (crop scaled longest side to
    1024, as SAM resizes), computed independently of the segmenter."""
    h, w = Y1 - Y0, X1 - X0
    scale = 1024 / max(h, w)
    nh, nw = int(h * scale + 0.5), int(w * scale + 0.5)
    px, py = (w / 2, h / 2) if point is None else point  # a 1x1 grid: the crop's centre
    u = (np.arange(w) + 0.5) * nw / w - px * nw / w
    v = (np.arange(h) + 0.5) * nh / h - py * nh / h
    crop = np.maximum(np.abs(u)[None, :], np.abs(v)[:, None]) < POINT_MASKS[m].half
    out = np.zeros((H, W), bool)
    out[Y0:Y1, X0:X1] = crop
    return out


def _assert_parts(got, want):
    assert len(got) == len(want), f"{len(got)} parts, expected {len(want)}"
    for i, (g, w) in enumerate(zip(got, want)):
        assert np.array_equal(g, w), f"part {i}: {int((g ^ w).sum())} pixels differ"


def test_sam_returns_exactly_the_decoder_region_for_a_prompt(sam_part_models):
    frame, mask = _object_frame()
    seg = _sam(sam_part_models, points_per_side=1, crop_padding=0.0)
    s1 = _square(1)
    assert s1.sum() == 100  # 10 x 10 pixels around the crop's centre
    # mask 1 alone passes the default filters (0: single-mask token, 2: unstable, 3: low IoU)
    _assert_parts(check_part_segmenter(seg, frame, mask), [s1, mask & ~s1])
    _assert_parts(_sam(sam_part_models, points_per_side=1, crop_padding=0.0,
                       keep_remainder=False).segment(frame, mask), [s1])


def test_sam_cuts_the_region_to_the_object_mask(sam_part_models):
    frame, mask = _object_frame()
    cy = (Y0 + Y1) // 2
    holed = mask.copy()
    holed[cy + 3: cy + 5] = False  # a slit through the lower rows of the square
    s1 = _square(1)
    assert (s1 & ~holed).any()
    got = _sam(sam_part_models, points_per_side=1, crop_padding=0.0).segment(frame, holed)
    _assert_parts(got, [s1 & holed, holed & ~s1])


def test_sam_thresholds_filter_and_order_by_score(sam_part_models):
    frame, mask = _object_frame()
    s1, s2, s3 = _square(1), _square(2), _square(3)
    base = {"points_per_side": 1, "crop_padding": 0.0, "keep_remainder": False}
    # a lower IoU threshold lets mask 3 in (after mask 1, which scores higher)
    _assert_parts(_sam(sam_part_models, pred_iou_thresh=0.4, **base).segment(frame, mask),
                  [s1, s3 & ~s1])
    # a lower stability threshold lets the soft mask 2 in, between them by IoU
    both = _sam(sam_part_models, pred_iou_thresh=0.4, stability_score_thresh=0.4, **base)
    _assert_parts(both.segment(frame, mask), [s1, s2 & ~s1, s3 & ~s2])
    # box NMS: mask 2's box overlaps mask 1's (IoU ~0.28), mask 3's less (~0.1)
    nms = _sam(sam_part_models, pred_iou_thresh=0.4, stability_score_thresh=0.4,
               box_nms_thresh=0.2, **base)
    _assert_parts(nms.segment(frame, mask), [s1, s3 & ~s1])
    # nothing passes: with keep_remainder the whole object is the one part
    strict = _sam(sam_part_models, pred_iou_thresh=0.96, points_per_side=1, crop_padding=0.0)
    _assert_parts(strict.segment(frame, mask), [mask])
    # too small parts go; masks covering most of the object are the object, not a part
    _assert_parts(_sam(sam_part_models, min_area_px=101, **base).segment(frame, mask), [])
    _assert_parts(_sam(sam_part_models, max_part_fraction=0.01, **base).segment(frame, mask),
                  [])


def test_sam_on_the_synthetic_cabinet_batched_or_not(sam_part_models):
    frame = synthetic_frame()
    cabinet = frame.gt_instances == CABINET_ID
    single = check_part_segmenter(_sam(sam_part_models, points_per_side=4), frame, cabinet,
                                  min_parts=2)
    batched = _sam(sam_part_models, points_per_side=4,
                   decoder_path=str(sam_part_models.point_decoder_batched))
    assert batched.sam.prompt_batch_dynamic and not _sam(sam_part_models).sam.prompt_batch_dynamic
    _assert_parts(batched.segment(frame, cabinet), single)
    union = np.logical_or.reduce(single)
    assert np.array_equal(union, cabinet)  # the remainder completes the object


def test_sam_thin_object_without_grid_points_gets_its_interior_point(sam_part_models):
    frame, _ = _object_frame()
    mask = np.zeros((H, W), bool)
    mask[50:53, 20:140] = True  # 3 px tall: the 2x2 grid's rows miss it
    got = check_part_segmenter(_sam(sam_part_models, points_per_side=2, min_area_px=1),
                               frame, mask, min_parts=1)
    assert np.array_equal(np.logical_or.reduce(got), mask)


@pytest.mark.parametrize("key", ["encoder_path", "decoder_path"])
def test_sam_missing_files_name_the_key(sam_part_models, tmp_path, key):
    with pytest.raises(ConfigError, match=f"part_segmenter.{key} is not set"):
        _sam(sam_part_models, **{key: ""})
    missing = tmp_path / "nope.onnx"
    with pytest.raises(ConfigError, match=f"part_segmenter.{key}: .*{missing.name} does not exist"):
        _sam(sam_part_models, **{key: str(missing)})


@pytest.mark.parametrize("cfg, key", [
    ({"points_per_side": 0}, "points_per_side"),
    ({"pred_iou_thresh": 1.5}, "pred_iou_thresh"),
    ({"min_area_px": 0}, "min_area_px"),
    ({"crop_padding": -0.1}, "crop_padding"),
])
def test_sam_bad_config_names_the_key(sam_part_models, cfg, key):
    with pytest.raises(ConfigError, match=f"part_segmenter.{key}"):
        _sam(sam_part_models, **cfg)


def test_a_run_with_the_oracle_part_segmenter_decodes_gt_ids(small_scene: Path):
    """Only the part segmenter reads ground truth: the run still has the reader decode it,
    and the GT cabinet's body, drawer/door and handles reach the graph as parts."""
    from physgraph_core.pipeline.params import PipelineParams
    from physgraph_core.pipeline.run import Components, build_scene_graph
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    reg = load_registry()
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    src.load_gt_ids = False
    comps = Components(reg.create("detector", {"name": "geometric"}),
                       reg.create("embedder", {"name": "color_hist"}),
                       reg.create("map", {"name": "gaussian"}), _oracle(),
                       reg.create("reasoner", {"name": "rules"}))
    graph = build_scene_graph(src, comps, PipelineParams(), progress=False)
    assert src.load_gt_ids
    cabinet = next(o for o in graph.objects if o.label == "cabinet")
    assert len(cabinet.parts) >= 3
    assert any(p.joint is not None for p in cabinet.parts)
