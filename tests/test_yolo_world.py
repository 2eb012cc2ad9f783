"""The ``yolo_world`` detector: ultralytics YOLO-World boxes -> SAM masks.

Two halves. The first runs everywhere, CI included: without ultralytics (or with a
torchvision that does not load) building the detector raises a ConfigError with the
install hint, and bad paths or values are named by their key before ultralytics is
imported. The second needs ultralytics with a torchvision built for the installed torch
(``pip install 'physgraph[yolo]'``, see docs/backends-yolo-world.md); the ``ultralytics``
fixture skips it with that reason where they are missing, as in CI, whose CPU-only torch
2.13.0 has no matching torchvision on PyPI. There it builds a tiny YOLO-World (random
weights, no download) with a 3-word vocabulary baked in, a random MobileSAM, and checks
the Detection contract and that each SAM backend keeps masks inside their boxes.
"""

from __future__ import annotations

import importlib
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.errors import ConfigError
from physgraph_core.registry import load_registry
from physgraph_core.testing import check_detector, check_plugin, synthetic_frame
from physgraph_core.types import Detection

VOCABULARY = ["cabinet", "door", "handle"]
SKIP_REASON = ("needs ultralytics with a torchvision built for the installed torch "
               "(pip install 'physgraph[yolo]'; PyPI has no torchvision for CPU-only torch "
               "2.13.0, see docs/backends-yolo-world.md)")


def _build(tmp_path: Path, **overrides):
    node = {"name": "yolo_world", "sam_backend": "box", **overrides}
    return load_registry().create("detector", node, "detector")


def _empty_file(path: Path) -> Path:
    path.write_bytes(b"")
    return path


# --- everywhere (CI): errors that say what to do ---------------------------------------


def test_registered_with_documented_defaults():
    reg = load_registry()
    assert "yolo_world" in reg.names("detector")
    cfg = reg.typed_config("detector", {"name": "yolo_world"})
    assert (cfg.sam_backend, cfg.device, cfg.vocabulary) == ("ultralytics", "cpu", [])
    assert "physgraph[yolo]" in reg.spec("detector", "yolo_world").description


def test_without_ultralytics_the_constructor_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ultralytics", None)  # import ultralytics -> ImportError
    with pytest.raises(ConfigError) as err:
        _build(tmp_path, model_path=str(_empty_file(tmp_path / "w.pt")))
    msg = str(err.value)
    assert "pip install 'physgraph[yolo]'" in msg
    assert "torchvision" in msg and "operator torchvision::nms does not exist" in msg
    assert "needs ultralytics, which is not installed" in msg


def test_a_torchvision_built_for_another_torch_is_named(tmp_path, monkeypatch):
    """ultralytics imports torchvision only when it first predicts: the constructor checks."""
    monkeypatch.setitem(sys.modules, "ultralytics", types.ModuleType("ultralytics"))

    class MismatchedTorchvision:  # what importing a CUDA torchvision beside CPU torch does
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name == "torchvision":
                raise RuntimeError("operator torchvision::nms does not exist")
            return None

    monkeypatch.delitem(sys.modules, "torchvision", raising=False)
    monkeypatch.setattr(sys, "meta_path", [MismatchedTorchvision(), *sys.meta_path])
    with pytest.raises(ConfigError, match=r"importing torchvision failed \(RuntimeError: "
                                          r"operator torchvision::nms does not exist\).*"
                                          r"physgraph\[yolo\]"):
        _build(tmp_path, model_path=str(_empty_file(tmp_path / "w.pt")))


def test_missing_checkpoint_names_the_file_and_the_key(tmp_path):
    missing = tmp_path / "yolov8s-worldv2.pt"
    with pytest.raises(ConfigError, match=r"detector\.model_path.*yolov8s-worldv2\.pt does not "
                                          r"exist") as err:
        _build(tmp_path, model_path=str(missing))
    assert str(missing) in str(err.value)
    with pytest.raises(ConfigError, match=r"detector\.model_path is not set"):
        _build(tmp_path)
    with pytest.raises(ConfigError, match=r"detector\.model_path.*not a PyTorch weights file"):
        _build(tmp_path, model_path=str(_empty_file(tmp_path / "model.onnx")))


def test_sam_settings_are_checked_before_ultralytics_loads(tmp_path):
    weights = str(_empty_file(tmp_path / "w.pt"))
    with pytest.raises(ConfigError, match=r"detector\.sam_path is not set.*mobile_sam\.pt"):
        _build(tmp_path, model_path=weights, sam_backend="ultralytics")
    sam = tmp_path / "mobile_sam.pt"
    with pytest.raises(ConfigError, match=rf"detector\.sam_path.*{sam}.*does not exist"):
        _build(tmp_path, model_path=weights, sam_backend="ultralytics", sam_path=str(sam))
    with pytest.raises(ConfigError, match=r"detector\.sam_decoder_path is not set"):
        _build(tmp_path, model_path=weights, sam_backend="onnx", sam_encoder_path="e.onnx")
    with pytest.raises(ConfigError, match=r"detector\.sam_encoder_path is not set"):
        _build(tmp_path, model_path=weights, sam_backend="onnx")


@pytest.mark.parametrize("field, value, message", [
    ("sam_backend", "mobile", r"detector\.sam_backend must be one of \('ultralytics', 'onnx', "
                              r"'box'\), got 'mobile'"),
    ("conf", 1.5, r"detector\.conf must be in \[0, 1\]"),
    ("iou", -0.1, r"detector\.iou must be in \[0, 1\]"),
    ("imgsz", 100, r"detector\.imgsz must be a positive multiple of 32"),
    ("max_det", 0, r"detector\.max_det must be >= 1"),
])
def test_bad_values_name_their_key(tmp_path, field, value, message):
    with pytest.raises(ConfigError, match=message):
        _build(tmp_path, model_path=str(_empty_file(tmp_path / "w.pt")), **{field: value})


# --- with ultralytics: the real models, random weights ----------------------------------


def build_tiny_yolo_world(path: Path, vocabulary: list[str] = VOCABULARY, seed: int = 0) -> Path:
    """A YOLOv8n-worldv2 with random weights and ``vocabulary`` baked in, saved as a user's
    ``model.set_classes([...]); model.save(...)`` does, without the CLIP download.

    ``set_classes`` stores CLIP text features in ``WorldModel.txt_feats`` (1, C, 512) and
    sets the head's ``nc``; random unit vectors stand in for the features here. The
    contrastive heads' bias (-10 at init) is zeroed so the untrained head scores near 0.5
    and boxes pass an ordinary threshold.
    """
    import torch
    from ultralytics import YOLOWorld

    torch.manual_seed(seed)
    model = YOLOWorld("yolov8n-worldv2.yaml")
    world = model.model
    world.txt_feats = torch.nn.functional.normalize(torch.randn(1, len(vocabulary), 512), dim=-1)
    world.model[-1].nc = len(vocabulary)
    world.names = list(vocabulary)
    for head in world.model[-1].cv4:
        torch.nn.init.zeros_(head.bias)
    model.save(str(path))
    return path


def build_tiny_mobile_sam(folder: Path, seed: int = 0) -> Path:
    """MobileSAM (TinyViT encoder) with random weights as ``mobile_sam.pt``; its IoU head
    is set to predict 0.9 so ultralytics keeps every mask."""
    import torch
    from ultralytics.models.sam.build import build_mobile_sam

    torch.manual_seed(seed)
    sam = build_mobile_sam()
    last = sam.mask_decoder.iou_prediction_head.layers[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.constant_(last.bias, 0.9)
    path = folder / "mobile_sam.pt"
    torch.save(sam.state_dict(), path)
    return path


def require_ultralytics():
    """ultralytics, or skip the calling test/fixture with the reason (as in CI)."""
    module = pytest.importorskip("ultralytics", reason=SKIP_REASON)
    try:
        importlib.import_module("torchvision")  # a mismatched build raises RuntimeError
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"{SKIP_REASON}: torchvision: {type(exc).__name__}: {exc}")
    return module


@pytest.fixture(scope="module")
def ultralytics():
    return require_ultralytics()


@pytest.fixture(scope="module")
def tiny_yolo_world(ultralytics, tmp_path_factory) -> Path:
    return build_tiny_yolo_world(tmp_path_factory.mktemp("yolo_world") / "tiny_world.pt")


@pytest.fixture(scope="module")
def tiny_mobile_sam(ultralytics, tmp_path_factory) -> Path:
    return build_tiny_mobile_sam(tmp_path_factory.mktemp("mobile_sam"))


@pytest.fixture(scope="module")
def box_detector(tiny_yolo_world):
    return _build(Path(), model_path=str(tiny_yolo_world), conf=0.25, imgsz=256, max_det=20)


def _inside(mask: np.ndarray, window: tuple[int, int, int, int]) -> bool:
    x0, y0, x1, y1 = window
    outside = mask.copy()
    outside[y0:y1, x0:x1] = False
    return not outside.any()


def test_detections_honour_the_contract(box_detector):
    frame = synthetic_frame()
    H, W = frame.depth.shape
    dets = check_detector(box_detector, frame, min_detections=1)  # bool HxW, box, score, ...
    assert box_detector.vocabulary == VOCABULARY  # the names baked into the weights
    for d in dets:
        assert d.mask.dtype == bool and d.mask.shape == (H, W)
        x0, y0, x1, y1 = d.box
        assert 0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H
        assert d.label in VOCABULARY
        assert 0.0 <= d.score <= 1.0


def test_box_masks_are_the_boxes_on_valid_depth(box_detector):
    frame = synthetic_frame()
    boxes, scores, classes = box_detector.boxes(frame.rgb)
    assert len(boxes) >= 1 and np.all(np.diff(scores) <= 1e-6)  # best first
    H, W = frame.depth.shape
    assert np.all(boxes >= 0) and np.all(boxes[:, [2, 3]] <= [W, H])
    valid = frame.depth > 0
    expected = []
    for (x0, y0, x1, y1), score, cls in zip(boxes, scores, classes):
        m = np.zeros((H, W), bool)
        xa, ya, xb, yb = int(np.floor(x0)), int(np.floor(y0)), int(np.ceil(x1)), int(np.ceil(y1))
        m[ya:yb, xa:xb] = valid[ya:yb, xa:xb]
        if m.any():
            expected.append((m, VOCABULARY[int(cls)], float(score), (xa, ya, xb, yb)))
    dets = box_detector.detect(frame)
    assert len(dets) == len(expected)
    for d, (m, label, score, window) in zip(dets, expected):
        assert np.array_equal(d.mask, m) and _inside(d.mask, window)
        assert d.label == label and abs(d.score - score) < 1e-6


def test_ultralytics_gets_bgr_and_the_configured_arguments(tiny_yolo_world, monkeypatch):
    det = _build(Path(), model_path=str(tiny_yolo_world), conf=0.3, iou=0.6, imgsz=192,
                 max_det=7, agnostic_nms=True)
    seen = {}
    real = det.model.predict

    def spy(source, **kwargs):
        seen["image"], seen["kwargs"] = source, kwargs
        return real(source, **kwargs)

    monkeypatch.setattr(det.model, "predict", spy)
    frame = synthetic_frame()
    det.detect(frame)
    assert np.array_equal(seen["image"], frame.rgb[..., ::-1])  # ultralytics reads BGR arrays
    assert seen["kwargs"] == {"conf": 0.3, "iou": 0.6, "imgsz": 192, "max_det": 7,
                              "agnostic_nms": True, "verbose": False, "device": "cpu"}


def test_vocabulary_equal_to_the_baked_names_needs_no_text_model(tiny_yolo_world, monkeypatch):
    from physgraph_plugins.detectors import yolo_world

    monkeypatch.setattr(yolo_world, "_clip_problem", lambda: "no clip here")
    det = _build(Path(), model_path=str(tiny_yolo_world), vocabulary=list(VOCABULARY))
    assert det.vocabulary == VOCABULARY


def test_a_new_vocabulary_without_clip_explains_offline_baking(tiny_yolo_world, monkeypatch):
    from physgraph_plugins.detectors import yolo_world

    monkeypatch.setattr(yolo_world, "_clip_problem", lambda: "no clip here")
    with pytest.raises(ConfigError, match=r"detector\.vocabulary needs ultralytics' CLIP.*"
                                          r"no clip here.*ultralytics/CLIP\.git.*"
                                          r"set_classes.*model\.save\('custom\.pt'\)"):
        _build(Path(), model_path=str(tiny_yolo_world), vocabulary=["chair", "sofa"])


def test_a_failed_clip_download_explains_offline_baking(tiny_yolo_world, monkeypatch):
    from ultralytics import YOLOWorld

    from physgraph_plugins.detectors import yolo_world

    def offline(self, classes):
        raise OSError("<urlopen error [Errno -3] Temporary failure in name resolution>")

    monkeypatch.setattr(yolo_world, "_clip_problem", lambda: "")
    monkeypatch.setattr(YOLOWorld, "set_classes", offline)
    with pytest.raises(ConfigError, match=r"CLIP text model \(ViT-B/32\) failed \(OSError: "
                                          r".*name resolution.*model\.save\('custom\.pt'\)"):
        _build(Path(), model_path=str(tiny_yolo_world), vocabulary=["chair", "sofa"])


def test_a_new_vocabulary_goes_through_set_classes(tiny_yolo_world, monkeypatch):
    """With CLIP available, ``set_classes`` re-targets the head; labels follow the config."""
    import torch
    from ultralytics import YOLOWorld

    from physgraph_plugins.detectors import yolo_world

    calls = []

    def fake_set_classes(self, classes):  # what WorldModel.set_classes stores, minus CLIP
        calls.append(list(classes))
        torch.manual_seed(1)
        self.model.txt_feats = torch.nn.functional.normalize(
            torch.randn(1, len(classes), 512), dim=-1)
        self.model.model[-1].nc = len(classes)
        self.model.names = list(classes)
        self.predictor = None

    monkeypatch.setattr(yolo_world, "_clip_problem", lambda: "")
    monkeypatch.setattr(YOLOWorld, "set_classes", fake_set_classes)
    words = ["chair", "sofa"]
    det = _build(Path(), model_path=str(tiny_yolo_world), vocabulary=words, imgsz=256)
    assert calls == [words]
    dets = check_detector(det, min_detections=1)
    assert {d.label for d in dets} <= set(words)


def test_onnx_sam_masks_land_inside_their_boxes(tiny_yolo_world, onnx_models):
    """The ONNX SAM pair from fixtures_onnx predicts exactly the prompt box."""
    det = _build(Path(), model_path=str(tiny_yolo_world), imgsz=256, max_det=10,
                 sam_backend="onnx", sam_encoder_path=str(onnx_models.sam_encoder),
                 sam_decoder_path=str(onnx_models.sam_decoder), clip_to_box=False)
    frame = synthetic_frame()
    boxes, _, _ = det.boxes(frame.rgb)
    H, W = frame.depth.shape
    windows = [(int(np.floor(b[0])), int(np.floor(b[1])), min(int(np.ceil(b[2])), W),
                min(int(np.ceil(b[3])), H)) for b in boxes]
    masks = det._masks(frame.rgb, frame.depth, boxes, windows)
    assert len(masks) == len(boxes) >= 1
    for m, (x0, y0, x1, y1) in zip(masks, windows):
        assert m is not None and m.dtype == bool and m.shape == (H, W)
        assert _inside(m, (x0, y0, x1, y1)), "SAM's mask for a box spills out of the box"
        assert m.sum() >= 0.8 * (x1 - x0) * (y1 - y0)  # and fills it (this decoder's answer)
    check_detector(det, frame, min_detections=1)


def test_ultralytics_sam_masks_are_kept_inside_their_boxes(tiny_yolo_world, tiny_mobile_sam):
    det = _build(Path(), model_path=str(tiny_yolo_world), imgsz=256, max_det=3,
                 sam_backend="ultralytics", sam_path=str(tiny_mobile_sam))
    frame = synthetic_frame()
    boxes, _, _ = det.boxes(frame.rgb)
    H, W = frame.depth.shape
    windows = [(int(np.floor(b[0])), int(np.floor(b[1])), min(int(np.ceil(b[2])), W),
                min(int(np.ceil(b[3])), H)) for b in boxes]
    raw = det._ultralytics_masks(frame.rgb, boxes)  # one SAM call, all boxes as prompts
    assert len(raw) == len(boxes) >= 1
    assert all(m is not None and m.dtype == bool and m.shape == (H, W) for m in raw), \
        "a box got no SAM mask"
    assert any(_inside(r, w) is False for r, w in zip(raw, windows)), \
        "random SAM weights should spill out of the boxes, or clipping goes untested"
    clipped = [r & _window_mask(w, H, W) for r, w in zip(raw, windows)]
    dets = det.detect(frame)
    assert len(dets) == sum(m.any() for m in clipped) >= 1
    for d, m in zip(dets, [m for m in clipped if m.any()]):
        assert np.array_equal(d.mask, m)  # SAM's mask, kept inside its prompt box
        assert d.box == Detection.box_of(d.mask)
        assert d.label in VOCABULARY and 0.0 <= d.score <= 1.0


def _window_mask(window: tuple[int, int, int, int], H: int, W: int) -> np.ndarray:
    x0, y0, x1, y1 = window
    m = np.zeros((H, W), bool)
    m[y0:y1, x0:x1] = True
    return m


def test_sam_file_name_must_name_an_architecture(tiny_yolo_world, tiny_mobile_sam, tmp_path):
    renamed = tmp_path / "my_sam_weights.pt"
    renamed.write_bytes(tiny_mobile_sam.read_bytes())
    with pytest.raises(ConfigError, match=r"detector\.sam_path: ultralytics picks the SAM "
                                          r"architecture from the file name.*mobile_sam\.pt"):
        _build(tmp_path, model_path=str(tiny_yolo_world), sam_backend="ultralytics",
               sam_path=str(renamed))


def test_conformance_kit_through_the_registry(tiny_yolo_world, tmp_path):
    overrides = {"model_path": str(tiny_yolo_world), "imgsz": 256, "sam_backend": "box"}
    det = check_plugin(load_registry(), "detector", "yolo_world", overrides, tmp_dir=tmp_path,
                       min_detections=1)
    assert det.vocabulary == VOCABULARY
