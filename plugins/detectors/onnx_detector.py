"""Open-vocabulary boxes from a YOLO-World / YOLOv8-style ONNX export, masks from SAM.

The paper's detector: YOLO-World boxes prompt MobileSAM for masks. The box model is any
ultralytics-layout export: input 1x3xSxS, RGB in [0, 1], letterboxed (aspect kept,
centred, grey 114 padding); output (1, 4 + C, A) rows ``cx, cy, w, h`` (input pixels)
then C class scores, or the transposed (1, A, 4 + C). A YOLO-World export bakes its
vocabulary in (``model.set_classes([...])`` before export), so ``vocabulary`` must list
the same C names in the same order; left empty, the names the ultralytics exporter writes
into the model's metadata are used.

Boxes above ``score_threshold`` go through NMS (per class unless ``agnostic_nms``), keep
the ``max_detections`` best, and are mapped back through the letterbox. With
``sam_encoder_path`` and ``sam_decoder_path`` set, SAM turns each box into a mask;
without them, a detection's mask is its box intersected with valid depth (coarse: it
includes the background inside the box, but needs no second model).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field

import cv2
import numpy as np

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.types import Detection, Frame

from ..onnx_session import numpy_type, open_session, pick_name, static_dim
from .sam_onnx import SamOnnx

DEFAULT_INPUT_SIZE = 640
LETTERBOX_FILL = 114  # ultralytics' padding grey
BOX_INPUTS = ("images", "image", "input", "input_image", "pixel_values")


@dataclass
class OnnxDetectorConfig(PluginConfig):
    name: str = "onnx"
    model_path: str = ""  # YOLO-World / YOLOv8 ONNX export
    vocabulary: list[str] = field(default_factory=list)  # the export's C class names, in order
    input_size: int = 0  # S of the SxS input; 0 = from the model (640 if it is dynamic)
    score_threshold: float = 0.25
    iou_threshold: float = 0.5  # NMS overlap above which the lower-scoring box goes
    max_detections: int = 100
    agnostic_nms: bool = False  # suppress overlapping boxes across classes too
    sam_encoder_path: str = ""  # SAM / MobileSAM image encoder ONNX; "" = box masks
    sam_decoder_path: str = ""  # SAM / MobileSAM mask decoder ONNX

    def model_files(self) -> dict[str, str]:
        sam = ({"sam_encoder_path": self.sam_encoder_path,
                "sam_decoder_path": self.sam_decoder_path}
               if self.sam_encoder_path or self.sam_decoder_path else {})
        return {"model_path": self.model_path, **sam}
    providers: list[str] = field(default_factory=lambda: ["CPUExecutionProvider"])
    threads: int = 0  # onnxruntime intra-op threads; 0 = its default


@dataclass
class Letterbox:
    """Where the image sits inside the square model input."""

    scale: float
    left: int
    top: int


def letterbox(rgb: np.ndarray, size: int) -> tuple[np.ndarray, Letterbox]:
    """Resize keeping aspect and pad to ``size`` square, centred, as ultralytics does."""
    h, w = rgb.shape[:2]
    r = min(size / h, size / w)
    nw, nh = int(round(w * r)), int(round(h * r))
    left, top = int(round((size - nw) / 2 - 0.1)), int(round((size - nh) / 2 - 0.1))
    out = np.full((size, size, 3), LETTERBOX_FILL, np.uint8)
    out[top:top + nh, left:left + nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return out, Letterbox(r, left, top)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices of the boxes greedy NMS keeps, best first (``boxes`` x0, y0, x1, y1)."""
    order = np.argsort(-scores, kind="stable")
    area = np.maximum(boxes[:, 2] - boxes[:, 0], 0) * np.maximum(boxes[:, 3] - boxes[:, 1], 0)
    keep: list[int] = []
    while len(order):
        i, rest = order[0], order[1:]
        keep.append(int(i))
        lo = np.maximum(boxes[i, :2], boxes[rest, :2])
        hi = np.minimum(boxes[i, 2:], boxes[rest, 2:])
        inter = np.prod(np.maximum(hi - lo, 0), axis=1)
        iou = inter / np.maximum(area[i] + area[rest] - inter, 1e-9)
        order = rest[iou <= iou_threshold]
    return np.array(keep, dtype=np.int64)


class OnnxDetector(Detector):
    """YOLO-style ONNX boxes, optionally refined to masks by SAM ONNX."""

    def __init__(self, cfg: OnnxDetectorConfig) -> None:
        self.cfg = cfg
        _check_ranges(cfg)
        self.session = open_session(cfg.model_path, "detector.model_path", "box detector",
                                    providers=cfg.providers, threads=cfg.threads,
                                    prefix="detector")
        inputs = {i.name: i for i in self.session.get_inputs()}
        self.input_name = pick_name(list(inputs), BOX_INPUTS, "image input", "box detector",
                                    "detector.model_path")
        self.input_dtype = numpy_type(inputs[self.input_name].type)
        self.size = self._input_size(list(inputs[self.input_name].shape))
        output = self.session.get_outputs()[0]
        self.output_name = output.name
        self.vocabulary = list(cfg.vocabulary) or self._metadata_names()
        if not self.vocabulary:
            raise ConfigError("detector.vocabulary is empty and the model's metadata names no "
                              "classes: list the class names the export was made with, in "
                              "order (detector.vocabulary=[chair,table,...])")
        if any(not isinstance(v, str) or not v.strip() for v in self.vocabulary):
            raise ConfigError(f"detector.vocabulary must be non-empty names, got "
                              f"{self.vocabulary}")
        dims = [static_dim(d) for d in output.shape]
        if len(dims) == 3 and dims[1] is not None and dims[2] is not None:
            self._layout((1, dims[1], dims[2]))  # a vocabulary mismatch fails here, not later
        self.sam = self._sam()

    # -- setup -----------------------------------------------------------------------------
    def _input_size(self, shape: list[object]) -> int:
        if len(shape) != 4 or shape[1] != 3:
            raise ConfigError(f"detector.model_path: the box detector input {self.input_name!r} "
                              f"has shape {shape}; expected 1x3xSxS (an ultralytics export)")
        fixed = {static_dim(d) for d in shape[2:]} - {None}
        if len(fixed) > 1:
            raise ConfigError(f"detector.model_path: the box detector input {shape} is not "
                              "square; export with a square imgsz")
        model_size = fixed.pop() if fixed else None
        want = self.cfg.input_size
        if want and model_size and want != model_size:
            raise ConfigError(f"detector.input_size is {want} but the model at "
                              f"{self.cfg.model_path} takes {model_size}x{model_size}; set "
                              f"detector.input_size={model_size} or 0 (from the model)")
        return want or model_size or DEFAULT_INPUT_SIZE

    def _metadata_names(self) -> list[str]:
        """Class names an ultralytics export stores as ``names: {0: 'person', ...}``."""
        raw = self.session.get_modelmeta().custom_metadata_map.get("names")
        if not raw:
            return []
        try:
            names = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            return []
        if isinstance(names, dict):
            return [str(names[k]) for k in sorted(names)]
        return [str(n) for n in names] if isinstance(names, (list, tuple)) else []

    def _layout(self, shape: tuple[int, int, int]) -> bool:
        """True for the ultralytics (1, 4 + C, A) layout, False for (1, A, 4 + C)."""
        want = 4 + len(self.vocabulary)
        if shape[1] == want:
            return True
        if shape[2] == want:
            return False
        raise ConfigError(
            f"detector.vocabulary has {len(self.vocabulary)} names but the model at "
            f"{self.cfg.model_path} outputs {shape} = (1, 4 + C, anchors), i.e. "
            f"C = {shape[1] - 4} classes (or C = {shape[2] - 4} if transposed): list exactly "
            "the classes the export was made with, in order")

    def _sam(self) -> SamOnnx | None:
        c = self.cfg
        if bool(c.sam_encoder_path) != bool(c.sam_decoder_path):
            missing = "sam_decoder_path" if c.sam_encoder_path else "sam_encoder_path"
            raise ConfigError(f"detector.{missing} is not set: SAM needs both its encoder and "
                              "its decoder (or leave both empty for box masks)")
        if not c.sam_encoder_path:
            return None
        return SamOnnx(c.sam_encoder_path, c.sam_decoder_path, providers=c.providers,
                       threads=c.threads, prefix="detector")

    # -- inference -------------------------------------------------------------------------
    def detect(self, frame: Frame) -> list[Detection]:
        rgb = rgb_uint8(frame)
        boxes, scores, classes = self.boxes(rgb)
        if len(boxes) == 0:
            return []
        H, W = rgb.shape[:2]
        valid = np.isfinite(frame.depth) & (frame.depth > 0)
        image = self.sam.encode(rgb) if self.sam is not None else None
        out: list[Detection] = []
        for box, score, cls in zip(boxes, scores, classes):
            if image is not None and self.sam is not None:
                mask, _ = self.sam.mask_for_box(image, box)
            else:
                mask = np.zeros((H, W), bool)
                x0, y0, x1, y1 = pixel_box(box, W, H)
                mask[y0:y1, x0:x1] = valid[y0:y1, x0:x1]
            if mask.any():
                out.append(Detection(mask, self.vocabulary[int(cls)], float(score),
                                     Detection.box_of(mask)))
        return out

    def boxes(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes (K, 4) x0, y0, x1, y1 in image pixels, scores (K,), class ids (K,)."""
        c = self.cfg
        boxed, lb = letterbox(rgb, self.size)
        blob = (boxed.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
        raw = self.session.run([self.output_name],
                               {self.input_name: np.ascontiguousarray(blob, self.input_dtype)})[0]
        raw = np.asarray(raw, np.float32)
        if raw.ndim != 3 or raw.shape[0] != 1:
            raise ConfigError(f"detector.model_path: the model output has shape {raw.shape}; "
                              "expected (1, 4 + C, anchors), the ultralytics export layout")
        rows = raw[0].T if self._layout(raw.shape) else raw[0]  # (A, 4 + C)
        cls_scores = rows[:, 4:]
        classes = np.argmax(cls_scores, axis=1)
        scores = cls_scores[np.arange(len(rows)), classes]
        keep = np.isfinite(scores) & (scores >= c.score_threshold)
        xywh, scores, classes = rows[keep, :4], scores[keep], classes[keep]
        xyxy = np.concatenate([xywh[:, :2] - xywh[:, 2:] / 2, xywh[:, :2] + xywh[:, 2:] / 2], 1)
        # undo the letterbox, then clip to the image
        xyxy = (xyxy - np.array([lb.left, lb.top, lb.left, lb.top])) / lb.scale
        H, W = rgb.shape[:2]
        xyxy = np.clip(xyxy, 0, [W, H, W, H])
        ok = (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
        xyxy, scores, classes = xyxy[ok], scores[ok], classes[ok]
        # class-aware NMS: shift each class's boxes apart so they never overlap
        offset = 0.0 if c.agnostic_nms else float(max(W, H) + 1)
        kept = nms(xyxy + (classes * offset)[:, None], scores, c.iou_threshold)
        kept = kept[: c.max_detections]
        return xyxy[kept], scores[kept], classes[kept]


def _check_ranges(c: OnnxDetectorConfig) -> None:
    if not 0.0 <= c.score_threshold <= 1.0:
        raise ConfigError(f"detector.score_threshold must be in [0, 1], got {c.score_threshold}")
    if not 0.0 <= c.iou_threshold <= 1.0:
        raise ConfigError(f"detector.iou_threshold must be in [0, 1], got {c.iou_threshold}")
    if c.max_detections < 1:
        raise ConfigError(f"detector.max_detections must be >= 1, got {c.max_detections}")
    if c.input_size < 0 or c.input_size % 32:
        raise ConfigError("detector.input_size must be 0 (from the model) or a positive "
                          f"multiple of 32, got {c.input_size}")


def rgb_uint8(frame: Frame) -> np.ndarray:
    """The frame's colour image, checked: (H, W, 3) uint8 like every dataset delivers."""
    rgb = frame.rgb
    problem = ""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != frame.depth.shape:
        problem = (f"rgb has shape {rgb.shape}, expected (H, W, 3) matching depth "
                   f"{frame.depth.shape}")
    elif rgb.dtype != np.uint8:
        problem = f"rgb dtype is {rgb.dtype}, expected uint8"
    if problem:
        raise InputError(problem, path=frame.source or None, frame=frame.index, field="rgb")
    return rgb


def pixel_box(box: np.ndarray, W: int, H: int) -> tuple[int, int, int, int]:
    """The pixels a continuous box covers, as an (x0, y0, x1, y1) window."""
    x0, y0 = int(np.floor(box[0])), int(np.floor(box[1]))
    x1, y1 = int(np.ceil(box[2])), int(np.ceil(box[3]))
    return max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="detector",
        name="onnx",
        factory=OnnxDetector,
        config=OnnxDetectorConfig,
        requires=("onnxruntime",),
        description="YOLO-World/YOLOv8 ONNX boxes -> SAM/MobileSAM ONNX masks "
                    "(box masks on valid depth without SAM)",
    )
