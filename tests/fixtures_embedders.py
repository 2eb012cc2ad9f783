"""Shared test fixtures (embedders backends): tiny self-built models and the
conformance overrides (``conformance_<kind>_<name>``) that point at them.

The models have random weights and the real architectures (DINOv2, DINOv3 ViT, CLIP),
saved with ``save_pretrained`` exactly as a downloaded checkpoint folder is laid out, so
the plugins' loading code is the code under test.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

TINY_VIT = dict(hidden_size=32, num_hidden_layers=2, num_attention_heads=2,
                intermediate_size=64, patch_size=8, image_size=64)


def _save_model(model: Any, folder: Path) -> Path:
    model.save_pretrained(folder)
    return folder


@pytest.fixture(scope="session")
def tiny_dino_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random DINOv2 ViT (hidden 32, patch 8) as a Hugging Face checkpoint folder."""
    import torch
    from transformers import Dinov2Config, Dinov2Model

    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("dinov2") / "tiny-dinov2"
    return _save_model(Dinov2Model(Dinov2Config(**TINY_VIT)), folder)


@pytest.fixture(scope="session")
def tiny_dinov3_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random DINOv3 ViT with 2 register tokens (RoPE positions)."""
    import torch
    from transformers import DINOv3ViTConfig, DINOv3ViTModel

    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("dinov3") / "tiny-dinov3"
    return _save_model(DINOv3ViTModel(DINOv3ViTConfig(**TINY_VIT, num_register_tokens=2)),
                       folder)


def _tiny_clip_tokenizer(folder: Path) -> Any:
    """A CLIP BPE tokenizer over single letters (no merges): enough to encode labels."""
    from transformers import CLIPTokenizer

    letters = [chr(c) for c in range(ord("a"), ord("z") + 1)]
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for tok in letters + [c + "</w>" for c in letters]:
        vocab[tok] = len(vocab)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "vocab.json").write_text(json.dumps(vocab))
    (folder / "merges.txt").write_text("#version: 0.2\n")
    return CLIPTokenizer(str(folder / "vocab.json"), str(folder / "merges.txt"))


@pytest.fixture(scope="session")
def tiny_clip_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A random CLIP (ViT 32 px / patch 8, projection 16) with its tokenizer."""
    import torch
    from transformers import CLIPConfig, CLIPModel

    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("clip")
    tok = _tiny_clip_tokenizer(root / "vocab")
    cfg = CLIPConfig(
        text_config=dict(vocab_size=len(tok), hidden_size=32, intermediate_size=64,
                         num_hidden_layers=2, num_attention_heads=2,
                         max_position_embeddings=32, bos_token_id=0, eos_token_id=1,
                         pad_token_id=1),
        vision_config=dict(hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                           num_attention_heads=2, image_size=32, patch_size=8),
        projection_dim=16,
    )
    folder = _save_model(CLIPModel(cfg), root / "tiny-clip")
    tok.save_pretrained(folder)
    return folder


@pytest.fixture(scope="session")
def conformance_embedder_dino(tiny_dino_dir: Path) -> dict[str, Any]:
    return {"model_path": str(tiny_dino_dir), "input_size": 64}


@pytest.fixture(scope="session")
def conformance_embedder_clip(tiny_clip_dir: Path) -> dict[str, Any]:
    return {"backend": "transformers", "model_path": str(tiny_clip_dir)}


@pytest.fixture(scope="session")
def conformance_embedder_combined(tiny_dino_dir: Path) -> dict[str, Any]:
    return {"members": [{"name": "dino", "model_path": str(tiny_dino_dir), "input_size": 64},
                        {"name": "visual"}],
            "weights": [0.6, 0.4]}
