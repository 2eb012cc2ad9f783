"""The model-backed and offline embedders: dino, clip, visual, combined, and TextEmbedder.

DINO and CLIP run on tiny random-weight models of the real architectures (built in
tests/fixtures_embedders.py), so these tests check loading, preprocessing, pooling and
the contract, not semantic quality. The text tests use the real packaged
all-MiniLM-L6-v2 weights (local, no network).
"""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from physgraph_core.errors import ConfigError
from physgraph_core.metrics.labels import in_top_k, lexical_similarity
from physgraph_core.toolkit.features import masked_average_pool
from physgraph_core.registry import load_registry
from physgraph_core.testing import check_embedder
from physgraph_core.types import Detection, Frame, Intrinsics

RED, BLUE, GREY = (220, 30, 30), (30, 30, 220), (128, 128, 128)


# --- scenes ---------------------------------------------------------------------------


def box_mask(shape: tuple[int, int], x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[y0:y1, x0:x1] = True
    return m


def det(mask: np.ndarray) -> Detection:
    return Detection(mask, "object", 1.0, Detection.box_of(mask))


def flat_frame(width: int = 160, height: int = 120, depth: float = 2.0,
               boxes: tuple[tuple[tuple[int, int, int, int], tuple[int, int, int], float],
                            ...] = ()) -> Frame:
    """A grey wall at ``depth`` with coloured fronto-parallel boxes (box, colour, depth)."""
    rgb = np.empty((height, width, 3), np.uint8)
    rgb[:] = GREY
    z = np.full((height, width), depth, np.float32)
    for (x0, y0, x1, y1), colour, d in boxes:
        rgb[y0:y1, x0:x1] = colour
        z[y0:y1, x0:x1] = d
    K = Intrinsics(width, height, 150.0, 150.0, width / 2 - 0.5, height / 2 - 0.5)
    return Frame(0, rgb, z, K, np.eye(4))


def two_colours() -> tuple[Frame, list[Detection]]:
    """Red and blue boxes of one size; detections: red, blue, an inner red box."""
    a, b, inner = (10, 20, 70, 100), (90, 20, 150, 100), (20, 30, 60, 90)
    frame = flat_frame(boxes=((a, RED, 2.0), (b, BLUE, 2.0)))
    shape = frame.depth.shape
    return frame, [det(box_mask(shape, *a)), det(box_mask(shape, *b)),
                   det(box_mask(shape, *inner))]


def create(cfg: dict[str, Any]) -> Any:
    return load_registry().create("embedder", cfg)


def assert_unit_rows(x: np.ndarray, n: int, dim: int) -> None:
    assert x.shape == (n, dim) and x.dtype == np.float32
    assert np.allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-5)


def common_checks(emb: Any, min_gap: float) -> np.ndarray:
    """Unit (N, dim) rows; same mask -> same row; red vs blue at least ``min_gap`` apart."""
    frame, dets = two_colours()
    x = emb.embed(frame, dets + [dets[0]])
    assert_unit_rows(x, 4, emb.dim)
    assert np.allclose(x[0], x[3], atol=1e-6), "the same mask must give the same feature"
    assert np.allclose(emb.embed(frame, dets[:1])[0], x[0], atol=1e-5), \
        "a detection's feature must not depend on the other detections"
    cos = x[:3] @ x[:3].T
    assert cos[0, 1] < cos[0, 2] - min_gap, f"red/blue {cos[0, 1]:.3f}, red/red {cos[0, 2]:.3f}"
    pixel = np.zeros(frame.depth.shape, bool)
    pixel[60, 40] = True
    assert_unit_rows(emb.embed(frame, [det(pixel)]), 1, emb.dim)
    assert emb.embed(frame, []).shape == (0, emb.dim)
    return x


# --- dino -----------------------------------------------------------------------------


def test_dino_features(tiny_dino_dir: Path) -> None:
    emb = create({"name": "dino", "model_path": str(tiny_dino_dir), "input_size": 64})
    assert emb.dim == 32
    common_checks(emb, min_gap=0.5)


def test_dinov3_with_register_tokens(tiny_dinov3_dir: Path) -> None:
    emb = create({"name": "dino", "model_path": str(tiny_dinov3_dir), "input_size": 96})
    assert emb.patch_grid(two_colours()[0].rgb).shape == (9, 12, 32)  # 160x120 -> 96x72 px
    common_checks(emb, min_gap=0.5)


def test_dino_area_pooling_is_map_over_the_upsampled_grid(tiny_dino_dir: Path) -> None:
    """The grid pooling shortcut equals the paper's MAP over a per-pixel feature map."""
    emb = create({"name": "dino", "model_path": str(tiny_dino_dir), "input_size": 128})
    frame = flat_frame(128, 96, boxes=(((10, 20, 70, 90), RED, 2.0),))
    grid = emb.patch_grid(frame.rgb)
    assert grid.shape == (12, 16, 32)  # 128x96 px exactly: 8 px per patch
    per_pixel = np.repeat(np.repeat(grid, 8, axis=0), 8, axis=1)
    rng = np.random.default_rng(0)
    masks = [rng.random((96, 128)) < p for p in (0.05, 0.3)]
    masks += [box_mask((96, 128), 13, 5, 51, 77), box_mask((96, 128), 40, 40, 41, 41)]
    got = emb.embed(frame, [det(m) for m in masks])
    assert np.allclose(got, masked_average_pool(per_pixel, masks), atol=1e-5)


def test_dino_missing_or_wrong_checkpoint(tiny_dino_dir: Path, tiny_clip_dir: Path,
                                          tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="embedder.model_path is not set"):
        create({"name": "dino"})
    with pytest.raises(ConfigError, match=r"embedder.model_path: checkpoint folder .*nope"):
        create({"name": "dino", "model_path": str(tmp_path / "nope")})
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match=r"embedder.model_path: .*empty/config.json not found"):
        create({"name": "dino", "model_path": str(tmp_path / "empty")})
    no_weights = tmp_path / "no_weights"
    no_weights.mkdir()
    (no_weights / "config.json").write_text((tiny_dino_dir / "config.json").read_text())
    with pytest.raises(ConfigError, match=r"embedder.model_path: no weights .*model.safetensors"):
        create({"name": "dino", "model_path": str(no_weights)})
    pth = tmp_path / "dinov2_vits14_pretrain.pth"
    pth.write_bytes(b"")
    with pytest.raises(ConfigError, match=r"embedder.model_path: .*\.pth is a file"):
        create({"name": "dino", "model_path": str(pth)})
    with pytest.raises(ConfigError, match="holds a 'clip' model"):
        create({"name": "dino", "model_path": str(tiny_clip_dir)})
    with pytest.raises(ConfigError, match="embedder.input_size"):
        create({"name": "dino", "model_path": str(tiny_dino_dir), "input_size": 4})


# --- clip -----------------------------------------------------------------------------


def clip_cfg(folder: Path, **kw: Any) -> dict[str, Any]:
    return {"name": "clip", "backend": "transformers", "model_path": str(folder), **kw}


def test_clip_transformers_features(tiny_clip_dir: Path) -> None:
    emb = create(clip_cfg(tiny_clip_dir))
    assert emb.dim == 16
    common_checks(emb, min_gap=0.1)
    text = emb.encode_text(["drawer", "a drawer", "fridge"])
    assert_unit_rows(text, 3, 16)
    assert emb.encode_text([]).shape == (0, 16)


def test_clip_greys_out_the_background(tiny_clip_dir: Path) -> None:
    """With mask_background the crop shows only the object: clutter around it is ignored."""
    frame, dets = two_colours()
    cluttered = Frame(0, frame.rgb.copy(), frame.depth, frame.intrinsics, frame.pose)
    cluttered.rgb[:15] = (0, 200, 0)  # inside the red box's crop window, outside its mask
    cluttered.rgb[:, :8] = (250, 250, 0)
    masked = create(clip_cfg(tiny_clip_dir))
    assert np.allclose(masked.embed(frame, dets[:1]), masked.embed(cluttered, dets[:1]),
                       atol=1e-6)
    context = create(clip_cfg(tiny_clip_dir, mask_background=False, crop_margin=0.3))
    assert not np.allclose(context.embed(frame, dets[:1]), context.embed(cluttered, dets[:1]),
                           atol=1e-3)


def test_clip_crop_at_the_image_border(tiny_clip_dir: Path) -> None:
    emb = create(clip_cfg(tiny_clip_dir))
    frame, _ = two_colours()
    corner = box_mask(frame.depth.shape, 0, 0, 3, 2)
    crops = emb.crops(frame, [det(corner)])
    assert crops.shape == (1, emb.size, emb.size, 3)
    assert_unit_rows(emb.embed(frame, [det(corner)]), 1, emb.dim)


def test_clip_missing_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="embedder.model_path is not set"):
        create({"name": "clip", "backend": "transformers"})
    with pytest.raises(ConfigError, match=r"embedder.model_path: .*config.json not found"):
        create(clip_cfg(tmp_path))
    with pytest.raises(ConfigError, match="embedder.backend must be one of"):
        create({"name": "clip", "backend": "jax"})


class _StubOpenClipModel:
    """open_clip's model API (encode_image / encode_text) over a transformers CLIP."""

    def __init__(self, hf: Any) -> None:
        self.hf = hf

    def eval(self) -> "_StubOpenClipModel":
        return self

    def encode_image(self, x: Any, normalize: bool = False) -> Any:
        return self.hf.get_image_features(pixel_values=x).pooler_output

    def encode_text(self, tokens: Any, normalize: bool = False) -> Any:
        return self.hf.get_text_features(input_ids=tokens).pooler_output


def _stub_open_clip(folder: Path, calls: list[tuple[str, Any]]) -> types.ModuleType:
    """A stand-in ``open_clip`` module with the 3.x functions the plugin calls."""
    from transformers import AutoTokenizer, CLIPModel

    hf = CLIPModel.from_pretrained(folder, local_files_only=True)
    tok = AutoTokenizer.from_pretrained(folder, local_files_only=True)
    mod = types.ModuleType("open_clip")

    def create_model_and_transforms(name: str, pretrained: str | None = None,
                                    device: Any = "cpu") -> tuple[Any, None, None]:
        calls.append(("create", (name, pretrained)))
        return _StubOpenClipModel(hf), None, None

    def get_tokenizer(name: str) -> Any:
        return lambda texts: tok(texts, padding="max_length", max_length=16,
                                 return_tensors="pt").input_ids

    mod.create_model_and_transforms = create_model_and_transforms  # type: ignore[attr-defined]
    mod.get_tokenizer = get_tokenizer  # type: ignore[attr-defined]
    mod.list_models = lambda: ["Tiny-ViT"]  # type: ignore[attr-defined]
    mod.get_model_preprocess_cfg = lambda m: {  # type: ignore[attr-defined]
        "size": (32, 32), "mean": (0.48145466, 0.4578275, 0.40821073),
        "std": (0.26862954, 0.26130258, 0.27577711)}
    return mod


def test_open_clip_backend_plumbing_matches_transformers(
        tiny_clip_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The open_clip path, against a stub of its API, gives the transformers features.

    open_clip cannot be imported here (torchvision); the real import is tested below.
    """
    calls: list[tuple[str, Any]] = []
    monkeypatch.setitem(sys.modules, "open_clip", _stub_open_clip(tiny_clip_dir, calls))
    weights = tmp_path / "open_clip_pytorch_model.bin"
    weights.write_bytes(b"stub")
    cfg = {"name": "clip", "backend": "open_clip", "model_name": "Tiny-ViT",
           "checkpoint_path": str(weights)}
    oc = create(cfg)
    assert calls == [("create", ("Tiny-ViT", str(weights)))]
    hf = create(clip_cfg(tiny_clip_dir))
    frame, dets = two_colours()
    assert oc.dim == hf.dim
    assert np.allclose(oc.embed(frame, dets), hf.embed(frame, dets), atol=1e-5)
    assert_unit_rows(oc.encode_text(["drawer"]), 1, oc.dim)
    with pytest.raises(ConfigError, match=r"embedder.checkpoint_path: weights file .*missing"):
        create({**cfg, "checkpoint_path": str(tmp_path / "missing.bin")})
    with pytest.raises(ConfigError, match="embedder.checkpoint_path is not set"):
        create({**cfg, "checkpoint_path": ""})
    with pytest.raises(ConfigError, match="embedder.model_name 'ViT-X' is not an open_clip"):
        create({**cfg, "model_name": "ViT-X"})


def test_open_clip_backend_without_open_clip(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "open_clip", None)  # import open_clip -> ImportError
    with pytest.raises(ConfigError, match=r"needs open_clip_torch, which is not installed: pip install .physgraph\[clip\]."):
        create({"name": "clip", "backend": "open_clip", "checkpoint_path": "x.bin"})


def test_open_clip_backend_real(tmp_path: Path) -> None:
    open_clip = pytest.importorskip(
        "open_clip", reason="open_clip_torch needs torchvision, which cannot be installed "
                            "beside this torch; the stub test above covers the plumbing")
    import json

    import torch

    cfg_dir = tmp_path / "configs"
    cfg_dir.mkdir()
    (cfg_dir / "PhysGraph-Tiny-ViT.json").write_text(json.dumps({
        "embed_dim": 16,
        "vision_cfg": {"image_size": 32, "layers": 2, "width": 32, "patch_size": 8,
                       "head_width": 16},
        "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 32, "heads": 2,
                     "layers": 2},
    }))
    open_clip.add_model_config(cfg_dir)
    model = open_clip.create_model("PhysGraph-Tiny-ViT")
    weights = tmp_path / "tiny.pt"
    torch.save(model.state_dict(), weights)
    emb = create({"name": "clip", "backend": "open_clip", "model_name": "PhysGraph-Tiny-ViT",
                  "checkpoint_path": str(weights)})
    assert emb.dim == 16
    check_embedder(emb)
    assert_unit_rows(emb.encode_text(["a drawer", "a fridge"]), 2, 16)


# --- visual ---------------------------------------------------------------------------


def test_visual_contract_and_colour() -> None:
    emb = create({"name": "visual"})
    x = common_checks(emb, min_gap=0.3)
    assert x.shape[1] == emb.dim == 40 + 9 * 8 + 2 * 12


def test_visual_size_separates_same_coloured_objects() -> None:
    """A small and a large red box: same colour and shape, different metric size."""
    small, large = (20, 50, 40, 70), (70, 20, 150, 100)
    frame = flat_frame(boxes=((small, RED, 2.0), (large, RED, 2.0)))
    dets = [det(box_mask(frame.depth.shape, *b)) for b in (small, large)]
    full = create({"name": "visual"}).embed(frame, dets)
    colour = create({"name": "visual", "shape_weight": 0.0, "size_weight": 0.0}).embed(frame, dets)
    assert float(colour[0] @ colour[1]) > 0.99
    assert float(full[0] @ full[1]) < 0.8


def test_visual_size_is_metric_not_pixels() -> None:
    """The same 0.53 m red square at 2 m and at 4 m (half the pixels) keeps its feature."""
    near, far = (50, 30, 90, 70), (60, 40, 80, 60)
    a = flat_frame(depth=6.0, boxes=((near, RED, 2.0),))
    b = flat_frame(depth=6.0, boxes=((far, RED, 4.0),))
    size = create({"name": "visual", "color_weight": 0.0, "shape_weight": 0.0})
    fa = size.embed(a, [det(box_mask(a.depth.shape, *near))])[0]
    fb = size.embed(b, [det(box_mask(b.depth.shape, *far))])[0]
    assert float(fa @ fb) > 0.97
    nearer = flat_frame(depth=6.0, boxes=((far, RED, 2.0),))  # same pixels, half the size
    fc = size.embed(nearer, [det(box_mask(b.depth.shape, *far))])[0]
    assert float(fb @ fc) < 0.75, "the same pixel size at half the depth is half the size"


def test_visual_without_depth_and_bad_weights() -> None:
    frame, dets = two_colours()
    frame.depth[:] = 0.0
    x = create({"name": "visual"}).embed(frame, dets)
    assert_unit_rows(x, 3, x.shape[1])
    with pytest.raises(ConfigError, match="color_weight, shape_weight and size_weight"):
        create({"name": "visual", "color_weight": -1.0})


# --- combined -------------------------------------------------------------------------


def test_combined_cosine_is_the_weighted_mean_of_member_cosines(tiny_dino_dir: Path) -> None:
    members = [{"name": "color_hist"}, {"name": "visual"},
               {"name": "dino", "model_path": str(tiny_dino_dir), "input_size": 64}]
    weights = [0.2, 0.5, 1.3]
    emb = create({"name": "combined", "members": members, "weights": weights})
    frame, dets = two_colours()
    x = emb.embed(frame, dets)
    assert_unit_rows(x, 3, emb.dim)
    assert emb.dim == sum(m.dim for m in emb.members)
    expected = sum(w * (f @ f.T) for w, f in
                   zip(weights, (m.embed(frame, dets) for m in emb.members))) / sum(weights)
    assert np.allclose(x @ x.T, expected, atol=1e-5)


def test_combined_config_errors() -> None:
    with pytest.raises(ConfigError, match="embedder.members is empty"):
        create({"name": "combined"})
    with pytest.raises(ConfigError, match="embedder.weights has 1 values for 2 members"):
        create({"name": "combined", "members": [{"name": "color_hist"}, {"name": "visual"}],
                "weights": [1.0]})
    with pytest.raises(ConfigError, match=r"embedder.members\[0\]"):
        create({"name": "combined", "members": [{"name": "color_hist", "hue_bins": "many"}]})
    with pytest.raises(ConfigError,
                       match=r"embedder.members\[0\] \(dino\): embedder.model_path is not set"):
        create({"name": "combined", "members": [{"name": "dino"}]})


# --- text -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def minilm() -> Any:
    from physgraph_plugins.embedders.text import default_text_embedder

    return default_text_embedder()


def test_text_embedder_packaged_minilm(minilm: Any) -> None:
    assert minilm.dim == 384
    x = minilm.embed_texts(["drawer", "a drawer", "refrigerator", "drawer"])
    assert_unit_rows(x, 4, 384)
    assert np.array_equal(x[0], x[3])
    assert minilm.similarity("drawer", "a drawer") > minilm.similarity("drawer", "refrigerator")
    assert minilm.similarity("lamp", "lamp") == 1.0
    assert minilm.similarities(["fridge"], ["refrigerator", "lamp"]).shape == (1, 2)


def test_text_similarity_as_a_metrics_label_similarity(minilm: Any) -> None:
    from physgraph_plugins.embedders.text import minilm_label_similarity

    vocab = ["refrigerator", "drawer", "lamp", "sofa"]
    assert not in_top_k("fridge", "refrigerator", vocab, 1, lexical_similarity)
    assert in_top_k("fridge", "refrigerator", vocab, 1, minilm.label_similarity())
    assert in_top_k("couch", "sofa", vocab, 1, minilm_label_similarity)


def test_text_cache_is_lru(minilm: Any) -> None:
    from physgraph_plugins.embedders.text import TextEmbedder

    small = TextEmbedder.__new__(TextEmbedder)  # share the loaded model, fresh cache
    small.__dict__.update(minilm.__dict__, cache_size=2, _cache=type(minilm._cache)())
    encoded: list[str] = []
    real = minilm.model.encode

    class Counting:
        def encode(self, texts: list[str], **kw: Any) -> Any:
            encoded.extend(texts)
            return real(texts, **kw)

    small.model = Counting()
    small.embed_texts(["a", "b", "a"])
    small.embed_texts(["a", "c"])  # "a" cached; "c" evicts "b" (least recently used)
    small.embed_texts(["b"])
    assert encoded == ["a", "b", "c", "b"]


def test_text_missing_model_folder(tmp_path: Path) -> None:
    from physgraph_plugins.embedders.text import TextEmbedder

    with pytest.raises(ConfigError, match="does not exist"):
        TextEmbedder(str(tmp_path / "nope"))
    with pytest.raises(ConfigError, match="config.json not found"):
        TextEmbedder(str(tmp_path))
