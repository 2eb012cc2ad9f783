"""Shared test fixtures (onnx backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them.

The models have the real input/output signatures of the exports users bring, with
outputs we can predict:

* ``yolo``: ultralytics layout, input ``images`` 1x3x64x64, output (1, 4 + 3, 4). Anchor 0
  is the box of the "warm" pixels (red - blue > 0.15) with class-0 score 0.9, anchor 1
  the same box grown by 2 px with score 0.8 (a duplicate for NMS), anchor 2 the green
  pixels' box (class 1, 0.7), anchor 3 the blue pixels' box (class 2, 0.1: below any
  sensible threshold).
* ``sam_encoder`` / ``sam_decoder``: SAM's split export. The encoder is a random 1x1 conv
  on a 16x pooled image (1x256x64x64); the decoder has the official
  ``segment_anything/utils/onnx.py`` inputs and outputs, and its low-res logits are
  positive exactly inside the prompt box (corners labelled 2 and 3), upsampled, un-padded
  and resized to ``orig_im_size`` as the official export does.
* ``colour_map``: a dense encoder whose feature map is each 8x8 patch's mean normalised
  colour plus a constant channel, (B, 4, 4, 4) for a 32x32 input.
* ``tokens``: ViT-like, random patch embedding, (B, 1 + 16, 16) tokens; the CLS token
  depends on the patches (as if it attended to them).
* ``pooled``: CLIP-like, (B, 8) pooled embedding, dynamic batch.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

YOLO_VOCABULARY = ["red box", "green box", "blue box"]
YOLO_SIZE = 64
SAM_SIZE = 1024
EMBED_SIZE = 32


def _export(module, args: tuple, path: Path, inputs: list[str], outputs: list[str],
            dynamic: dict | None = None) -> Path:
    import torch

    module.eval()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, args, str(path), input_names=inputs, output_names=outputs,
                          dynamic_axes=dynamic, opset_version=17, dynamo=False)
    return path


def _bbox(mask, size: int):
    """(cx, cy, w, h) of a (1, S, S) bool mask in pixel units, and whether it is non-empty."""
    import torch

    idx = torch.arange(size, dtype=torch.float32)
    xs, ys = idx.view(1, 1, size), idx.view(1, size, 1)
    big, none = torch.tensor(float(size)), torch.tensor(0.0)
    x0 = torch.where(mask, xs, big).amin(dim=(1, 2))
    x1 = torch.where(mask, xs + 1, none).amax(dim=(1, 2))
    y0 = torch.where(mask, ys, big).amin(dim=(1, 2))
    y1 = torch.where(mask, ys + 1, none).amax(dim=(1, 2))
    present = mask.float().amax(dim=(1, 2))
    return (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0, present


def build_yolo(path: Path, *, transposed: bool = False, input_name: str = "images") -> Path:
    import torch

    class TinyYolo(torch.nn.Module):
        def forward(self, images):
            r, g, b = images[:, 0], images[:, 1], images[:, 2]
            warm = (r - b) > 0.15
            green = (g - torch.maximum(r, b)) > 0.15
            blue = (b - torch.maximum(r, g)) > 0.15
            zero = torch.zeros(1)
            cx, cy, w, h, p = _bbox(warm, YOLO_SIZE)
            a0 = [cx, cy, w, h, 0.9 * p, zero, zero]
            a1 = [cx, cy, w + 4, h + 4, 0.8 * p, zero, zero]
            cx, cy, w, h, p = _bbox(green, YOLO_SIZE)
            a2 = [cx, cy, w, h, zero, 0.7 * p, zero]
            cx, cy, w, h, p = _bbox(blue, YOLO_SIZE)
            a3 = [cx, cy, w, h, zero, zero, 0.1 * p]
            out = torch.stack([torch.stack(a, dim=1) for a in (a0, a1, a2, a3)], dim=2)
            return out.transpose(1, 2) if transposed else out  # (1, 7, 4) or (1, 4, 7)

    x = torch.zeros(1, 3, YOLO_SIZE, YOLO_SIZE)
    return _export(TinyYolo(), (x,), path, [input_name], ["output0"])


def build_sam_encoder(path: Path) -> Path:
    import torch

    class TinyEncoder(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            torch.manual_seed(0)
            self.proj = torch.nn.Conv2d(3, 256, 1)

        def forward(self, images):
            return self.proj(torch.nn.functional.avg_pool2d(images, 16))

    x = torch.zeros(1, 3, SAM_SIZE, SAM_SIZE)
    return _export(TinyEncoder(), (x,), path, ["images"], ["image_embeddings"])


OFFICIAL_DECODER_INPUTS = ["image_embeddings", "point_coords", "point_labels", "mask_input",
                           "has_mask_input", "orig_im_size"]


def build_sam_decoder(path: Path, *, low_res_only: bool = False, batched: bool = False,
                      input_names: list[str] | None = None) -> Path:
    """The official decoder signature; ``low_res_only`` drops ``orig_im_size`` and
    ``masks`` (a variant export that leaves the upsampling to the caller); ``batched``
    is a variant with only ``batched_point_coords`` (1, 1, N, 2) and
    ``batched_point_labels`` (1, 1, N) prompts and low-res ``output_masks``."""
    import torch
    import torch.nn.functional as F

    class TinyDecoder(torch.nn.Module):
        def low_res(self, image_embeddings, point_coords, point_labels, mask_input,
                    has_mask_input):
            lab = point_labels.unsqueeze(-1)
            c0 = (point_coords * (lab == 2).float()).sum(1)  # (1, 2) top-left corner
            c1 = (point_coords * (lab == 3).float()).sum(1)
            g = (torch.arange(256, dtype=torch.float32) + 0.5) * 4  # low-res pixel centres
            X, Y = g.view(1, 1, 1, 256), g.view(1, 1, 256, 1)
            x0, y0 = c0[:, 0].view(1, 1, 1, 1), c0[:, 1].view(1, 1, 1, 1)
            x1, y1 = c1[:, 0].view(1, 1, 1, 1), c1[:, 1].view(1, 1, 1, 1)
            inside = torch.minimum(torch.minimum(X - x0, x1 - X), torch.minimum(Y - y0, y1 - Y))
            keep_inputs = 1e-3 * (torch.tanh(image_embeddings.mean())
                                  + has_mask_input.sum() * mask_input.mean())
            logits = inside / 4 + keep_inputs
            iou = torch.sigmoid(image_embeddings.mean()).view(1, 1)
            return logits, iou

    class OfficialDecoder(TinyDecoder):
        def forward(self, image_embeddings, point_coords, point_labels, mask_input,
                    has_mask_input, orig_im_size):
            low, iou = self.low_res(image_embeddings, point_coords, point_labels, mask_input,
                                    has_mask_input)
            masks = F.interpolate(low, size=(SAM_SIZE, SAM_SIZE), mode="bilinear",
                                  align_corners=False)
            size = orig_im_size.to(torch.float32)
            pre = torch.floor(size * (SAM_SIZE / torch.max(size)) + 0.5).to(torch.int64)
            masks = masks[..., : pre[0], : pre[1]]
            hw = orig_im_size.to(torch.int64)
            masks = F.interpolate(masks, size=(hw[0], hw[1]), mode="bilinear",
                                  align_corners=False)
            return masks, iou, low

    class LowResDecoder(TinyDecoder):
        def forward(self, image_embeddings, point_coords, point_labels, mask_input,
                    has_mask_input):
            low, iou = self.low_res(image_embeddings, point_coords, point_labels, mask_input,
                                    has_mask_input)
            return low, iou

    class BatchedDecoder(TinyDecoder):
        def forward(self, image_embeddings, batched_point_coords, batched_point_labels):
            low, iou = self.low_res(image_embeddings, batched_point_coords[:, 0],
                                    batched_point_labels[:, 0], torch.zeros(1, 1, 256, 256),
                                    torch.zeros(1))
            return low, iou

    if batched:
        names = ["image_embeddings", "batched_point_coords", "batched_point_labels"]
        args3 = (torch.zeros(1, 256, 64, 64), torch.zeros(1, 1, 2, 2),
                 torch.tensor([[[2.0, 3.0]]]))
        return _export(BatchedDecoder(), args3, path, names, ["output_masks", "iou_predictions"],
                       {names[1]: {2: "num_points"}, names[2]: {2: "num_points"}})
    args = [torch.zeros(1, 256, 64, 64), torch.zeros(1, 2, 2), torch.tensor([[2.0, 3.0]]),
            torch.zeros(1, 1, 256, 256), torch.zeros(1), torch.tensor([120.0, 160.0])]
    names = list(input_names or OFFICIAL_DECODER_INPUTS)
    dyn = {names[1]: {1: "num_points"}, names[2]: {1: "num_points"}}
    if low_res_only:
        return _export(LowResDecoder(), tuple(args[:5]), path, names[:5],
                       ["low_res_masks", "iou_predictions"], dyn)
    return _export(OfficialDecoder(), tuple(args), path, names,
                   ["masks", "iou_predictions", "low_res_masks"], dyn)


def build_colour_map_encoder(path: Path) -> Path:
    import torch

    class ColourMap(torch.nn.Module):
        def forward(self, pixel_values):
            pooled = torch.nn.functional.avg_pool2d(pixel_values, 8)
            return torch.cat([pooled, torch.ones_like(pooled[:, :1])], dim=1)  # (B, 4, 4, 4)

    x = torch.zeros(1, 3, EMBED_SIZE, EMBED_SIZE)
    return _export(ColourMap(), (x,), path, ["pixel_values"], ["feature_map"],
                   {"pixel_values": {0: "batch"}, "feature_map": {0: "batch"}})


def build_token_encoder(path: Path) -> Path:
    import torch

    class Tokens(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            torch.manual_seed(1)
            self.patch = torch.nn.Conv2d(3, 16, 8, stride=8)
            self.cls = torch.nn.Parameter(torch.randn(1, 1, 16))

        def forward(self, pixel_values):
            t = torch.relu(self.patch(pixel_values).flatten(2).transpose(1, 2))  # (B, 16, 16)
            cls = self.cls + t.mean(dim=1, keepdim=True)  # as if it attended to the patches
            return torch.cat([cls, t], dim=1)

    x = torch.zeros(1, 3, EMBED_SIZE, EMBED_SIZE)
    return _export(Tokens(), (x,), path, ["pixel_values"], ["last_hidden_state"],
                   {"pixel_values": {0: "batch"}, "last_hidden_state": {0: "batch"}})


def build_pooled_encoder(path: Path) -> Path:
    import torch

    class Pooled(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            torch.manual_seed(2)
            self.conv = torch.nn.Conv2d(3, 12, 3, padding=1)
            self.head = torch.nn.Linear(12, 8)

        def forward(self, pixel_values):
            return self.head(torch.relu(self.conv(pixel_values)).mean(dim=(2, 3)))

    x = torch.zeros(2, 3, EMBED_SIZE, EMBED_SIZE)
    return _export(Pooled(), (x,), path, ["pixel_values"], ["image_embeds"],
                   {"pixel_values": {0: "batch"}, "image_embeds": {0: "batch"}})


@dataclass(frozen=True)
class OnnxModels:
    """Paths of the tiny models, built once per test session."""

    yolo: Path
    yolo_transposed: Path
    sam_encoder: Path
    sam_decoder: Path
    sam_decoder_low_res: Path
    sam_decoder_batched: Path
    sam_decoder_renamed: Path
    colour_map: Path
    tokens: Path
    pooled: Path


@pytest.fixture(scope="session")
def onnx_models(tmp_path_factory: pytest.TempPathFactory) -> OnnxModels:
    pytest.importorskip("onnxruntime")
    pytest.importorskip("torch")
    d = tmp_path_factory.mktemp("onnx_models")
    renamed = list(OFFICIAL_DECODER_INPUTS)
    renamed[1] = "prompt_points"
    return OnnxModels(
        yolo=build_yolo(d / "yolo.onnx"),
        yolo_transposed=build_yolo(d / "yolo_t.onnx", transposed=True),
        sam_encoder=build_sam_encoder(d / "sam_encoder.onnx"),
        sam_decoder=build_sam_decoder(d / "sam_decoder.onnx"),
        sam_decoder_low_res=build_sam_decoder(d / "sam_decoder_low.onnx", low_res_only=True),
        sam_decoder_batched=build_sam_decoder(d / "sam_decoder_batched.onnx", batched=True),
        sam_decoder_renamed=build_sam_decoder(d / "sam_decoder_renamed.onnx",
                                              input_names=renamed),
        colour_map=build_colour_map_encoder(d / "colour_map.onnx"),
        tokens=build_token_encoder(d / "tokens.onnx"),
        pooled=build_pooled_encoder(d / "pooled.onnx"),
    )


@pytest.fixture(scope="session")
def conformance_detector_onnx(onnx_models: OnnxModels) -> dict[str, object]:
    """YOLO boxes refined by SAM: finds the synthetic cabinet (a warm colour)."""
    return {"model_path": str(onnx_models.yolo), "vocabulary": list(YOLO_VOCABULARY),
            "sam_encoder_path": str(onnx_models.sam_encoder),
            "sam_decoder_path": str(onnx_models.sam_decoder)}


@pytest.fixture(scope="session")
def conformance_embedder_onnx(onnx_models: OnnxModels) -> dict[str, object]:
    """Dense MAP over ViT-style patch tokens (CLS dropped)."""
    return {"model_path": str(onnx_models.tokens), "mode": "dense"}
