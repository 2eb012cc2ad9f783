"""SAM / MobileSAM box- and point-prompted masks through ONNX Runtime (the standard split
export).

Not a plugin: the ``onnx`` detector uses it to turn boxes into masks (the paper's
YOLO-World -> MobileSAM step), the ``sam`` part segmenter to prompt a grid of points
(SAM's automatic mask generator). Two files:

* the image encoder, input ``images`` / ``input_image`` float32 1x3xSxS (S = 1024 for
  SAM and MobileSAM): the image resized so its longest side is S, normalised with SAM's
  pixel mean/std (0-255 scale) and zero-padded at the bottom/right; output the image
  embeddings 1x256x64x64;
* the prompt decoder with the signature of ``segment_anything/utils/onnx.py``: inputs
  ``image_embeddings``, ``point_coords`` (1, N, 2) in the resized frame, ``point_labels``
  (1, N), ``mask_input`` (1, 1, 256, 256), ``has_mask_input`` (1,), ``orig_im_size`` (2,);
  outputs ``masks`` (logits at ``orig_im_size``), ``iou_predictions``, ``low_res_masks``.

A box is prompted as its two corners with labels 2 and 3, as SAM's prompt encoder embeds
boxes; a point as label 1 plus a padding point labelled -1. Exports differ in names
(EfficientSAM-style ``batched_point_coords`` with an extra axis, decoders without
``orig_im_size`` that return low-resolution logits), so names and ranks are read from the
sessions and low-resolution logits are un-padded and resized here exactly as SAM's
``postprocess_masks`` does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from physgraph_core.errors import ConfigError

from ..onnx_session import find_name, numpy_type, open_session, pick_name, static_dim

SAM_PIXEL_MEAN = np.array([123.675, 116.28, 103.53], np.float32)
SAM_PIXEL_STD = np.array([58.395, 57.12, 57.375], np.float32)
SAM_IMAGE_SIZE = 1024  # where the encoder's input size is not fixed by the export
MASK_THRESHOLD = 0.0  # SAM's logit threshold
BOX_LABELS = (2.0, 3.0)  # top-left and bottom-right box corners in SAM's prompt encoder
POINT_LABEL = 1.0  # a foreground point
PAD_LABEL = -1.0  # SAM's "not a point" padding, added to prompts without a box

ENCODER_INPUTS = ("images", "input_image", "image", "pixel_values", "input")
ENCODER_OUTPUTS = ("image_embeddings", "image_embedding", "embeddings", "image_embeds")
DECODER_REQUIRED = {
    "image_embeddings": ("image_embeddings", "image_embedding", "embeddings"),
    "point_coords": ("point_coords", "batched_point_coords", "coords", "points"),
    "point_labels": ("point_labels", "batched_point_labels", "labels"),
}
DECODER_OPTIONAL = {
    "mask_input": ("mask_input", "mask_inputs"),
    "has_mask_input": ("has_mask_input",),
    "orig_im_size": ("orig_im_size", "orig_size", "original_size", "orig_image_size"),
}
MASK_OUTPUTS = ("masks", "output_masks", "pred_masks")
LOW_RES_OUTPUTS = ("low_res_masks", "low_res_logits")
IOU_OUTPUTS = ("iou_predictions", "iou_scores", "iou_pred", "scores")


@dataclass
class SamImage:
    """One image encoded once, prompted by many boxes."""

    embeddings: np.ndarray  # (1, 256, 64, 64) for SAM
    orig_hw: tuple[int, int]
    resized_hw: tuple[int, int]  # the image inside the padded SxS encoder input


def resized_shape(h: int, w: int, long_side: int) -> tuple[int, int]:
    """SAM's ``ResizeLongestSide.get_preprocess_shape``."""
    scale = long_side / max(h, w)
    return int(h * scale + 0.5), int(w * scale + 0.5)


class SamOnnx:
    """Box or point prompts -> masks with a SAM-family encoder/decoder pair of ONNX files."""

    def __init__(self, encoder_path: str, decoder_path: str, *, providers: Sequence[str],
                 threads: int, prefix: str = "detector", encoder_key: str = "sam_encoder_path",
                 decoder_key: str = "sam_decoder_path") -> None:
        ekey, dkey = f"{prefix}.{encoder_key}", f"{prefix}.{decoder_key}"
        self.encoder = open_session(encoder_path, ekey, "SAM image encoder",
                                    providers=providers, threads=threads, prefix=prefix)
        self.decoder = open_session(decoder_path, dkey, "SAM mask decoder",
                                    providers=providers, threads=threads, prefix=prefix)
        self._bind_encoder(ekey)
        self._bind_decoder(dkey)

    # -- binding names ---------------------------------------------------------------------
    def _bind_encoder(self, key: str) -> None:
        inputs = {i.name: i for i in self.encoder.get_inputs()}
        name = pick_name(list(inputs), ENCODER_INPUTS, "image input", "SAM image encoder", key)
        shape = list(inputs[name].shape)
        if len(shape) == 4 and shape[1] == 3:
            self.layout, spatial = "nchw", shape[2:]
        elif len(shape) == 4 and shape[3] == 3:
            self.layout, spatial = "nhwc", shape[1:3]
        elif len(shape) == 3 and shape[2] == 3:
            self.layout, spatial = "hwc", shape[:2]
        else:
            raise ConfigError(f"{key}: the SAM encoder input {name!r} has shape {shape}; "
                              "expected 1x3xSxS (or SxSx3)")
        sizes = {static_dim(d) for d in spatial} - {None}
        if len(sizes) > 1:
            raise ConfigError(f"{key}: the SAM encoder input {name!r} is not square: {shape}")
        self.image_size = sizes.pop() if sizes else SAM_IMAGE_SIZE
        self.image_input = name
        self.image_dtype = numpy_type(inputs[name].type)
        outputs = [o.name for o in self.encoder.get_outputs()]
        self.embedding_output = pick_name(outputs, ENCODER_OUTPUTS, "image embeddings output",
                                          "SAM image encoder", key)

    def _bind_decoder(self, key: str) -> None:
        inputs = {i.name: i for i in self.decoder.get_inputs()}
        names = list(inputs)
        self.dec_in: dict[str, str] = {}
        for role, aliases in DECODER_REQUIRED.items():
            self.dec_in[role] = pick_name(names, aliases, f"{role!r} input", "SAM mask decoder",
                                          key, single_ok=False)
        for role, aliases in DECODER_OPTIONAL.items():
            found = find_name(names, aliases)
            if found is not None:
                self.dec_in[role] = found
        unknown = sorted(set(names) - set(self.dec_in.values()))
        if unknown:
            raise ConfigError(f"{key}: the SAM mask decoder has inputs {unknown} this backend "
                              f"does not know how to fill; the model has {names} (expected "
                              "the segment_anything/utils/onnx.py signature)")
        self.dec_types = {role: numpy_type(inputs[n].type) for role, n in self.dec_in.items()}
        coords_shape = list(inputs[self.dec_in["point_coords"]].shape)
        self.coords_rank = len(coords_shape)
        # prompts per decoder call: several where the export left the prompt axis dynamic
        # ((B, N, 2), or (1, B, N, 2) batched exports), else one
        axis = 1 if self.coords_rank == 4 else 0
        self.prompt_batch_dynamic = static_dim(coords_shape[axis]) is None
        self.mask_input_shape = self._mask_input_shape(inputs, key)
        outputs = [o.name for o in self.decoder.get_outputs()]
        full = find_name(outputs, MASK_OUTPUTS)
        self.mask_output = full or find_name(outputs, LOW_RES_OUTPUTS)
        # official decoders upsample to orig_im_size themselves; others return logits over
        # the padded encoder frame, which _to_image un-pads and resizes
        self.masks_at_image_size = full is not None and "orig_im_size" in self.dec_in
        if self.mask_output is None:
            raise ConfigError(f"{key}: the SAM mask decoder has no mask output (looked for "
                              f"{list(MASK_OUTPUTS + LOW_RES_OUTPUTS)}); the model has {outputs}")
        self.iou_output = find_name(outputs, IOU_OUTPUTS)

    def _mask_input_shape(self, inputs: dict[str, Any], key: str) -> tuple[int, ...]:
        if "mask_input" not in self.dec_in:
            return ()
        shape = list(inputs[self.dec_in["mask_input"]].shape)
        if len(shape) != 4:
            raise ConfigError(f"{key}: the SAM decoder input {self.dec_in['mask_input']!r} has "
                              f"shape {shape}; expected (1, 1, 256, 256)")
        side = self.image_size // 4
        return tuple(static_dim(d) or f for d, f in zip(shape, (1, 1, side, side)))

    # -- inference -------------------------------------------------------------------------
    def encode(self, rgb: np.ndarray) -> SamImage:
        """Run the encoder once on an (H, W, 3) uint8 RGB image."""
        h, w = rgb.shape[:2]
        nh, nw = resized_shape(h, w, self.image_size)
        resized = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR).astype(np.float32)
        padded = np.zeros((self.image_size, self.image_size, 3), np.float32)
        padded[:nh, :nw] = (resized - SAM_PIXEL_MEAN) / SAM_PIXEL_STD
        if self.layout == "nchw":
            blob = padded.transpose(2, 0, 1)[None]
        elif self.layout == "nhwc":
            blob = padded[None]
        else:
            blob = padded
        out = self.encoder.run([self.embedding_output],
                               {self.image_input: np.ascontiguousarray(blob, self.image_dtype)})
        return SamImage(out[0], (h, w), (nh, nw))

    def mask_for_box(self, image: SamImage, box: Sequence[float]) -> tuple[np.ndarray, float]:
        """The (H, W) bool mask SAM predicts for box ``(x0, y0, x1, y1)`` (image pixels),
        and its predicted IoU (1.0 where the export has no IoU output)."""
        corners = np.array(box, np.float64).reshape(1, 2, 2)
        logits, ious = self.decode(image, corners, np.array([BOX_LABELS]))
        logits = logits[0]
        best, iou = 0, 1.0
        if ious is not None:
            best = int(np.argmax(ious[0]))
            iou = float(np.clip(ious[0, best], 0.0, 1.0))
        return logits[best] > MASK_THRESHOLD, iou

    def masks_for_points(self, image: SamImage, points: np.ndarray, *, batch: int = 64
                         ) -> tuple[np.ndarray, np.ndarray | None]:
        """SAM's multimask answer to each single foreground point, as the automatic mask
        generator prompts it: ``points`` (P, 2) x, y in image pixels -> logits
        (P, M, H, W) at the image size and predicted IoUs (P, M) (None where the export
        has no IoU output). Official exports return SAM's single-mask token first and
        then the M = 3 multimask outputs; that first mask is dropped, as SAM does for
        ``multimask_output=True``. Each point gets SAM's padding point (label -1), as in
        the official ONNX example for prompts without a box."""
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        step = max(1, batch) if self.prompt_batch_dynamic else 1
        all_logits, all_ious = [], []
        for i in range(0, len(pts), step):
            chunk = pts[i:i + step]
            coords = np.stack([chunk, np.zeros_like(chunk)], axis=1)  # (B, 2, 2)
            labels = np.tile(np.array([[POINT_LABEL, PAD_LABEL]]), (len(chunk), 1))
            logits, ious = self.decode(image, coords, labels)
            all_logits.append(logits)
            all_ious.append(ious)
        h, w = image.orig_hw
        if not all_logits:
            return np.zeros((0, 0, h, w), np.float32), None
        logits = np.concatenate(all_logits)
        ious = None if any(x is None for x in all_ious) else np.concatenate(all_ious)
        if logits.shape[1] == 4:  # single-mask token first (official export, all masks)
            logits = logits[:, 1:]
            ious = ious[:, 1:] if ious is not None else None
        return logits, ious

    def decode(self, image: SamImage, coords: np.ndarray, labels: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the decoder on B prompts at once: ``coords`` (B, N, 2) x, y in image pixels,
        ``labels`` (B, N) -> logits (B, M, H, W) at the image size and predicted IoUs
        (B, M), or None where the export has no IoU output (or they do not match)."""
        h, w = image.orig_hw
        nh, nw = image.resized_hw
        coords = np.asarray(coords, np.float64) * np.array([nw / w, nh / h])
        labels = np.asarray(labels, np.float64)
        B = len(coords)
        if self.coords_rank == 4:
            coords, labels = coords[None], labels[None]
        feed = {
            "image_embeddings": image.embeddings,
            "point_coords": coords,
            "point_labels": labels,
        }
        if "mask_input" in self.dec_in:
            feed["mask_input"] = np.zeros(self.mask_input_shape)
        if "has_mask_input" in self.dec_in:
            feed["has_mask_input"] = np.zeros(1)
        if "orig_im_size" in self.dec_in:
            feed["orig_im_size"] = np.array([h, w])
        named = {self.dec_in[r]: np.ascontiguousarray(v, self.dec_types[r])
                 for r, v in feed.items()}
        wanted = [self.mask_output] + ([self.iou_output] if self.iou_output else [])
        out = self.decoder.run(wanted, named)
        raw = np.asarray(out[0], np.float32)
        raw = raw.reshape(B, -1, *raw.shape[-2:])
        logits = np.stack([np.stack([self._to_image(m, image) for m in prompt])
                           for prompt in raw])
        ious = None
        if self.iou_output is not None:
            scores = np.asarray(out[1], np.float32)
            if scores.size == B * logits.shape[1]:
                ious = scores.reshape(B, -1)
        return logits, ious

    def _to_image(self, logits: np.ndarray, image: SamImage) -> np.ndarray:
        """Logits at the image size; low-res logits cover the padded encoder frame."""
        h, w = image.orig_hw
        if self.masks_at_image_size and logits.shape == (h, w):
            return logits
        nh, nw = image.resized_hw
        s = self.image_size
        full = cv2.resize(logits, (s, s), interpolation=cv2.INTER_LINEAR)[:nh, :nw]
        return cv2.resize(full, (w, h), interpolation=cv2.INTER_LINEAR)
