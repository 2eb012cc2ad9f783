"""The shipped PerceptionNet (``plugins/learned/models``): its card, and what it sees.

A fresh clone must run the learned backends with no training, so the weights are
committed with their card. These tests read the committed files: the card's sha256,
classes and input size must match the ONNX file and this version's class tables, and on
frames of a ``dev`` scene it never trained on (MuJoCo, randomised textures and lights)
the learned detector must find the objects with a per-frame instance IoU that the
geometric detector does not reach. The floors were set from this ``dev`` scene, never
from ``heldout``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.registry import load_registry

ort = pytest.importorskip("onnxruntime")

SCENE = "dev_mj_001"  # a dev scene: train assets and textures, seeds no train scene has
FRAMES = 4
# Measured on these 4 frames with the shipped model: learned 0.484, geometric 0.342.
LEARNED_FLOOR = 0.42  # mean per-frame instance IoU the shipped model must reach there
MARGIN = 0.08  # ... and by how much it must beat the geometric detector


def _paths() -> tuple[Path, Path]:
    from physgraph_plugins.learned.runtime import default_model_path

    onnx = default_model_path()
    return onnx, onnx.with_name("model.json")


def test_the_shipped_model_and_its_card_agree() -> None:
    from physgraph_plugins.learned.labels import CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES

    onnx, card_path = _paths()
    assert onnx.is_file(), f"{onnx} is not shipped (physgraph train, then copy it there)"
    card = json.loads(card_path.read_text())
    assert card["file"] == onnx.name
    assert card["sha256"] == hashlib.sha256(onnx.read_bytes()).hexdigest()
    assert card["classes"] == {"part": list(PART_CLASSES), "motion": list(MOTION_CLASSES),
                               "category": list(CATEGORY_CLASSES)}
    assert card["data"]["suite"] == "train" and card["complete"] is True
    assert "heldout" not in json.dumps(card["data"])  # trained on train only
    sess = ort.InferenceSession(str(onnx), providers=["CPUExecutionProvider"])
    shapes = {i.name: i.shape for i in sess.get_inputs()}
    w, h = card["model"]["input_size"]
    assert shapes["rgb"][2:] == [h, w] and shapes["depth"][2:] == [h, w]
    assert onnx.stat().st_size < 25e6


@pytest.fixture(scope="module")
def dev_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A few frames of the dev scene ``SCENE`` (its own recipe, fewer frames)."""
    from physgraph_bench.synth.suites import recipe_entries, resolve_asset, suite_recipes, \
        write_recipe

    recipe = next(r for r in suite_recipes("dev") if r.name == SCENE)
    if not all(resolve_asset(a).is_file() for a in recipe.assets):
        pytest.skip("the dev scene's assets need PHYSGRAPH_DATA (the shared data folder)")
    entries, full = recipe_entries(replace(recipe, frames=FRAMES))
    out = tmp_path_factory.mktemp("shipped") / SCENE
    write_recipe(full, entries, out, progress=False)
    return out


def _frame_ious(scene: Path, detector: str) -> list[float]:
    from physgraph_plugins.learned.evaluate import instance_iou_2d

    reg = load_registry()
    src = reg.create("dataset", {"name": "scene", "path": str(scene)})
    src.load_gt_ids = True
    det = reg.create("detector", {"name": detector}, "detector")
    out = []
    for i in range(len(src)):
        frame = src.frame(i)
        assert frame.gt_instances is not None
        iou = instance_iou_2d([d.mask for d in det.detect(frame)], frame.gt_instances,
                              min_pixels=200)
        if iou is not None:
            out.append(iou)
    return out


def test_the_shipped_detector_finds_unseen_objects_the_geometric_one_misses(
        dev_scene: Path) -> None:
    learned = _frame_ious(dev_scene, "learned")
    geometric = _frame_ious(dev_scene, "geometric")
    assert len(learned) == len(geometric) >= FRAMES - 1
    assert np.mean(learned) >= LEARNED_FLOOR, (learned, geometric)
    assert np.mean(learned) >= np.mean(geometric) + MARGIN, (learned, geometric)
