"""The ONNX detector (YOLO-style boxes -> SAM masks) and the ONNX embedder, on tiny models.

The models (``fixtures_onnx``) have the real export signatures and outputs we can
predict, so these tests check geometry through the letterbox / SAM resize-pad
transforms, NMS and thresholds, the embedder's pooling, and the errors a user sees.
"""

from __future__ import annotations

import numpy as np
import onnx
import pytest
from fixtures_onnx import YOLO_VOCABULARY, OnnxModels, build_yolo

from physgraph_core.errors import ConfigError
from physgraph_core.toolkit.features import l2_normalize, masked_average_pool
from physgraph_core.registry import load_registry
from physgraph_core.types import Detection, Frame, Intrinsics

pytest.importorskip("onnxruntime")

H, W = 120, 160
RED_BOX = (40, 30, 80, 70)  # x0, y0, x1, y1
GREEN_BOX = (100, 60, 140, 100)
BLUE_BOX = (10, 80, 30, 110)


def _frame(rgb: np.ndarray, depth: np.ndarray | None = None) -> Frame:
    h, w = rgb.shape[:2]
    depth = np.ones((h, w), np.float32) if depth is None else depth
    return Frame(0, rgb, depth, Intrinsics(w, h, 100.0, 100.0, w / 2, h / 2), np.eye(4))


def _squares_frame(depth: np.ndarray | None = None) -> Frame:
    rgb = np.full((H, W, 3), 128, np.uint8)
    for (x0, y0, x1, y1), colour in ((RED_BOX, (230, 30, 30)), (GREEN_BOX, (30, 200, 30)),
                                     (BLUE_BOX, (30, 30, 220))):
        rgb[y0:y1, x0:x1] = colour
    return _frame(rgb, depth)


def _box_mask(box: tuple[int, int, int, int], shape: tuple[int, int] = (H, W)) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[box[1]:box[3], box[0]:box[2]] = True
    return m


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _detector(models: OnnxModels, **over):  # type: ignore[no-untyped-def]
    node = {"name": "onnx", "model_path": str(models.yolo), "vocabulary": YOLO_VOCABULARY}
    return load_registry().create("detector", {**node, **over})


def _embedder(path, **over):  # type: ignore[no-untyped-def]
    return load_registry().create("embedder", {"name": "onnx", "model_path": str(path), **over})


# --- detector: boxes ----------------------------------------------------------------------


@pytest.mark.parametrize("layout", ["yolo", "yolo_transposed"])
def test_boxes_come_back_through_the_letterbox(onnx_models, layout):
    det = _detector(onnx_models, model_path=str(getattr(onnx_models, layout)))
    boxes, scores, classes = det.boxes(_squares_frame().rgb)
    # red (0.9) and green (0.7); the grown red duplicate goes to NMS, blue (0.1) to the
    # threshold
    assert [YOLO_VOCABULARY[c] for c in classes] == ["red box", "green box"]
    np.testing.assert_allclose(scores, [0.9, 0.7], atol=1e-6)
    np.testing.assert_allclose(boxes, [RED_BOX, GREEN_BOX], atol=1e-4)


def test_nms_threshold_and_max_detections(onnx_models):
    rgb = _squares_frame().rgb
    # the duplicate overlaps the red box by IoU 40^2/50^2 = 0.64: kept above that threshold
    _, scores, _ = _detector(onnx_models, iou_threshold=0.7).boxes(rgb)
    np.testing.assert_allclose(scores, [0.9, 0.8, 0.7], atol=1e-6)
    _, scores, _ = _detector(onnx_models, score_threshold=0.05).boxes(rgb)
    np.testing.assert_allclose(scores, [0.9, 0.7, 0.1], atol=1e-6)
    _, scores, _ = _detector(onnx_models, score_threshold=0.75).boxes(rgb)
    np.testing.assert_allclose(scores, [0.9], atol=1e-6)
    assert len(_detector(onnx_models, max_detections=1).boxes(rgb)[0]) == 1


def test_box_masks_without_sam_follow_valid_depth(onnx_models):
    depth = np.ones((H, W), np.float32)
    depth[40:50, 50:60] = 0.0  # a hole inside the red box
    dets = _detector(onnx_models).detect(_squares_frame(depth))
    assert [d.label for d in dets] == ["red box", "green box"]
    red = dets[0]
    assert np.array_equal(red.mask, _box_mask(RED_BOX) & (depth > 0))
    assert red.box == RED_BOX == Detection.box_of(red.mask)
    assert dets[1].box == GREEN_BOX


# --- detector: SAM masks ------------------------------------------------------------------


def test_sam_mask_lands_on_the_box(onnx_models):
    depth = np.ones((H, W), np.float32)
    depth[40:50, 50:60] = 0.0
    det = _detector(onnx_models, sam_encoder_path=str(onnx_models.sam_encoder),
                    sam_decoder_path=str(onnx_models.sam_decoder))
    dets = det.detect(_squares_frame(depth))
    assert [d.label for d in dets] == ["red box", "green box"]
    for d, box in zip(dets, (RED_BOX, GREEN_BOX)):
        assert _iou(d.mask, _box_mask(box)) > 0.9
        assert max(abs(a - b) for a, b in zip(d.box, box)) <= 1
        assert d.box == Detection.box_of(d.mask)
    assert dets[0].mask[40:50, 50:60].all(), "SAM masks do not depend on depth"


@pytest.mark.parametrize("shape", [(120, 160), (200, 90)], ids=["landscape", "portrait"])
@pytest.mark.parametrize("decoder", ["sam_decoder", "sam_decoder_low_res",
                                     "sam_decoder_batched"])
def test_sam_resize_and_pad_round_trip(onnx_models, shape, decoder):
    from physgraph_plugins.detectors.sam_onnx import SamOnnx

    sam = SamOnnx(str(onnx_models.sam_encoder), str(getattr(onnx_models, decoder)),
                  providers=["CPUExecutionProvider"], threads=1)
    rgb = np.zeros(shape + (3,), np.uint8)
    image = sam.encode(rgb)
    assert image.embeddings.shape == (1, 256, 64, 64)
    box = (shape[1] * 0.2, shape[0] * 0.3, shape[1] * 0.7, shape[0] * 0.9)
    mask, iou = sam.mask_for_box(image, box)
    assert mask.shape == shape and mask.dtype == bool and 0 <= iou <= 1
    expected = _box_mask(tuple(int(round(v)) for v in box), shape)  # type: ignore[arg-type]
    assert _iou(mask, expected) > 0.9


def test_the_onnx_detector_finds_the_synthetic_cabinet(conformance_detector_onnx):
    from physgraph_core.testing import check_detector, synthetic_frame
    from physgraph_core.testing.synthetic import CABINET_ID

    det = load_registry().create("detector", {"name": "onnx", **conformance_detector_onnx})
    frame = synthetic_frame()
    dets = check_detector(det, frame, min_detections=1)
    cabinet = frame.gt_instances == CABINET_ID
    assert dets[0].label == "red box" and _iou(dets[0].mask, _box_mask(
        Detection.box_of(cabinet), cabinet.shape)) > 0.9


# --- detector: errors ---------------------------------------------------------------------


def test_missing_model_files_name_the_file_and_key(onnx_models, tmp_path):
    missing = tmp_path / "nope.onnx"
    with pytest.raises(ConfigError, match=rf"detector\.model_path.*{missing}"):
        _detector(onnx_models, model_path=str(missing))
    with pytest.raises(ConfigError, match=r"detector\.model_path is not set"):
        _detector(onnx_models, model_path="")
    with pytest.raises(ConfigError, match=rf"detector\.sam_decoder_path.*{missing}"):
        _detector(onnx_models, sam_encoder_path=str(onnx_models.sam_encoder),
                  sam_decoder_path=str(missing))
    with pytest.raises(ConfigError, match=r"detector\.sam_decoder_path is not set"):
        _detector(onnx_models, sam_encoder_path=str(onnx_models.sam_encoder))
    with pytest.raises(ConfigError, match=rf"embedder\.model_path.*{missing}"):
        _embedder(missing)
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not a model")
    with pytest.raises(ConfigError, match=rf"detector\.model_path: cannot load .*{garbage}"):
        _detector(onnx_models, model_path=str(garbage))


def test_vocabulary_must_match_the_model(onnx_models, tmp_path):
    with pytest.raises(ConfigError, match=r"detector\.vocabulary has 2 names .* C = 3 classes"):
        _detector(onnx_models, vocabulary=["red box", "green box"])
    with pytest.raises(ConfigError, match=r"detector\.vocabulary is empty"):
        _detector(onnx_models, vocabulary=[])
    # an ultralytics export stores its names in the metadata: an empty vocabulary uses them
    model = onnx.load(str(onnx_models.yolo))
    entry = model.metadata_props.add()
    entry.key, entry.value = "names", "{0: 'cup', 1: 'plate', 2: 'fork'}"
    with_names = tmp_path / "yolo_names.onnx"
    onnx.save(model, str(with_names))
    det = _detector(onnx_models, model_path=str(with_names), vocabulary=[])
    assert [d.label for d in det.detect(_squares_frame())] == ["cup", "plate"]


def test_unexpected_tensor_names_list_what_the_model_has(onnx_models, tmp_path):
    with pytest.raises(ConfigError, match=r"sam_decoder_path.*'point_coords'.*prompt_points"):
        _detector(onnx_models, sam_encoder_path=str(onnx_models.sam_encoder),
                  sam_decoder_path=str(onnx_models.sam_decoder_renamed))
    # encoder and decoder swapped: the "encoder" has six inputs, none an image
    with pytest.raises(ConfigError, match=r"sam_encoder_path.*image input.*has \['image_emb"):
        _detector(onnx_models, sam_encoder_path=str(onnx_models.sam_decoder),
                  sam_decoder_path=str(onnx_models.sam_encoder))


def test_config_ranges(onnx_models):
    with pytest.raises(ConfigError, match=r"detector\.input_size is 128 .* takes 64x64"):
        _detector(onnx_models, input_size=128)
    with pytest.raises(ConfigError, match=r"detector\.score_threshold"):
        _detector(onnx_models, score_threshold=1.5)
    with pytest.raises(ConfigError, match=r"detector\.providers: .*NoSuchExecutionProvider"):
        _detector(onnx_models, providers=["NoSuchExecutionProvider"])


# --- embedder -----------------------------------------------------------------------------


def _halves_frame() -> Frame:
    """40x80: left half red, right half blue."""
    rgb = np.zeros((40, 80, 3), np.uint8)
    rgb[:, :40] = (255, 0, 0)
    rgb[:, 40:] = (0, 0, 255)
    return _frame(rgb)


def _det(mask: np.ndarray) -> Detection:
    return Detection(mask, "x", 0.9, Detection.box_of(mask))


def test_dense_features_line_up_with_pixels(onnx_models):
    """Per-pixel features come from the right cells through the letterbox."""
    emb = _embedder(onnx_models.colour_map, mode="dense")
    assert emb.dim == 4
    frame = _halves_frame()
    m = np.zeros((40, 80), bool)
    quads = [m.copy() for _ in range(3)]
    quads[0][20:, :40] = True  # bottom-left: red (wrong if the padding were stretched over)
    quads[1][:20, 40:] = True  # top-right: blue
    quads[2][:, 30:50] = True  # straddles: half red, half blue
    feats = emb.embed(frame, [_det(q) for q in quads])
    mean, std = np.array(emb.cfg.mean), np.array(emb.cfg.std)
    red = l2_normalize(np.r_[(np.array([1, 0, 0]) - mean) / std, 1.0][None])[0]
    blue = l2_normalize(np.r_[(np.array([0, 0, 1]) - mean) / std, 1.0][None])[0]
    np.testing.assert_allclose(feats[0], red, atol=1e-5)
    np.testing.assert_allclose(feats[1], blue, atol=1e-5)
    np.testing.assert_allclose(feats[2], l2_normalize((red + blue)[None])[0], atol=1e-5)


def test_dense_pooling_is_masked_average_pool_of_the_upsampled_map(onnx_models):
    import cv2
    import onnxruntime as ort

    emb = _embedder(onnx_models.tokens)
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)
    masks = [rng.random((64, 64)) > 0.5, _box_mask((3, 5, 40, 30), (64, 64)),
             _box_mask((50, 50, 51, 51), (64, 64))]  # a single pixel still counts
    feats = emb.embed(_frame(rgb), [_det(m) for m in masks])
    # by hand: 64 -> 32 input, 16 patch tokens after the CLS, each cell 16x16 image pixels
    x = cv2.resize(rgb.astype(np.float32) / 255, (32, 32), interpolation=cv2.INTER_AREA)
    x = ((x - emb.cfg.mean) / emb.cfg.std).transpose(2, 0, 1)[None].astype(np.float32)
    sess = ort.InferenceSession(str(onnx_models.tokens), providers=["CPUExecutionProvider"])
    tokens = sess.run(None, {"pixel_values": x})[0][0, 1:]
    grid = tokens.reshape(4, 4, 16).repeat(16, axis=0).repeat(16, axis=1)
    np.testing.assert_allclose(feats, masked_average_pool(grid, masks), atol=1e-5)


@pytest.mark.parametrize("model, mode, dim", [("tokens", "dense", 16), ("colour_map", "dense", 4),
                                              ("pooled", "crop", 8), ("tokens", "crop", 16)])
def test_embedder_rows_are_unit_and_describe_their_mask(onnx_models, model, mode, dim):
    emb = _embedder(getattr(onnx_models, model), mode=mode)
    assert emb.dim == dim
    frame = _squares_frame()
    red, blue = _det(_box_mask(RED_BOX)), _det(_box_mask(BLUE_BOX))
    empty = Detection(np.zeros((H, W), bool), "none", 0.5, (0, 0, 0, 0))
    feats = emb.embed(frame, [red, blue, red, empty])
    assert feats.shape == (4, dim) and feats.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(feats[:3], axis=1), 1.0, atol=1e-5)
    assert np.all(feats[3] == 0)
    np.testing.assert_allclose(feats[0], feats[2], atol=1e-6)
    assert float(feats[0] @ feats[1]) < 0.999
    assert emb.embed(frame, []).shape == (0, dim)


def test_crop_batches_match_single_crops(onnx_models):
    frame = _squares_frame()
    dets = [_det(_box_mask(b)) for b in (RED_BOX, GREEN_BOX, BLUE_BOX)]
    batched = _embedder(onnx_models.pooled, mode="crop").embed(frame, dets)
    single = _embedder(onnx_models.pooled, mode="crop", batch_size=1).embed(frame, dets)
    np.testing.assert_allclose(batched, single, atol=1e-5)


def test_embedder_errors(onnx_models):
    with pytest.raises(ConfigError, match=r"embedder\.mode=dense .* \['batch', 8\].*mode=crop"):
        _embedder(onnx_models.pooled, mode="dense")
    with pytest.raises(ConfigError, match=r"embedder\.mode must be one of"):
        _embedder(onnx_models.pooled, mode="sparse")
    with pytest.raises(ConfigError, match=r"embedder\.output.*'nope'.*\['image_embeds'\]"):
        _embedder(onnx_models.pooled, mode="crop", output="nope")
    with pytest.raises(ConfigError, match=r"embedder\.model_path is not set"):
        load_registry().create("embedder", {"name": "onnx"})


def test_input_name_aliases(tmp_path):
    """An export with an unusual image-input name still works: a single input is used."""
    det = load_registry().create("detector", {
        "name": "onnx", "model_path": str(build_yolo(tmp_path / "y.onnx", input_name="data")),
        "vocabulary": YOLO_VOCABULARY})
    assert det.input_name == "data" and len(det.detect(_squares_frame())) == 2
