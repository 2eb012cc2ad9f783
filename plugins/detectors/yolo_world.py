"""YOLO-World boxes -> SAM masks through ultralytics: the paper's detector, in PyTorch.

``ultralytics.YOLOWorld`` finds open-vocabulary boxes; each box then becomes a mask by
one of three ``sam_backend`` choices:

* ``ultralytics``: ``ultralytics.SAM(sam_path)`` prompted with all boxes at once
  (MobileSAM ``mobile_sam.pt`` as in the paper, or ``sam_b.pt``, ``sam2.1_t.pt``, ...);
* ``onnx``: a SAM / MobileSAM encoder + decoder ONNX pair (``sam_onnx.SamOnnx``);
* ``box``: no SAM; the mask is the box cut to the pixels with valid depth (coarse).

The vocabulary: with ``vocabulary`` set, ``set_classes(vocabulary)`` encodes the prompts
with ultralytics' CLIP text model, which needs ultralytics' ``clip`` package and the CLIP
ViT-B/32 weights (downloaded on first use). Offline, bake the classes into the weights
once on a machine with network (``model.set_classes([...]); model.save("custom.pt")``)
and leave ``vocabulary`` empty (or equal to the baked names) to use them as they are.

ultralytics needs torchvision, whose compiled operators must match the installed torch
build exactly, so every ultralytics import happens in the constructor: the registry
imports this module at startup on machines without ultralytics, and only building the
detector there raises a ``ConfigError`` with the install hint. See
docs/backends-yolo-world.md.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core.errors import ConfigError
from physgraph_core.interfaces import Detector, PluginConfig
from physgraph_core.optional import require
from physgraph_core.types import Detection, Frame

from .onnx_detector import pixel_box, rgb_uint8

SAM_BACKENDS = ("ultralytics", "onnx", "box")
TORCHVISION_NOTE = (
    "ultralytics needs torchvision, and torchvision's compiled operators must be built for "
    "exactly the installed torch: PyPI's torchvision wheels are CUDA builds that do not load beside a CPU-only torch such as 2.13.0+cpu "
    "('operator torchvision::nms does not exist'); install torch and torchvision as a "
    "matching pair, e.g. both from PyPI (CUDA builds, which also run on the CPU) or both "
    "from the PyTorch CPU index; see docs/backends-yolo-world.md"
)


@dataclass
class YoloWorldDetectorConfig(PluginConfig):
    name: str = "yolo_world"
    model_path: str = ""  # YOLO-World weights (.pt), e.g. yolov8s-worldv2.pt or a baked custom.pt
    vocabulary: list[str] = field(default_factory=list)  # prompts; empty = the model's names
    conf: float = 0.25  # box score threshold
    iou: float = 0.7  # NMS IoU threshold
    imgsz: int = 640  # inference size (multiple of 32)
    max_det: int = 100
    agnostic_nms: bool = False  # suppress overlapping boxes across classes too
    device: str = "cpu"  # torch device for YOLO-World and ultralytics SAM: cpu, cuda:0, 0, mps
    sam_backend: str = "ultralytics"  # ultralytics | onnx | box
    sam_path: str = ""  # ultralytics: SAM checkpoint, file name ending mobile_sam.pt, sam_b.pt, ...
    sam_encoder_path: str = ""  # onnx: SAM / MobileSAM image encoder ONNX
    sam_decoder_path: str = ""  # onnx: SAM / MobileSAM mask decoder ONNX
    providers: list[str] = field(default_factory=lambda: ["CPUExecutionProvider"])  # onnx
    threads: int = 0  # onnx: onnxruntime intra-op threads; 0 = its default
    clip_to_box: bool = True  # keep only the SAM mask pixels inside the prompt box

    def model_files(self) -> dict[str, str]:
        sam = {"ultralytics": {"sam_path": self.sam_path},
               "onnx": {"sam_encoder_path": self.sam_encoder_path,
                        "sam_decoder_path": self.sam_decoder_path}}.get(self.sam_backend, {})
        return {"model_path": self.model_path, **sam}


def _import_ultralytics() -> Any:
    """The ultralytics package, or a ConfigError that says how to get a working one."""
    ultralytics = require("ultralytics", "detector 'yolo_world'", note=TORCHVISION_NOTE)
    # ultralytics imports torchvision only when it first predicts (for NMS): check it now
    require("torchvision", "detector 'yolo_world'", note=TORCHVISION_NOTE)
    return ultralytics


def _existing_file(path: str, key: str, what: str) -> Path:
    if not path:
        raise ConfigError(f"{key} is not set: give the path to the {what} "
                          f"({key}=/path/to/file)")
    file = Path(path).expanduser()
    if not file.is_file():
        raise ConfigError(f"{key}: the {what} file {file} does not exist (weights are never "
                          "downloaded at run time: fetch them once and give their path)")
    return file


def _names_list(names: Any) -> list[str]:
    """The model's class names, in class-id order (ultralytics stores a dict or a list)."""
    if isinstance(names, dict):
        return [str(names[k]) for k in sorted(names)]
    return [str(n) for n in names] if names is not None else []


class YoloWorldDetector(Detector):
    """Open-vocabulary YOLO-World boxes, masks from SAM (ultralytics or ONNX) or boxes."""

    def __init__(self, cfg: YoloWorldDetectorConfig) -> None:
        _check_ranges(cfg)
        self.cfg = cfg
        # the files first, so a wrong path is named even where ultralytics is missing
        file = _existing_file(cfg.model_path, "detector.model_path", "YOLO-World weights")
        if file.suffix not in (".pt", ".pth"):
            raise ConfigError(f"detector.model_path: {file} is not a PyTorch weights file "
                              "(.pt); for an ONNX export use detector=onnx")
        sam_file = self._check_sam_files()
        _import_ultralytics()
        from ultralytics import YOLOWorld

        try:
            self.model = YOLOWorld(str(file))
        except Exception as exc:  # noqa: BLE001 - ultralytics raises many types on bad files
            raise ConfigError(f"detector.model_path: cannot load YOLO-World weights {file}: "
                              f"{type(exc).__name__}: {exc}") from exc
        self.vocabulary = self._vocabulary(file)
        self._sam_ultralytics: Any = None
        self._sam_onnx: Any = None
        self._sam(sam_file)

    # -- setup -----------------------------------------------------------------------------
    def _vocabulary(self, file: Path) -> list[str]:
        own = _names_list(getattr(self.model.model, "names", None))
        wanted = [str(v) for v in self.cfg.vocabulary]
        if any(not v.strip() for v in wanted):
            raise ConfigError(f"detector.vocabulary must be non-empty names, got {wanted}")
        if not wanted or wanted == own:
            if not own:
                raise ConfigError(f"detector.vocabulary is empty and {file} names no classes: "
                                  "list the prompts (detector.vocabulary=[chair,table])")
            return own  # baked in: no text model needed
        if not hasattr(self.model.model, "set_classes"):
            raise ConfigError(f"detector.vocabulary: {file} is not a YOLO-World model "
                              f"({type(self.model.model).__name__} cannot take new classes); "
                              "leave detector.vocabulary empty to use its own names")
        self._set_classes(wanted)
        return wanted

    def _set_classes(self, vocabulary: list[str]) -> None:
        offline = ("offline, bake the classes in once where CLIP is available: "
                   "model = YOLOWorld('yolov8s-worldv2.pt'); model.set_classes([...]); "
                   "model.save('custom.pt'), then detector.model_path=custom.pt with "
                   "detector.vocabulary empty (or the same names)")
        # ultralytics pip-installs its CLIP fork itself when ``import clip`` fails; say so instead
        problem = _clip_problem()
        if problem:
            raise ConfigError("detector.vocabulary needs ultralytics' CLIP text model to encode "
                              f"the prompts, and {problem}: pip install "
                              "git+https://github.com/ultralytics/CLIP.git (its ViT-B/32 "
                              f"weights download on first use); {offline}")
        try:
            self.model.set_classes(vocabulary)
        except Exception as exc:  # noqa: BLE001 - a failed download surfaces as many types
            raise ConfigError(f"detector.vocabulary: encoding the prompts with ultralytics' "
                              f"CLIP text model (ViT-B/32) failed ({type(exc).__name__}: "
                              f"{exc}); it needs the CLIP weights, downloaded on first use; "
                              f"{offline}") from exc

    def _check_sam_files(self) -> Path | None:
        """The ultralytics SAM checkpoint (checked), or None; ONNX pairs must be complete."""
        c = self.cfg
        if c.sam_backend == "onnx":
            if not (c.sam_encoder_path and c.sam_decoder_path):
                missing = "sam_decoder_path" if c.sam_encoder_path else "sam_encoder_path"
                raise ConfigError(f"detector.{missing} is not set: sam_backend=onnx needs both "
                                  "the SAM encoder and decoder ONNX files (or "
                                  "detector.sam_backend=box for box masks)")
            return None  # SamOnnx names a missing or unreadable file itself
        if c.sam_backend != "ultralytics":
            return None
        if not c.sam_path:
            raise ConfigError("detector.sam_path is not set: sam_backend=ultralytics needs a "
                              "SAM checkpoint such as MobileSAM's mobile_sam.pt (or "
                              "detector.sam_backend=box for box masks, onnx for ONNX files)")
        file = _existing_file(c.sam_path, "detector.sam_path", "SAM checkpoint")
        if file.suffix not in (".pt", ".pth"):
            raise ConfigError(f"detector.sam_path: {file} is not a PyTorch checkpoint (.pt); "
                              "for SAM ONNX files use detector.sam_backend=onnx")
        return file

    def _sam(self, sam_file: Path | None) -> None:
        c = self.cfg
        if c.sam_backend == "onnx":
            from .sam_onnx import SamOnnx

            self._sam_onnx = SamOnnx(c.sam_encoder_path, c.sam_decoder_path,
                                     providers=c.providers, threads=c.threads, prefix="detector")
            return
        if sam_file is None:  # box masks
            return
        from ultralytics import SAM

        known = _ultralytics_sam_names()
        if known and not ("sam3" in sam_file.stem
                          or any(sam_file.name.endswith(k) for k in known)):
            raise ConfigError(f"detector.sam_path: ultralytics picks the SAM architecture from "
                              f"the file name, and {sam_file.name!r} ends with none of "
                              f"{known}: rename the file (e.g. my_mobile_sam.pt for MobileSAM)")
        try:
            self._sam_ultralytics = SAM(str(sam_file))
        except Exception as exc:  # noqa: BLE001
            raise ConfigError(f"detector.sam_path: cannot load the SAM checkpoint {sam_file}: "
                              f"{type(exc).__name__}: {exc}") from exc

    # -- inference -------------------------------------------------------------------------
    def boxes(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """YOLO-World boxes (K, 4) x0, y0, x1, y1 in image pixels, scores (K,), class ids (K,),
        best first, of an (H, W, 3) uint8 RGB image."""
        c = self.cfg
        bgr = np.ascontiguousarray(rgb[..., ::-1])  # ultralytics reads numpy images as BGR
        result = self.model.predict(bgr, conf=c.conf, iou=c.iou, imgsz=c.imgsz,
                                    max_det=c.max_det, agnostic_nms=c.agnostic_nms,
                                    verbose=False, device=c.device)[0]
        b = result.boxes
        xyxy = b.xyxy.detach().cpu().numpy().astype(np.float64).reshape(-1, 4)
        scores = b.conf.detach().cpu().numpy().astype(np.float64).reshape(-1)
        classes = b.cls.detach().cpu().numpy().astype(np.int64).reshape(-1)
        return xyxy, scores, classes

    def detect(self, frame: Frame) -> list[Detection]:
        rgb = rgb_uint8(frame)
        boxes, scores, classes = self.boxes(rgb)
        H, W = rgb.shape[:2]
        windows = [pixel_box(b, W, H) for b in boxes]
        keep = [i for i, (x0, y0, x1, y1) in enumerate(windows) if x1 > x0 and y1 > y0]
        if not keep:
            return []
        masks = self._masks(rgb, frame.depth, boxes[keep], [windows[i] for i in keep])
        out: list[Detection] = []
        for i, mask in zip(keep, masks):
            if mask is None or not mask.any():
                continue
            label = self.vocabulary[int(classes[i])] if 0 <= classes[i] < len(self.vocabulary) \
                else str(int(classes[i]))
            score = float(np.clip(scores[i], 0.0, 1.0))
            out.append(Detection(mask, label, score, Detection.box_of(mask)))
        return out

    def _masks(self, rgb: np.ndarray, depth: np.ndarray, boxes: np.ndarray,
               windows: list[tuple[int, int, int, int]]) -> list[np.ndarray | None]:
        H, W = rgb.shape[:2]
        if self._sam_onnx is not None:
            image = self._sam_onnx.encode(rgb)
            masks: list[np.ndarray | None] = [self._sam_onnx.mask_for_box(image, b)[0]
                                              for b in boxes]
        elif self._sam_ultralytics is not None:
            masks = self._ultralytics_masks(rgb, boxes)
        else:
            valid = np.isfinite(depth) & (depth > 0)
            masks = []
            for x0, y0, x1, y1 in windows:
                m = np.zeros((H, W), bool)
                m[y0:y1, x0:x1] = valid[y0:y1, x0:x1]
                masks.append(m)
            return masks
        if self.cfg.clip_to_box:
            for k, (m, (x0, y0, x1, y1)) in enumerate(zip(masks, windows)):
                if m is not None:
                    inside = np.zeros((H, W), bool)
                    inside[y0:y1, x0:x1] = True
                    masks[k] = m & inside
        return masks

    def _ultralytics_masks(self, rgb: np.ndarray, boxes: np.ndarray) -> list[np.ndarray | None]:
        """One mask per box from ultralytics SAM, prompted with all boxes in one call."""
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        # conf=0: keep every box's mask (SAM filters masks by its predicted IoU otherwise)
        result = self._sam_ultralytics.predict(bgr, bboxes=boxes.tolist(), conf=0.0,
                                               verbose=False, device=self.cfg.device)[0]
        out: list[np.ndarray | None] = [None] * len(boxes)
        if result.masks is None:
            return out
        data = result.masks.data.detach().cpu().numpy().astype(bool)
        # the results' "class" is the index of the prompt box each mask answers
        prompt = result.boxes.cls.detach().cpu().numpy().astype(np.int64).reshape(-1)
        H, W = rgb.shape[:2]
        for m, k in zip(data, prompt):
            if 0 <= k < len(out) and m.shape == (H, W):
                out[k] = m
        return out


def _clip_problem() -> str:
    """Why ultralytics' CLIP (the ``clip`` package, OpenAI's API) cannot be used, or ""."""
    try:
        found = importlib.util.find_spec("clip") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return "the 'clip' package is not installed"
    try:
        import clip
    except Exception as exc:  # noqa: BLE001 - e.g. forks that need pkg_resources
        return f"'import clip' fails ({type(exc).__name__}: {exc})"
    if not (hasattr(clip, "load") and hasattr(clip, "tokenize")):
        return ("the installed 'clip' module is not OpenAI CLIP (PyPI's 'clip' is an unrelated "
                "package)")
    return ""


def _ultralytics_sam_names() -> list[str]:
    """The checkpoint file names ultralytics' ``build_sam`` knows (by suffix)."""
    try:
        from ultralytics.models.sam.build import sam_model_map
    except Exception:  # noqa: BLE001 - internal layout of another package
        return []
    return sorted(sam_model_map)


def _check_ranges(c: YoloWorldDetectorConfig) -> None:
    if c.sam_backend not in SAM_BACKENDS:
        raise ConfigError(f"detector.sam_backend must be one of {SAM_BACKENDS}, "
                          f"got {c.sam_backend!r}")
    if not 0.0 <= c.conf <= 1.0:
        raise ConfigError(f"detector.conf must be in [0, 1], got {c.conf}")
    if not 0.0 <= c.iou <= 1.0:
        raise ConfigError(f"detector.iou must be in [0, 1], got {c.iou}")
    if c.max_det < 1:
        raise ConfigError(f"detector.max_det must be >= 1, got {c.max_det}")
    if c.imgsz < 32 or c.imgsz % 32:
        raise ConfigError(f"detector.imgsz must be a positive multiple of 32, got {c.imgsz}")
    if c.threads < 0:
        raise ConfigError(f"detector.threads must be >= 0, got {c.threads}")


def register(registry) -> None:  # type: ignore[no-untyped-def]
    registry.register(
        kind="detector",
        name="yolo_world",
        factory=YoloWorldDetector,
        config=YoloWorldDetectorConfig,
        requires=("torch", "ultralytics", "torchvision"),
        description="YOLO-World boxes (ultralytics) -> SAM/MobileSAM masks (ultralytics, "
                    "ONNX) or box masks on valid depth; needs physgraph[yolo]",
    )
