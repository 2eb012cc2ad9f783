"""The learned backends (detector, part segmenter, embedder, reasoner) on the tiny export.

The tiny model (``fixtures_learned.py``) is random-init, so these tests check the
plumbing on a rendered demo frame: types, shapes, one forward pass shared by the stages,
labels from the knowledge base, unit embeddings, and the one-line errors. What the
backends do with a confident model is tested by replacing the runtime's outputs with
hand-made probabilities (``crafted``): the reasoner must follow a confident motion class
through the rules' geometry, and fall back to the rules' own answer when unsure.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from fixtures_learned import learned_overrides
from physgraph_core.errors import ConfigError
from physgraph_core.pipeline.articulation import lift_joint
from physgraph_core.registry import load_registry
from physgraph_core.testing import check_detector, check_embedder, check_part_segmenter
from physgraph_core.testing.synthetic import PART_IDS, synthetic_view
from physgraph_core.types import Frame

pytest.importorskip("onnxruntime")

KEYS = {"detector": "learned", "embedder": "learned", "part_segmenter": "learned",
        "reasoner": "learned_rules"}


@pytest.fixture(scope="module")
def demo_frame(small_scene: Path) -> Frame:
    """Frame 0 of the rendered demo scene (320x240, cabinet, table, mug, box)."""
    return load_registry().create("dataset", {"name": "scene", "path": str(small_scene)}).frame(0)


def build(kind: str, model: Path, **extra: object):  # type: ignore[no-untyped-def]
    return load_registry().create(kind, {"name": KEYS[kind], **learned_overrides(model),
                                         **extra}, kind)


def crafted(frame: Frame, **onehot: list[tuple[np.ndarray, str]]):  # type: ignore[no-untyped-def]
    """Outputs at frame resolution: uniform classes, foreground 0.9, except where
    ``onehot[head]`` lists (mask, class name) pairs set that class to probability 1."""
    from physgraph_plugins.learned.labels import CATEGORY_CLASSES, MOTION_CLASSES, PART_CLASSES
    from physgraph_plugins.learned.runtime import FrameOutputs

    H, W = frame.depth.shape
    names = {"part": PART_CLASSES, "motion": MOTION_CLASSES, "category": CATEGORY_CLASSES}
    heads = {}
    for head, classes in names.items():
        probs = np.full((len(classes), H, W), 1.0 / len(classes), np.float32)
        for mask, cls in onehot.get(head, []):
            probs[:, mask] = 0.0
            probs[classes.index(cls), mask] = 1.0
        heads[head] = probs
    feats = np.ones((8, 4, 4), np.float32) / np.sqrt(8.0)
    return FrameOutputs((W, H), np.full((H, W), 0.9, np.float32), np.zeros((H, W), np.float32),
                        np.zeros((2, H, W), np.float32), heads["part"], heads["motion"],
                        heads["category"], feats)


# --- each backend on a rendered frame ------------------------------------------------------


def test_detector_on_a_demo_frame(tiny_learned_model, demo_frame):
    from physgraph_plugins.learned.labels import CATEGORY_CLASSES

    det = build("detector", tiny_learned_model)
    dets = check_detector(det, demo_frame, min_detections=1)
    kb = set(CATEGORY_CLASSES) - {"background", "other"}
    assert all(d.label in kb | {"object"} for d in dets)
    assert all(d.mask.shape == demo_frame.depth.shape for d in dets)
    assert all(not (d.mask & (demo_frame.depth <= 0)).any() for d in dets)  # liftable only
    # the random heads are unsure of every category: "object", scored low
    assert {d.label for d in dets} == {"object"} and max(d.score for d in dets) < 0.2


def test_detector_labels_a_confident_category_from_the_knowledge_base(
        tiny_learned_model, demo_frame, monkeypatch):
    det = build("detector", tiny_learned_model)
    real = det.runtime.outputs(demo_frame)
    everywhere = np.ones(demo_frame.depth.shape, bool)
    fake = crafted(demo_frame, category=[(everywhere, "refrigerator")])
    fake.foreground, fake.offset = real.foreground, real.offset  # the model's instances
    monkeypatch.setattr(det.runtime, "outputs", lambda frame: fake)
    dets = det.detect(demo_frame)
    assert dets and {d.label for d in dets} == {"refrigerator"}
    assert all(0.9 < d.score <= 1.0 for d in dets)  # foreground ~0.95 x category 1.0


def test_embedder_rows_are_unit_and_share_the_detectors_pass(tiny_learned_model, demo_frame):
    det, emb = build("detector", tiny_learned_model), build("embedder", tiny_learned_model)
    assert emb.runtime is det.runtime  # one session per model file
    frame = dataclasses.replace(demo_frame, index=demo_frame.index + 1000)  # a fresh key
    before = det.runtime.forward_passes
    dets = det.detect(frame)
    feats = check_embedder(emb, frame, dets)
    assert det.runtime.forward_passes == before + 1  # detect + all the embeds: one pass
    assert feats.shape == (len(dets), emb.dim) and emb.dim == 112
    np.testing.assert_allclose(np.linalg.norm(feats, axis=1), 1.0, atol=1e-5)
    from physgraph_plugins.learned.model import masked_average_pool  # the paper's MAP

    out = det.runtime.outputs(frame)
    for d, row in zip(dets, feats):
        np.testing.assert_allclose(row, masked_average_pool(out.features, d.mask), atol=1e-5)
    # the same index with other pixels (frame 0 of the next scene) is not a cache hit
    other = dataclasses.replace(frame, rgb=np.ascontiguousarray(frame.rgb[:, ::-1]))
    det.detect(other)
    assert det.runtime.forward_passes == before + 2


def test_part_segmenter_tiles_the_object_with_classed_parts(tiny_learned_model, demo_frame):
    from physgraph_plugins.learned.labels import MOTION_CLASSES, PART_CLASSES

    seg = build("part_segmenter", tiny_learned_model)
    cabinet = demo_frame.gt_instances == 1
    masks = check_part_segmenter(seg, demo_frame, cabinet, min_parts=1)
    assert np.array_equal(np.logical_or.reduce(masks), cabinet)  # every pixel in one part
    parts = seg.parts(demo_frame, cabinet)
    assert [p.mask.sum() for p in parts] == [m.sum() for m in masks]
    for p in parts:
        assert p.part_class in PART_CLASSES[1:] and p.motion_class in MOTION_CLASSES[1:]
        assert 0.0 <= p.part_probability <= 1.0 and p.part_probs.shape == (len(PART_CLASSES),)


def test_part_segmenter_splits_at_class_and_motion(tiny_learned_model, demo_frame, monkeypatch):
    seg = build("part_segmenter", tiny_learned_model, split_geometry=False)
    cabinet = demo_frame.gt_instances == 1
    ys, xs = np.nonzero(cabinet)
    left = cabinet & (np.arange(cabinet.shape[1])[None, :] < np.median(xs))
    top = np.arange(cabinet.shape[0])[:, None] < np.median(ys)
    fake = crafted(demo_frame, part=[(cabinet, "door")],
                   motion=[(left, "hinge_left"), (cabinet & ~left, "hinge_right")])
    monkeypatch.setattr(seg.runtime, "outputs", lambda frame: fake)
    parts = seg.parts(demo_frame, cabinet)  # two doors, hinged on their outer edges
    assert sorted(p.motion_class for p in parts) == ["hinge_left", "hinge_right"]
    assert all(p.part_class == "door" and p.part_probability == pytest.approx(1.0)
               for p in parts)
    assert any(np.array_equal(p.mask, left) for p in parts)
    fake = crafted(demo_frame, part=[(cabinet & top, "drawer"), (cabinet & ~top, "door")])
    monkeypatch.setattr(seg.runtime, "outputs", lambda frame: fake)
    seg.cfg.split_motion = False
    assert sorted(p.part_class for p in seg.parts(demo_frame, cabinet)) == ["door", "drawer"]


# --- the reasoner: the model where confident, the rules elsewhere ------------------------


def _rules_answer(view):  # type: ignore[no-untyped-def]
    return load_registry().create("reasoner", {"name": "rules"}).reason(view)


def _summary(answer):  # type: ignore[no-untyped-def]
    return [(a.part_index, a.label, a.motion, a.hinge, a.slide_edge, a.spin_axis, a.limits,
             [(m.name, round(p, 6)) for m, p in a.materials]) for a in answer.parts]


def test_reasoner_falls_back_to_the_rules_when_the_model_is_unsure(tiny_learned_model,
                                                                   monkeypatch):
    reasoner = build("reasoner", tiny_learned_model)
    for label in ("cabinet", "object"):  # a known detector label; none (size and shape)
        view = synthetic_view(label=label)
        rules = _rules_answer(view)
        real = reasoner.reason(view)  # the random heads: unsure everywhere
        assert (real.object_label, _summary(real)) == (rules.object_label, _summary(rules))
        monkeypatch.setattr(reasoner.runtime, "outputs", lambda frame: crafted(frame))
        uniform = reasoner.reason(view)
        monkeypatch.undo()
        assert (uniform.object_label, _summary(uniform)) == (rules.object_label, _summary(rules))
        assert uniform.provenance["reasoner"] == "learned_rules"
        assert uniform.provenance["parts_by_model_motion"] == 0


def test_reasoner_follows_a_confident_motion_class(tiny_learned_model, monkeypatch):
    reasoner = build("reasoner", tiny_learned_model)
    view = synthetic_view()
    gt = view.frame.gt_parts
    door = next(p for p in view.parts if (gt[p.mask] == PART_IDS["door"]).all())
    everywhere = np.ones(gt.shape, bool)
    fake = crafted(view.frame, motion=[(everywhere, "fixed"), (door.mask, "slide_normal")])
    monkeypatch.setattr(reasoner.runtime, "outputs", lambda frame: fake)
    answer = reasoner.reason(view)
    by_index = {a.part_index: a for a in answer.parts}
    a = by_index[door.index]
    assert (a.label, a.motion, a.slide_edge) == ("drawer", "prismatic", None)
    joint = lift_joint(door, a, view.object_aabb, view.up)
    assert joint is not None and joint.type == "prismatic"
    assert abs(float(joint.axis @ door.normal)) > 0.95  # out along the part's normal
    assert all(b.motion == "fixed" for i, b in by_index.items() if i != door.index)
    assert a.materials and answer.provenance["parts_by_model_motion"] == len(view.parts)
    # a hinge class: the rules' hinge search on that side of the part's image region
    for side, sign in (("hinge_left", -1.0), ("hinge_right", 1.0)):
        fake = crafted(view.frame, motion=[(everywhere, "fixed"), (door.mask, side)])
        monkeypatch.setattr(reasoner.runtime, "outputs", lambda frame, f=fake: f)
        a = {x.part_index: x for x in reasoner.reason(view).parts}[door.index]
        assert a.motion == "revolute" and a.hinge is not None and a.label == "door"
        hinge_x = door.vertices_2d[list(a.hinge), 0].mean()
        assert sign * (hinge_x - np.nonzero(door.mask)[1].mean()) > 0
        assert a.limits == (0.0, pytest.approx(1.5708))  # the cabinet's door limits (KB)


def test_reasoner_takes_a_confident_category_unless_the_detector_named_one(
        tiny_learned_model, monkeypatch):
    reasoner = build("reasoner", tiny_learned_model)
    view = synthetic_view(label="object")
    fake = crafted(view.frame, category=[(view.object_mask, "wardrobe")])
    monkeypatch.setattr(reasoner.runtime, "outputs", lambda frame: fake)
    answer = reasoner.reason(view)
    assert answer.object_label == "wardrobe" and answer.provenance["category_from"] == "model"
    kept = reasoner.reason(synthetic_view(label="cabinet"))
    assert kept.object_label == "cabinet" and kept.provenance["category_from"] == "detector"
    reasoner.cfg.override_detector_label = True
    assert reasoner.reason(synthetic_view(label="cabinet")).object_label == "wardrobe"


# --- errors -------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(KEYS))
def test_a_missing_model_file_names_the_file_and_the_fix(kind, tmp_path):
    missing = tmp_path / "nope.onnx"
    with pytest.raises(ConfigError) as err:
        load_registry().create(kind, {"name": KEYS[kind], "model": str(missing)}, kind)
    msg = str(err.value)
    assert "\n" not in msg and str(missing) in msg
    assert "physgraph train" in msg and f"{kind}.model=PATH" in msg


def test_the_default_model_is_the_shipped_file():
    from physgraph_plugins.learned.runtime import default_model_path

    path = default_model_path()
    assert path.parts[-3:] == ("learned", "models", "perception.onnx")
    det = load_registry().create("detector", {"name": "learned"}, "detector")  # no model key
    assert Path(det.runtime.path).resolve() == path.resolve()


def test_missing_onnxruntime_names_the_install(tiny_learned_model, monkeypatch):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import fails as if absent
    for kind in KEYS:
        with pytest.raises(ConfigError, match=r"pip install 'physgraph\[learned\]'") as err:
            build(kind, tiny_learned_model)
        assert "\n" not in str(err.value)
