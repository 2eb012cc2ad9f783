"""The plugin conformance kit: every first-party plugin passes, broken backends fail.

The first half runs ``check_plugin`` over each first-party plugin of the installed
registry (datasets on tiny folders written here). The second half feeds the kit
deliberately broken backends and requires an ``AssertionError`` that says what broke, so
a green conformance run means something.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from physgraph_core.interfaces import (
    DataSource,
    Detector,
    Embedder,
    Exporter,
    PartSegmenter,
    Reasoner,
)
from physgraph_core.registry import KINDS, load_registry
from physgraph_bench.synth import build_demo_scene, write_scene
from physgraph_core.testing import (
    check_dataset,
    check_detector,
    check_embedder,
    check_exporter,
    check_map_backend,
    check_part_segmenter,
    check_plugin,
    check_reasoner,
    installed_plugins,
    parametrize_plugins,
    synthetic_detections,
    synthetic_frame,
    synthetic_graph,
    synthetic_view,
)
from physgraph_core.testing.synthetic import CABINET_ID, PART_IDS, look_at
from physgraph_core.types import Detection, Frame, Intrinsics, Material, PartAnswer, ViewAnswer

FIRST_PARTY = "physgraph"
REPLICA_SCALE = 6553.5


# --- data for the dataset plugins ---------------------------------------------------------


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory) -> Path:
    """A tiny rendered demo scene in the scene-folder format (docs/scene-format.md)."""
    out = tmp_path_factory.mktemp("scene") / "scene"
    return write_scene(build_demo_scene(seed=0, n_frames=4, width=160, height=120), out,
                       progress=False)


def write_replica(root: Path, n: int = 4) -> Path:
    """A Replica scene in the NICE-SLAM layout: Replica/cam_params.json + room0/..."""
    scene = root / "Replica" / "room0"
    results = scene / "results"
    results.mkdir(parents=True)
    frames = [synthetic_frame(160, 120, angle_deg=a) for a in np.linspace(-20, 20, n)]
    K = frames[0].intrinsics
    cam = {"w": K.width, "h": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy,
           "scale": REPLICA_SCALE}
    (root / "Replica" / "cam_params.json").write_text(json.dumps({"camera": cam}))
    for i, f in enumerate(frames):
        bgr = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR)
        assert cv2.imwrite(str(results / f"frame{i:06d}.jpg"), bgr)
        depth = np.round(f.depth.astype(np.float64) * REPLICA_SCALE).astype(np.uint16)
        assert cv2.imwrite(str(results / f"depth{i:06d}.png"), depth)
    (scene / "traj.txt").write_text("".join(
        " ".join(f"{v:.12g}" for v in f.pose.ravel()) + "\n" for f in frames))
    return scene


@pytest.fixture(scope="module")
def suite_dir(scene_dir: Path) -> Path:
    """A folder of scene folders (here one) for the ``suite`` reader."""
    return scene_dir.parent


@pytest.fixture(scope="module")
def replica_dir(tmp_path_factory) -> Path:
    return write_replica(tmp_path_factory.mktemp("replica"))


@pytest.fixture(scope="module")
def scannet_dir(tmp_path_factory) -> Path:
    from test_datasets_real import make_scannet

    return make_scannet(tmp_path_factory.mktemp("scannet"))


@pytest.fixture(scope="module")
def tum_dir(tmp_path_factory) -> Path:
    from test_datasets_real import make_tum

    return make_tum(tmp_path_factory.mktemp("tum"))[0]


@pytest.fixture(scope="module")
def redwood_dir() -> Path:
    root = Path(os.environ["PHYSGRAPH_DATA"]) / "rgbd_open3d_testdata" / "rgbd"
    if not root.is_dir():
        pytest.skip(f"shared data folder {root} absent")
    return root


# --- every first-party plugin passes ------------------------------------------------------


def test_first_party_plugins_cover_every_kind():
    kinds = {kind for kind, _ in installed_plugins(package=FIRST_PARTY)}
    assert kinds == set(KINDS), f"kinds without a first-party plugin: {set(KINDS) - kinds}"


@parametrize_plugins(package=FIRST_PARTY)
def test_first_party_plugin_conforms(kind, name, tmp_path, request):
    overrides = {}
    if kind == "dataset":
        fixture = {"scene": "scene_dir", "suite": "suite_dir", "replica": "replica_dir", "scannet": "scannet_dir",
                   "tum": "tum_dir", "redwood": "redwood_dir"}.get(name)
        if fixture is None:
            pytest.fail(f"no test data for first-party dataset plugin {name!r}: add a folder")
        overrides["path"] = str(request.getfixturevalue(fixture))
    elif kind in MODEL_KINDS:
        # Model-backed plugins need weights: a fixture ``conformance_<kind>_<name>``
        # (in one of the tests/fixtures_*.py plugins) builds a tiny model and returns
        # the config overrides that point at it; offline plugins have no such fixture.
        fixture = f"conformance_{kind}_{name}"
        if fixture in request.fixturenames or _has_fixture(request, fixture):
            overrides.update(request.getfixturevalue(fixture))
    check_plugin(load_registry(), kind, name, overrides, tmp_dir=tmp_path)


MODEL_KINDS = ("detector", "embedder", "map", "part_segmenter", "reasoner", "query_reasoner")


def _has_fixture(request, name: str) -> bool:
    return bool(request._fixturemanager.getfixturedefs(name, request.node))


def test_replica_reads_back_the_synthetic_depth(replica_dir):
    """The Replica folder above holds what the kit rendered (so its check is meaningful)."""
    source = load_registry().create("dataset", {"name": "replica", "path": str(replica_dir)})
    frames = check_dataset(source)
    ref = synthetic_frame(160, 120, angle_deg=-20.0)
    assert np.abs(frames[0].depth - ref.depth).max() < 1e-3
    assert np.allclose(frames[0].pose, ref.pose, atol=1e-9)


def test_first_party_backends_on_the_synthetic_cabinet():
    """Behaviour the contract does not force but the synthetic scene is built to show."""
    reg = load_registry()
    frame = synthetic_frame()
    dets = check_detector(reg.create("detector", {"name": "geometric"}), frame,
                          min_detections=1)
    cabinet = frame.gt_instances == CABINET_ID
    assert any((d.mask & cabinet).sum() > 0.5 * d.area for d in dets)
    parts = check_part_segmenter(reg.create("part_segmenter", {"name": "geometric"}), frame,
                                 cabinet, min_parts=2)
    assert len(parts) >= 2
    answer = check_reasoner(reg.create("reasoner", {"name": "rules"}))
    assert answer.object_label == "cabinet"
    assert any(a.motion == "revolute" and a.hinge is not None for a in answer.parts), \
        "the synthetic door should get a hinge: the hinge check would be vacuous otherwise"


def test_check_plugin_needs_a_dataset_path_and_a_known_plugin():
    reg = load_registry()
    with pytest.raises(ValueError, match="path"):
        check_plugin(reg, "dataset", "scene")
    with pytest.raises(Exception, match="available detector plugins"):
        check_plugin(reg, "detector", "nope")
    with pytest.raises(ValueError, match="unknown plugin kind"):
        check_plugin(reg, "widget", "x")


def test_check_plugin_reports_a_bad_override():
    with pytest.raises(AssertionError, match="detector/geometric config"):
        check_plugin(load_registry(), "detector", "geometric", {"no_such_field": 1})


def test_parametrize_plugins_ids_and_filters():
    mark = parametrize_plugins("detector", package=FIRST_PARTY)
    assert mark.args[0] == "kind,name"
    assert ("detector", "geometric") in mark.args[1]
    assert all(kind == "detector" for kind, _ in mark.args[1])
    assert "detector/geometric" in mark.kwargs["ids"]
    assert installed_plugins(package="no-such-package") == []
    with pytest.raises(ValueError, match="unknown plugin kinds"):
        installed_plugins("widget")


# --- the kit is honest: broken backends fail ----------------------------------------------


class GTDetector(Detector):
    """A correct detector: the ground-truth cabinet mask."""

    def detect(self, frame: Frame) -> list[Detection]:
        if frame.gt_instances is None:
            return []
        mask = frame.gt_instances == CABINET_ID
        return [Detection(mask, "cabinet", 0.9, Detection.box_of(mask))] if mask.any() else []


def test_a_correct_detector_passes():
    dets = check_detector(GTDetector(), min_detections=1)
    assert len(dets) == 1


class HalfMaskDetector(GTDetector):
    def detect(self, frame):
        return [dataclasses.replace(d, mask=d.mask[::2, ::2]) for d in super().detect(frame)]


class LooseBoxDetector(GTDetector):
    def detect(self, frame):
        return [dataclasses.replace(d, box=(0, 0, d.box[2], d.box[3]))
                for d in super().detect(frame)]


class OverconfidentDetector(GTDetector):
    def detect(self, frame):
        return [dataclasses.replace(d, score=1.5) for d in super().detect(frame)]


class IntMaskDetector(GTDetector):
    def detect(self, frame):
        return [dataclasses.replace(d, mask=d.mask.astype(np.uint8)) for d in super().detect(frame)]


class RandomDetector(Detector):
    def __init__(self):
        self.rng = np.random.default_rng()

    def detect(self, frame):
        mask = self.rng.random(frame.depth.shape) > 0.5
        return [Detection(mask, "noise", 0.5, Detection.box_of(mask))]


class NoDepthCrashDetector(GTDetector):
    def detect(self, frame):
        valid = frame.depth[frame.depth > 0]
        _ = valid.min()  # ValueError on a frame with no valid depth
        return super().detect(frame)


class MutatingDetector(GTDetector):
    def detect(self, frame):
        frame.depth[frame.depth > 5] = 0  # "cleans" its input in place
        return super().detect(frame)


@pytest.mark.parametrize("detector, message", [
    (HalfMaskDetector(), r"mask has shape \(96, 128\), the frame is \(H, W\) = \(192, 256\)"),
    (LooseBoxDetector(), "does not match its mask"),
    (OverconfidentDetector(), r"score must be a finite number in \[0, 1\], got 1.5"),
    (IntMaskDetector(), "mask dtype is uint8, expected bool"),
    (RandomDetector(), "not deterministic"),
    (NoDepthCrashDetector(), "frame with no valid depth.*raised ValueError"),
    (MutatingDetector(), "modified its input frame's 'depth'"),
], ids=["wrong-mask-shape", "loose-box", "score>1", "int-mask", "random", "crash-no-depth",
        "mutates-input"])
def test_broken_detector_fails(detector, message):
    with pytest.raises(AssertionError, match=message):
        check_detector(detector)


def test_detector_min_detections():
    look_away = look_at([0.0, -2.0, 1.3], [0.0, -4.0, 0.4])  # the cabinet is behind the camera
    with pytest.raises(AssertionError, match="expected at least 1"):
        check_detector(GTDetector(), synthetic_frame(pose=look_away), min_detections=1)


class MeanColorEmbedder(Embedder):
    """A correct embedder: the normalised mean colour (plus a bias) of each mask."""

    dim = 4

    def embed(self, frame, detections):
        out = np.zeros((len(detections), 4), np.float32)
        for i, d in enumerate(detections):
            if d.mask.any():
                v = np.r_[frame.rgb[d.mask].mean(axis=0) / 255.0, 1.0]
                out[i] = v / np.linalg.norm(v)
        return out


def test_a_correct_embedder_passes():
    feats = check_embedder(MeanColorEmbedder())
    assert feats.shape == (2, 4)


class UnnormalisedEmbedder(MeanColorEmbedder):
    def embed(self, frame, detections):
        return np.ones((len(detections), self.dim), np.float32)


class Float64Embedder(MeanColorEmbedder):
    def embed(self, frame, detections):
        return super().embed(frame, detections).astype(np.float64)


class NoEmptyEmbedder(MeanColorEmbedder):
    def embed(self, frame, detections):
        if not detections:
            return np.zeros((1, self.dim), np.float32)
        return super().embed(frame, detections)


class PositionEmbedder(MeanColorEmbedder):
    """Unit rows, but by position in the batch, not by detection."""

    def embed(self, frame, detections):
        return np.eye(self.dim, dtype=np.float32)[np.arange(len(detections)) % self.dim]


class WrongCountEmbedder(MeanColorEmbedder):
    def embed(self, frame, detections):
        return super().embed(frame, detections)[:1]


@pytest.mark.parametrize("embedder, message", [
    (UnnormalisedEmbedder(), "row 0 has norm 2; rows must be L2-normalised"),
    (Float64Embedder(), "dtype float64, expected float32"),
    (NoEmptyEmbedder(), r"no detections.*returned shape \(1, 4\), expected \(N, dim\) = \(0, 4\)"),
    (PositionEmbedder(), "row i must describe detection i"),
    (WrongCountEmbedder(), r"returned shape \(1, 4\), expected \(N, dim\) = \(2, 4\)"),
], ids=["non-unit", "float64", "n=0", "by-position", "wrong-n"])
def test_broken_embedder_fails(embedder, message):
    with pytest.raises(AssertionError, match=message):
        check_embedder(embedder)


def _gaussian_map():
    return load_registry().create("map", {"name": "gaussian"})


def _wrapped_map(**methods):
    """The first-party Gaussian map with some methods replaced."""
    base = _gaussian_map()
    cls = type("BrokenMap", (type(base),), methods)
    return cls(base.cfg)


def _shifted_lift(self, frame, detection, feature):
    g = type(self).__mro__[1].lift(self, frame, detection, feature)
    g.means = g.means + np.float32(0.5)
    return g


def _indefinite_lift(self, frame, detection, feature):
    g = type(self).__mro__[1].lift(self, frame, detection, feature)
    g.covariances = -g.covariances
    return g


def _lossy_merge(self, existing, new):
    return existing


def _overexposed_render(self, gaussians, intrinsics, pose):
    r = type(self).__mro__[1].render(self, gaussians, intrinsics, pose)
    r.alpha = r.alpha * 3.0
    return r


def _world_to_camera_render(self, gaussians, intrinsics, pose):
    return type(self).__mro__[1].render(self, gaussians, intrinsics, np.linalg.inv(pose))


@pytest.mark.parametrize("methods, message", [
    ({"lift": _shifted_lift}, "from the detection's back-projected depth"),
    ({"lift": _indefinite_lift}, "not positive semi-definite"),
    ({"merge": _lossy_merge}, "does not cover the second set"),
    ({"render": _overexposed_render}, r"alpha must be in \[0, 1\]"),
    ({"render": _world_to_camera_render}, "painted"),
], ids=["shifted-means", "negative-covariance", "lossy-merge", "alpha>1", "inverted-pose"])
def test_broken_map_backend_fails(methods, message):
    check_map_backend(_gaussian_map())  # the unbroken one passes
    with pytest.raises(AssertionError, match=message):
        check_map_backend(_wrapped_map(**methods))


class GTPartSegmenter(PartSegmenter):
    """A correct segmenter: the ground-truth parts inside the mask."""

    def segment(self, frame, object_mask):
        out = []
        for pid in PART_IDS.values():
            m = (frame.gt_parts == pid) & object_mask
            if m.any():
                out.append(m)
        return out


class OverlappingSegmenter(GTPartSegmenter):
    def segment(self, frame, object_mask):
        parts = super().segment(frame, object_mask)
        return parts + [parts[0].copy()] if parts else parts


class SpillingSegmenter(GTPartSegmenter):
    def segment(self, frame, object_mask):
        return [np.ones_like(object_mask)] if object_mask.any() else []


def test_part_segmenter_checks():
    parts = check_part_segmenter(GTPartSegmenter(), min_parts=3)
    assert len(parts) == 3
    with pytest.raises(AssertionError, match="overlap on"):
        check_part_segmenter(OverlappingSegmenter())
    with pytest.raises(AssertionError, match="pixels outside the object mask"):
        check_part_segmenter(SpillingSegmenter())


WOOD = Material("wood", 1.1e10, 0.3, 600.0)


class DoorReasoner(Reasoner):
    """A correct reasoner: the biggest part is a door hinged on its first edge."""

    hinge: tuple[int, int] | None = (0, 1)
    motion = "revolute"
    material = WOOD
    confidence = 0.8

    def reason(self, view):
        parts = [PartAnswer(p.index, "body", "fixed", materials=[(WOOD, 1.0)])
                 for p in view.parts]
        if parts:
            door = max(view.parts, key=lambda p: p.area_px).index
            parts[door] = PartAnswer(door, "door", self.motion, hinge=self.hinge,
                                     materials=[(self.material, 1.0)])
        return ViewAnswer("cabinet", parts)

    def relate(self, query):
        return "on", self.confidence


def test_a_correct_reasoner_passes():
    answer = check_reasoner(DoorReasoner())
    assert any(a.hinge is not None for a in answer.parts)


def _reasoner(**attrs):
    return type("BrokenReasoner", (DoorReasoner,), attrs)()


def test_reasoner_naming_a_nonexistent_hinge_vertex_fails():
    view = synthetic_view()
    n_vertices = len(max(view.parts, key=lambda p: p.area_px).vertices_2d)
    with pytest.raises(AssertionError,
                       match=rf"hinge \(0, 99\) names a vertex that does not exist: part \d+ "
                             rf"has {n_vertices} hinge candidates"):
        check_reasoner(_reasoner(hinge=(0, 99)), view)


@pytest.mark.parametrize("attrs, message", [
    ({"hinge": (2, 2)}, "starts and ends at the same vertex"),
    ({"motion": "spinning", "hinge": None}, "motion 'spinning' is not one of"),
    ({"motion": "fixed"}, "has a hinge but motion 'fixed'"),
    ({"material": Material("jelly", 1e3, 0.7, 1000.0)}, r"Poisson ratio must be in \(-1, 0.5\]"),
    ({"material": Material("void", 1e9, 0.3, 0.0)}, "density must be > 0"),
    ({"confidence": 1.5}, r"confidence must be a float in \[0, 1\]"),
], ids=["degenerate-hinge", "bad-motion", "hinge-on-fixed", "poisson", "density",
        "relate-confidence"])
def test_broken_reasoner_fails(attrs, message):
    with pytest.raises(AssertionError, match=message):
        check_reasoner(_reasoner(**attrs))


def test_reasoner_answering_a_missing_part_fails():
    class GhostPart(DoorReasoner):
        def reason(self, view):
            ans = super().reason(view)
            ans.parts.append(PartAnswer(len(view.parts) + 5, "ghost", "fixed"))
            return ans

    with pytest.raises(AssertionError, match="names no part of the view"):
        check_reasoner(GhostPart())


class LeakyExporter(Exporter):
    def export(self, graph, out_dir):
        inside = Path(out_dir) / "graph.txt"
        inside.write_text(str(len(graph.objects)))
        (Path(out_dir).parent / "leak.txt").write_text("oops")
        return [inside]


class RelativeExporter(Exporter):
    def export(self, graph, out_dir):
        Path("graph.txt").write_text("written to the working directory")
        return [Path(out_dir)]


class PhantomExporter(Exporter):
    def export(self, graph, out_dir):
        return [Path(out_dir) / "never_written.json"]


class ClobberingExporter(Exporter):
    def export(self, graph, out_dir):
        path = Path(out_dir) / "provenance.json"
        path.write_text("replaced")  # another stage's file in the run folder
        return [path]


@pytest.mark.parametrize("exporter, message", [
    (LeakyExporter(), r"wrote outside the run folder .*leak\.txt"),
    (RelativeExporter(), r"wrote outside the run folder .*graph\.txt"),
    (PhantomExporter(), "which does not exist"),
    (ClobberingExporter(), r"changed .*provenance\.json"),
], ids=["leak", "relative-path", "phantom", "clobber"])
def test_broken_exporter_fails(exporter, message, tmp_path):
    with pytest.raises(AssertionError, match=message):
        check_exporter(exporter, synthetic_graph(), tmp_path)


class FramesSource(DataSource):
    """An in-memory source of synthetic frames, optionally corrupted."""

    def __init__(self, corrupt=None, n: int = 3):
        self.frames = [synthetic_frame(96, 72, angle_deg=a, index=i)
                       for i, a in enumerate(np.linspace(-10, 10, n))]
        if corrupt:
            self.frames = [corrupt(f) for f in self.frames]

    @property
    def intrinsics(self) -> Intrinsics:
        return self.frames[0].intrinsics

    def __len__(self):
        return len(self.frames)

    def frame(self, index):
        return self.frames[index]


class EmptySource(FramesSource):
    def __len__(self):
        return 0


def _scaled_pose(f):
    pose = f.pose.copy()
    pose[:3, :3] *= 1.1
    return dataclasses.replace(f, pose=pose)


def test_dataset_checks():
    assert len(check_dataset(FramesSource())) == 3
    bad = {
        "not a rigid camera-to-world transform": _scaled_pose,
        "not plausible metres": lambda f: dataclasses.replace(f, depth=f.depth * 1000),
        "depth dtype is float64": lambda f: dataclasses.replace(
            f, depth=f.depth.astype(np.float64)),
        r"rgb has shape \(72, 96\)": lambda f: dataclasses.replace(f, rgb=f.rgb[..., 0]),
        "index is 0, not 1": lambda f: dataclasses.replace(f, index=0),
        "depth has NaN": lambda f: dataclasses.replace(
            f, depth=np.where(f.depth > 0, f.depth, np.float32(np.nan))),
    }
    for message, corrupt in bad.items():
        with pytest.raises(AssertionError, match=message):
            check_dataset(FramesSource(corrupt))
    with pytest.raises(AssertionError, match="must be a positive int"):
        check_dataset(EmptySource())


def test_synthetic_inputs_are_consistent():
    frame = synthetic_frame(160, 120)
    assert frame.rgb.shape == (120, 160, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.dtype == np.float32 and (frame.depth > 0).any()
    assert set(np.unique(frame.gt_parts)) == {0, *PART_IDS.values()}
    dets = synthetic_detections(frame)
    assert [d.label for d in dets] == ["cabinet", "door"]
    view = synthetic_view()
    assert len(view.parts) == 3 and all(len(p.vertices_2d) >= 3 for p in view.parts)
    from physgraph_core.scene_io import graph_from_dict, graph_to_dict, validate_graph_dict

    d = graph_to_dict(synthetic_graph())
    validate_graph_dict(d)
    assert [o.label for o in graph_from_dict(d).objects] == ["cabinet", "table", "box"]
