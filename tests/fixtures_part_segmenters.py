"""Shared test fixtures (part segmenter backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them.

``point_decoder``: SAM's official decoder signature (``segment_anything/utils/onnx.py``,
all four mask tokens, ``masks`` at ``orig_im_size``) answering a foreground point
(label 1; padding points labelled -1 are ignored) with four squares centred on it, in
the resized 1024 frame. Mask ``m`` has half-side ``POINT_MASKS[m].half`` (1024-frame
pixels), logits ``sharpness * (half - chebyshev distance) / 4`` and predicted IoU
``POINT_MASKS[m].iou``, so which masks pass SAM's IoU and stability filters is known:

* 0, the single-mask token: the largest square, IoU 0.99 (multimask prompting drops it);
* 1: small, sharp (stability ~1), IoU 0.95;
* 2: medium, soft (stability ~0.3), IoU 0.93;
* 3: large, sharp, IoU 0.5.

The image encoder is ``fixtures_onnx.build_sam_encoder``'s. ``dynamic_batch`` exports the
prompt axis dynamic (B prompts per call), as some exports do.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from fixtures_onnx import OFFICIAL_DECODER_INPUTS, SAM_SIZE, _export, build_sam_encoder


@dataclass(frozen=True)
class PointMask:
    half: float  # half side of the square, resized-frame pixels
    sharpness: float
    iou: float


POINT_MASKS = (PointMask(200.0, 100.0, 0.99), PointMask(48.0, 100.0, 0.95),
               PointMask(96.0, 0.3, 0.93), PointMask(160.0, 100.0, 0.5))


def build_point_decoder(path: Path, *, dynamic_batch: bool = False) -> Path:
    import torch
    import torch.nn.functional as F

    half = torch.tensor([m.half for m in POINT_MASKS]).view(1, 4, 1, 1)
    sharp = torch.tensor([m.sharpness for m in POINT_MASKS]).view(1, 4, 1, 1)
    ious = torch.tensor([[m.iou for m in POINT_MASKS]])

    class PointDecoder(torch.nn.Module):
        def forward(self, image_embeddings, point_coords, point_labels, mask_input,
                    has_mask_input, orig_im_size):
            fg = (point_labels == 1).float().unsqueeze(-1)  # (B, N, 1)
            c = (point_coords * fg).sum(1) / fg.sum(1).clamp(min=1.0)  # (B, 2)
            g = (torch.arange(256, dtype=torch.float32) + 0.5) * 4  # low-res pixel centres
            dx = (g.view(1, 1, 1, 256) - c[:, 0].view(-1, 1, 1, 1)).abs()
            dy = (g.view(1, 1, 256, 1) - c[:, 1].view(-1, 1, 1, 1)).abs()
            dist = torch.maximum(dx, dy)  # (B, 1, 256, 256)
            keep_inputs = 1e-3 * (torch.tanh(image_embeddings.mean())
                                  + has_mask_input.sum() * mask_input.mean())
            low = sharp * (half - dist) / 4 + keep_inputs  # (B, 4, 256, 256)
            masks = F.interpolate(low, size=(SAM_SIZE, SAM_SIZE), mode="bilinear",
                                  align_corners=False)
            size = orig_im_size.to(torch.float32)
            pre = torch.floor(size * (SAM_SIZE / torch.max(size)) + 0.5).to(torch.int64)
            masks = masks[..., : pre[0], : pre[1]]
            hw = orig_im_size.to(torch.int64)
            masks = F.interpolate(masks, size=(hw[0], hw[1]), mode="bilinear",
                                  align_corners=False)
            return masks, ious.expand(point_coords.shape[0], 4), low

    args = (torch.zeros(1, 256, 64, 64), torch.tensor([[[500.0, 400.0], [0.0, 0.0]]]),
            torch.tensor([[1.0, -1.0]]), torch.zeros(1, 1, 256, 256), torch.zeros(1),
            torch.tensor([120.0, 160.0]))
    names = list(OFFICIAL_DECODER_INPUTS)
    dyn = {names[1]: {1: "num_points"}, names[2]: {1: "num_points"}}
    if dynamic_batch:
        dyn = {names[1]: {0: "prompts", 1: "num_points"}, names[2]: {0: "prompts", 1: "num_points"}}
    return _export(PointDecoder(), args, path, names,
                   ["masks", "iou_predictions", "low_res_masks"], dyn)


@dataclass(frozen=True)
class SamPartModels:
    encoder: Path
    point_decoder: Path
    point_decoder_batched: Path


@pytest.fixture(scope="session")
def sam_part_models(tmp_path_factory: pytest.TempPathFactory) -> SamPartModels:
    pytest.importorskip("onnxruntime")
    pytest.importorskip("torch")
    d = tmp_path_factory.mktemp("sam_part_models")
    return SamPartModels(
        encoder=build_sam_encoder(d / "sam_encoder.onnx"),
        point_decoder=build_point_decoder(d / "point_decoder.onnx"),
        point_decoder_batched=build_point_decoder(d / "point_decoder_b.onnx",
                                                  dynamic_batch=True),
    )


@pytest.fixture(scope="session")
def conformance_part_segmenter_sam(sam_part_models: SamPartModels) -> dict[str, object]:
    """The tiny point decoder on a small grid (the squares of mask 1 pass the filters)."""
    return {"encoder_path": str(sam_part_models.encoder),
            "decoder_path": str(sam_part_models.point_decoder),
            "points_per_side": 4, "threads": 1}
