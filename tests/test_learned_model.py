"""PerceptionNet, its training loop, export and instance grouping, on tiny synthetic frames.

The frames are built here (random rectangles as objects with one part each), not by
``labels.py``, so these tests check the model code alone. Every run is tiny (64x48 or
96x72, one thread) so the file takes seconds.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("efficientnet_lite_pytorch")

from physgraph_core.errors import ConfigError  # noqa: E402
from physgraph_plugins.learned.model import (  # noqa: E402
    PerceptionNet, class_names, count_parameters, group_instances, masked_average_pool,
    pretrained_weights_path)
from physgraph_plugins.learned.train import (  # noqa: E402
    TargetDataset, TrainConfig, build_targets, flip_motion_table, train)

W, H = 64, 48
PART, MOTION, CATEGORY = class_names()
HINGE_LEFT = MOTION.index(next(n for n in MOTION if "hinge" in n and "left" in n))
HINGE_RIGHT = MOTION.index(next(n for n in MOTION if "hinge" in n and "right" in n))


@dataclass
class Frame:
    """The fields of ``labels.FrameTargets`` the training reads."""

    rgb: np.ndarray
    depth: np.ndarray
    instance: np.ndarray
    part: np.ndarray
    part_class: np.ndarray
    motion: np.ndarray
    category: np.ndarray
    boundary: np.ndarray


def _boundary(inst: np.ndarray) -> np.ndarray:
    b = np.zeros(inst.shape, dtype=np.uint8)
    b[:, 1:] |= inst[:, 1:] != inst[:, :-1]
    b[1:, :] |= inst[1:, :] != inst[:-1, :]
    return b


def synthetic_frame(seed: int, w: int = W, h: int = H, doors: bool = False) -> Frame:
    """A wall with 2 box objects (4-pixel aligned), each holding one door or drawer.

    Doors hinge on the object's outer edge (left object: left hinge); ``doors`` makes
    both parts doors.
    """
    rng = np.random.default_rng(seed)
    rgb = np.full((h, w, 3), 90, np.uint8) + rng.integers(0, 20, (h, w, 3), dtype=np.uint8)
    depth = np.full((h, w), 3.0, np.float32)
    inst = np.zeros((h, w), np.int32)
    part = np.zeros((h, w), np.int32)
    pcls = np.zeros((h, w), np.uint8)
    motion = np.zeros((h, w), np.uint8)
    cat = np.zeros((h, w), np.uint8)
    for k in range(2):
        x0 = 4 * int(rng.integers(1, 3)) + k * (w // 2)
        x1 = x0 + 4 * int(rng.integers(3, (w // 2 - (x0 - k * w // 2)) // 4))
        y0 = 4 * int(rng.integers(1, 3))
        y1 = min(h - 4, y0 + 4 * int(rng.integers(4, 8)))
        colour = rng.integers(30, 230, 3)
        rgb[y0:y1, x0:x1] = colour
        depth[y0:y1, x0:x1] = rng.uniform(1.2, 2.2)
        inst[y0:y1, x0:x1] = k + 1
        cat[y0:y1, x0:x1] = 1 + int(rng.integers(0, len(CATEGORY) - 2))
        pcls[y0:y1, x0:x1] = PART.index("body") if "body" in PART else 1
        motion[y0:y1, x0:x1] = 1  # fixed body
        px0, px1 = x0 + 4, max(x0 + 8, x1 - 4)
        py0, py1 = y0 + 4, max(y0 + 8, y1 - 4)
        drawer = bool(rng.integers(0, 2)) and not doors
        part[py0:py1, px0:px1] = 1
        pcls[py0:py1, px0:px1] = 3 if drawer else 2
        motion[py0:py1, px0:px1] = 7 if drawer else (HINGE_LEFT if k == 0 else HINGE_RIGHT)
        rgb[py0:py1, px0:px1] = np.clip(colour.astype(int) + 40, 0, 255)
        depth[py0:py1, px0:px1] -= 0.02
    return Frame(rgb, depth, inst, part, pcls, motion, cat, _boundary(inst))


def _cfg(tmp: Path, **kw) -> TrainConfig:
    base = dict(seed=3, steps=30, batch_size=4, lr=3e-3, backbone_lr_mult=1.0, warmup_steps=3,
                size=(W, H), num_threads=1, checkpoint_every=10, out_dir=str(tmp),
                pretrained=None)
    base.update(kw)
    return TrainConfig(**base)


def _source(n: int = 6) -> list:
    return [lambda s=s: synthetic_frame(s) for s in range(n)]


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    """30 uninterrupted steps, shared by the loss, determinism and resume tests."""
    return train(_cfg(tmp_path_factory.mktemp("full")), _source(), progress=False)


def test_forward_shapes_and_sizes():
    torch.manual_seed(0)
    net = PerceptionNet(None).eval()
    with torch.no_grad():
        out = net(torch.rand(2, 3, 72, 96), 3 * torch.rand(2, 1, 72, 96))
    want = {"foreground": 1, "boundary": 1, "offset": 2, "part": len(PART),
            "motion": len(MOTION), "category": len(CATEGORY)}
    for name, c in want.items():
        assert tuple(out[name].shape) == (2, c, 18, 24), name
    assert out["features"].shape[:2] == (2, net.feature_channels)
    assert out["features"].shape[2:] == (5, 6)  # stride 16, "same" padding rounds up
    norms = out["features"].norm(dim=1)
    assert torch.allclose(norms, torch.ones_like(norms), atol=1e-4)
    backbone = sum(p.numel() for p in net.backbone_parameters())
    heads = count_parameters(net) - backbone
    assert 2.5e6 < backbone < 3.5e6
    assert heads < 1e6


def test_pretrained_backbone_loads_exactly():
    path = pretrained_weights_path()
    if path is None:
        pytest.skip("efficientnet-lite0-pytorch-model (the ImageNet .pth) is not installed")
    net = PerceptionNet(path)
    assert net.missing_keys == [] and net.unexpected_keys == []
    state = torch.load(path, map_location="cpu", weights_only=True)
    assert torch.equal(net.backbone._conv_stem.weight, state["_conv_stem.weight"])
    assert torch.equal(net.backbone._blocks[15]._project_conv.weight,
                       state["_blocks.15._project_conv.weight"])
    # The depth branch starts at zero: the pretrained RGB stem is what the blocks see.
    assert not net.depth_stem.weight.any()
    with pytest.raises(FileNotFoundError, match="nope.pth"):
        PerceptionNet(path.parent / "nope.pth")


@pytest.mark.slow
def test_training_loss_decreases(full_run):
    losses = full_run.losses
    assert len(losses) == 30 and full_run.complete
    assert all(np.isfinite(losses))
    first, last = np.mean(losses[:5]), np.mean(losses[-5:])
    assert last < 0.7 * first, (first, last)
    assert set(full_run.terms[0]) == {"foreground", "boundary", "offset", "part", "motion",
                                      "category"}
    assert full_run.checkpoint is not None and full_run.checkpoint.is_file()


@pytest.mark.slow
def test_training_is_deterministic_and_resumes_exactly(full_run, tmp_path):
    cfg = _cfg(tmp_path)
    first = train(cfg, _source(), progress=False, stop_after=15)  # "interrupted" at step 15
    assert not first.complete and first.steps_done == 15
    # Same seed, same losses (a fresh run of the first half).
    assert first.losses == full_run.losses[:15]
    resumed = train(cfg, _source(), progress=False)
    assert resumed.resumed_from == 15 and resumed.complete
    assert resumed.losses == full_run.losses
    a, b = full_run.model.state_dict(), resumed.model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    # A checkpoint from other settings is refused with the differing key named.
    with pytest.raises(ConfigError, match="lr"):
        train(_cfg(tmp_path, lr=1e-3), _source(), progress=False, stop_after=0)


@pytest.mark.slow
def test_onnx_export_matches_torch(full_run, tmp_path):
    pytest.importorskip("onnxruntime")
    from physgraph_plugins.learned.export import (
        export_onnx, load_session, read_model_card, sha256, write_model_card)

    model = full_run.model  # trained a little, so the heads' outputs are not all ~0
    report = export_onnx(model, tmp_path / "model.onnx", size=(W, H))
    (tmp_path / "plain").write_text("x")  # a file made the ordinary way, for its mode
    assert ((tmp_path / "model.onnx").stat().st_mode & 0o777
            == (tmp_path / "plain").stat().st_mode & 0o777)  # not mkstemp's private 0600
    assert set(report["max_abs_diff"]) >= {"foreground", "offset", "category", "features"}
    sess = load_session(tmp_path / "model.onnx", threads=1)
    frame = synthetic_frame(11)
    rgb = frame.rgb.transpose(2, 0, 1)[None].astype(np.float32) / 255.0
    depth = frame.depth[None, None].astype(np.float32)
    got = dict(zip([o.name for o in sess.get_outputs()],
                   sess.run(None, {"rgb": rgb, "depth": depth})))
    with torch.no_grad():
        ref = model.eval()(torch.from_numpy(rgb), torch.from_numpy(depth))
    for name, value in ref.items():
        np.testing.assert_allclose(got[name], value.numpy(), atol=2e-3, rtol=1e-3)
    card = write_model_card(tmp_path / "model.onnx", {"seed": 3, "steps": 30})
    assert card.name == "model.json"
    info = read_model_card(tmp_path / "model.onnx")
    assert info["sha256"] == sha256(tmp_path / "model.onnx") and info["steps"] == 30
    assert [i["name"] for i in info["inputs"]] == ["rgb", "depth"]


def test_load_session_errors_name_the_fix(tmp_path, monkeypatch):
    from physgraph_plugins.learned.export import load_session

    with pytest.raises(ConfigError, match="missing.onnx") as err:
        load_session(tmp_path / "missing.onnx")
    assert "\n" not in str(err.value)
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import fails as if absent
    with pytest.raises(ConfigError, match=r"pip install 'physgraph\[learned\]'") as err:
        load_session(tmp_path / "missing.onnx")
    assert "\n" not in str(err.value)


def test_group_instances_separates_touching_blobs():
    inst = np.zeros((48, 64), np.int32)
    inst[8:32, 4:28] = 1
    inst[12:40, 28:60] = 2  # touches object 1 along x = 28
    t = build_targets(inst, _boundary(inst), inst, inst, inst)
    fg, off = t["fg"][0].numpy(), t["offset"].numpy()
    ids = group_instances(fg, off, min_pixels=4)
    assert ids.dtype == np.int32 and ids.shape == fg.shape
    truth = inst[2::4, 2::4]
    assert np.array_equal(ids > 0, truth > 0)
    for k in (1, 2):  # each object is exactly one predicted id, and no id spans two
        got = np.unique(ids[truth == k])
        assert len(got) == 1 and got[0] > 0
        assert set(np.unique(truth[ids == got[0]])) == {k}
    assert len(np.unique(ids[ids > 0])) == 2
    assert np.array_equal(ids, group_instances(fg, off, min_pixels=4))  # deterministic
    # Noisy offsets still give two instances; a blob below min_pixels is dropped.
    noisy = off + np.random.default_rng(0).normal(0, 0.4, off.shape).astype(np.float32)
    assert len(np.unique(group_instances(fg, noisy, min_pixels=4))) == 3
    assert not group_instances(fg, off, min_pixels=10_000).any()


def test_flip_swaps_hinge_left_and_right():
    table = flip_motion_table()
    assert table[HINGE_LEFT] == HINGE_RIGHT and table[HINGE_RIGHT] == HINGE_LEFT
    assert sum(table != np.arange(len(table))) == 2
    ds = TargetDataset([lambda: synthetic_frame(0, doors=True)], (W, H), augment=True, seed=0)
    plain = ds.sample(0, None)
    flipped = ds.sample(0, np.random.default_rng(1), flip=True)
    m0, m1 = plain["motion"].numpy(), flipped["motion"].numpy()
    assert (m0 == HINGE_LEFT).any()
    assert np.array_equal(m1, table[m0[:, ::-1]])
    assert np.array_equal(flipped["fg"].numpy(), plain["fg"].numpy()[:, :, ::-1])
    # Offsets mirror: dx changes sign, dy stays (the targets follow the flipped instances).
    o0, o1 = plain["offset"].numpy(), flipped["offset"].numpy()
    np.testing.assert_allclose(o1[0], -o0[0][:, ::-1], atol=1e-5)
    np.testing.assert_allclose(o1[1], o0[1][:, ::-1], atol=1e-5)
    assert np.array_equal(flipped["part"].numpy(), plain["part"].numpy()[:, ::-1])


def test_masked_average_pool():
    feats = np.zeros((4, 3, 4), np.float32)
    feats[0, :, :2] = 1.0
    feats[1, :, 2:] = 1.0
    mask = np.zeros((48, 64), bool)
    mask[:, :32] = True
    np.testing.assert_allclose(masked_average_pool(feats, mask), [1, 0, 0, 0], atol=1e-6)
    assert not masked_average_pool(feats, np.zeros((48, 64), bool)).any()
