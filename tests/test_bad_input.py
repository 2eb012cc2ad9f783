"""The hostile-input suite: every case of the hostile pass (issue 20), replayed so none
regresses. Each case gives one line (an error or a warning) naming the file, key or path,
loses nothing and leaves nothing stale; `docs/reliability.md` lists what each group checks.

Most cases run in-process on a 4-frame 96x72 scene; the few that are about the command
line run it.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import logging
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from physgraph_core.errors import ConfigError, InputError, PhysGraphError, as_user_error
from physgraph_core.pipeline.params import PipelineParams, check_params
from physgraph_core.registry import load_registry
from physgraph_core.sweep import REJECTED, read_status, reject_unknown, run_recorded

BIN = Path(sys.executable).parent / "physgraph"


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from physgraph_bench.synth import build_demo_scene, write_scene

    out = tmp_path_factory.mktemp("hostile") / "tiny"
    write_scene(build_demo_scene(seed=1, n_frames=4, width=96, height=72), out, progress=False)
    return out


def _copy(scene: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "scene"
    shutil.copytree(scene, dst)
    return dst


def _read_all(scene: Path) -> None:
    """What a run reads of a scene folder: the source, every frame, the ground truth."""
    from physgraph_core.metrics import load_ground_truth
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    src = SceneFolderSource(SceneFolderConfig(path=str(scene)))
    src.load_gt_ids = True
    for i in range(len(src)):
        src.frame(i)
    gt = src.ground_truth()
    if gt is not None:
        load_ground_truth(scene, gt)


def _edit_pose(line: int, field: int, value: str) -> Callable[[Path], None]:
    def edit(scene: Path) -> None:
        rows = (scene / "poses.txt").read_text().splitlines()
        nums = rows[line].split()
        nums[field] = value
        rows[line] = " ".join(nums)
        (scene / "poses.txt").write_text("\n".join(rows) + "\n")
    return edit


def _write(rel: str, data: bytes | str) -> Callable[[Path], None]:
    def edit(scene: Path) -> None:
        path = scene / rel
        path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data)
    return edit


def _image(rel: str, img: np.ndarray) -> Callable[[Path], None]:
    def edit(scene: Path) -> None:
        cv2.imwrite(str(scene / rel), img)
    return edit


def _json_edit(rel: str, change: Callable[[dict], None]) -> Callable[[Path], None]:
    def edit(scene: Path) -> None:
        d = json.loads((scene / rel).read_text())
        change(d)
        (scene / rel).write_text(json.dumps(d))
    return edit


def _remove(rel: str) -> Callable[[Path], None]:
    return lambda scene: (scene / rel).unlink()


def _set(path: tuple, value: object) -> Callable[[dict], None]:
    def change(d: dict) -> None:
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return change


def _drop(path: tuple) -> Callable[[dict], None]:
    def change(d: dict) -> None:
        node = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return change


DEEP = "[" * 100_000 + "]" * 100_000
# (case id, how the scene is broken, the file the error names, words it says)
SCENE_CASES = [
    ("pose-absurd-translation", _edit_pose(1, 3, "1e308"), "poses.txt", "beyond"),
    ("pose-nan", _edit_pose(0, 3, "nan"), "poses.txt", "non-finite"),
    ("pose-scaled", _edit_pose(0, 0, "2.5"), "poses.txt", "rigid"),
    ("pose-bottom-row", _edit_pose(2, 12, "1"), "poses.txt", "bottom row"),
    ("pose-15-numbers", lambda s: _write("poses.txt", "1 " * 15 + "\n" * 4)(s), "poses.txt",
     "15 numbers"),
    ("pose-not-a-number", _edit_pose(0, 5, "abc"), "poses.txt", "not 16 numbers"),
    ("pose-too-few", lambda s: _write("poses.txt", (s / "poses.txt").read_text()
                                      .splitlines()[0] + "\n")(s), "poses.txt", "1 poses"),
    ("pose-file-missing", _remove("poses.txt"), "poses.txt", "missing"),
    ("rgb-corrupt", _write("rgb/000001.png", b"\x89PNG not really"), "000001.png",
     "unreadable"),
    ("rgb-missing", _remove("rgb/000002.png"), "000002.png", "missing"),
    ("rgb-wrong-size", _image("rgb/000000.png", np.zeros((10, 10, 3), np.uint8)),
     "000000.png", "intrinsics"),
    ("rgb-16-bit", _image("rgb/000000.png", np.zeros((72, 96, 3), np.uint16)), "000000.png",
     "8-bit"),
    ("depth-corrupt", _write("depth/000003.png", b"garbage"), "000003.png", "unreadable"),
    ("depth-8-bit", _image("depth/000000.png", np.zeros((72, 96), np.uint8)), "000000.png",
     "16-bit"),
    ("depth-3-channel", _image("depth/000000.png", np.zeros((72, 96, 3), np.uint16)),
     "000000.png", "single-channel"),
    ("depth-wrong-size", _image("depth/000001.png", np.zeros((20, 20), np.uint16)),
     "000001.png", "intrinsics"),
    ("scene-json-invalid", _write("scene.json", "{\"format\": "), "scene.json", "invalid JSON"),
    ("scene-json-deep", _write("scene.json", DEEP), "scene.json", "nested too deeply"),
    ("scene-json-not-object", _write("scene.json", "[1, 2]"), "scene.json", "JSON object"),
    ("intrinsics-missing-fx", _json_edit("scene.json", _drop(("intrinsics", "fx"))),
     "scene.json", "fx"),
    ("intrinsics-negative-fy", _json_edit("scene.json", _set(("intrinsics", "fy"), -5)),
     "scene.json", "fy"),
    ("intrinsics-string-cx", _json_edit("scene.json", _set(("intrinsics", "cx"), "middle")),
     "scene.json", "cx"),
    ("depth-scale-zero", _json_edit("scene.json", _set(("depth_scale",), 0)), "scene.json",
     "depth_scale"),
    ("frames-more-than-images", _json_edit("scene.json", _set(("frames",), 40)), "poses.txt",
     "40 frames"),
    ("gt-graph-invalid-json", _write("gt/scene_graph.json", "{"), "scene_graph.json",
     "invalid JSON"),
    ("gt-graph-deep", _write("gt/scene_graph.json", DEEP), "scene_graph.json",
     "nested too deeply"),
    ("gt-graph-no-label", _json_edit("gt/scene_graph.json", _drop(("objects", 0, "label"))),
     "scene_graph.json", "label"),
    ("gt-label-nul", _json_edit("gt/scene_graph.json", _set(("objects", 0, "label"), "a\x00b")),
     "scene_graph.json", "label"),
    ("gt-label-bel", _json_edit("gt/scene_graph.json",
                                _set(("objects", 0, "parts", 0, "label"), "door\x07")),
     "scene_graph.json", "label"),
    ("gt-label-surrogate", lambda s: _write("gt/scene_graph.json", (s / "gt/scene_graph.json")
                                            .read_text().replace('"label": "cabinet"',
                                                                 '"label": "cab\\ud800inet"', 1)
                                            )(s), "scene_graph.json", "label"),
    ("gt-label-huge", _json_edit("gt/scene_graph.json", _set(("objects", 0, "label"), "x" * 5000)),
     "scene_graph.json", "label"),
    ("gt-relation-control", _json_edit("gt/scene_graph.json", _set(("edges", 0, "relation"),
                                                                   "on\x1b[31m")),
     "scene_graph.json", "relation"),
    ("gt-material-name-c1", _json_edit("gt/scene_graph.json",
                                       _set(("objects", 0, "parts", 0, "material", "name"),
                                            "wood\x85")), "scene_graph.json", "name"),
    ("gt-points-corrupt", _write("gt/points.npz", b"not an npz"), "points.npz", ""),
    ("gt-affordances-invalid", _write("gt/affordances.json", "[oops"), "affordances.json",
     "invalid JSON"),
    ("gt-visibility-version", _json_edit("gt/part_visibility.json", _set(("version",), 7)),
     "part_visibility.json", "version"),
]


@pytest.mark.parametrize("case,break_it,names,says", SCENE_CASES,
                         ids=[c[0] for c in SCENE_CASES])
def test_a_broken_scene_folder_is_one_error_naming_the_file(
        tiny_scene: Path, tmp_path: Path, case: str, break_it: Callable[[Path], None],
        names: str, says: str) -> None:
    scene = _copy(tiny_scene, tmp_path)
    break_it(scene)
    with pytest.raises(PhysGraphError) as err:
        _read_all(scene)
    msg = str(err.value)
    assert "\n" not in msg and names in msg and says in msg, msg


def test_the_unbroken_tiny_scene_reads(tiny_scene: Path) -> None:
    _read_all(tiny_scene)  # the cases above fail for their edit, not for the scene


# --- input that reads but maps to nothing: warnings ------------------------------------------


def _run_pipeline(scene: Path) -> object:
    from physgraph_core.pipeline.run import build_scene_graph
    from physgraph_bench.benchmark import _components
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    src = SceneFolderSource(SceneFolderConfig(path=str(scene)))
    return build_scene_graph(src, _components("geometric"), progress=False)


def _zero_depth(scene: Path) -> None:
    for p in (scene / "depth").glob("*.png"):
        cv2.imwrite(str(p), np.zeros((72, 96), np.uint16))


def _striped_depth(scene: Path) -> None:
    for p in (scene / "depth").glob("*.png"):
        d = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        d[::2] = 65535
        cv2.imwrite(str(p), d)


@pytest.mark.parametrize("case,break_it,warns", [
    ("all-zero-depth", _zero_depth, ("under 5%", "frame 0", "no objects")),
    ("striped-65535-depth", _striped_depth, ("no objects after 4 frames",)),
], ids=lambda v: v if isinstance(v, str) else "")
def test_depth_that_maps_to_little_is_warned(tiny_scene: Path, tmp_path: Path,
                                             caplog: pytest.LogCaptureFixture, case: str,
                                             break_it: Callable[[Path], None],
                                             warns: tuple[str, ...]) -> None:
    scene = _copy(tiny_scene, tmp_path)
    break_it(scene)
    with caplog.at_level(logging.WARNING):
        graph = _run_pipeline(scene)
    assert not graph.objects
    for words in warns:
        assert words in caplog.text, caplog.text


def test_a_scene_that_maps_warns_nothing(tiny_scene: Path, caplog) -> None:
    with caplog.at_level(logging.WARNING):
        assert _run_pipeline(tiny_scene).objects
    assert "warning" not in caplog.text

def test_replica_cam_params_missing_keys_is_an_error_missing_scale_a_warning(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    from physgraph_plugins.datasets.replica import ReplicaConfig, ReplicaSource

    root = tmp_path / "Replica" / "room0"
    (root / "results").mkdir(parents=True)
    cv2.imwrite(str(root / "results" / "frame000000.jpg"), np.zeros((8, 8, 3), np.uint8))
    (root / "traj.txt").write_text(" ".join(map(str, np.eye(4).ravel())) + "\n")
    cam = root.parent / "cam_params.json"
    cam.write_text(json.dumps({"camera": {"w": 8, "h": 8, "fx": 5.0}}))
    with pytest.raises(InputError) as err:
        ReplicaSource(ReplicaConfig(path=str(root)))
    assert str(cam) in str(err.value) and "camera.fy, camera.cx, camera.cy" in str(err.value)
    ReplicaSource(ReplicaConfig(path=str(root), fy=5.0, cx=4.0, cy=4.0))  # the config fills in
    cam.write_text(json.dumps({"camera": {"w": 8, "h": 8, "fx": 5.0, "fy": 5.0, "cx": 4.0,
                                          "cy": 4.0}}))
    with caplog.at_level(logging.WARNING):
        ReplicaSource(ReplicaConfig(path=str(root)))
    assert "no camera.scale" in caplog.text and str(cam) in caplog.text


def test_a_streamed_frame_with_an_absurd_pose_is_refused(tiny_scene: Path) -> None:
    from physgraph_bench.benchmark import _components
    from physgraph_core.pipeline.run import SceneGraphBuilder
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    frame = SceneFolderSource(SceneFolderConfig(path=str(tiny_scene))).frame(0)
    frame.pose[0, 3] = 1e308
    with pytest.raises(InputError, match="beyond"):
        SceneGraphBuilder(_components("geometric")).add_frame(frame)


# --- config values ---------------------------------------------------------------------------


PARAM_CASES = [
    ("mass.n_voxels", 0, "pipeline.mass.n_voxels must be in [1, 1000000]"),
    ("keyframes.count", -3, "pipeline.keyframes.count must be >= 1"),
    ("association.lambda_geo", 1e9, "pipeline.association.lambda_geo must be in [0, 1]"),
    ("association.delta_s", -0.5, "pipeline.association.delta_s"),
    ("association.min_points", 0, "pipeline.association.min_points"),
    ("association.pose_jump_deg", 0.0, "pipeline.association.pose_jump_deg"),
    ("keyframes.candidates", 1, "must be >= pipeline.keyframes.count"),
    ("keyframes.selection", "best", "pipeline.keyframes.selection must be one of"),
    ("mass.model", "magic", "pipeline.mass.model must be one of"),
    ("mass.knn", 0, "pipeline.mass.knn"),
    ("seed", -1, "pipeline.seed"),
]


@pytest.mark.parametrize("key,value,says", PARAM_CASES, ids=[c[0] for c in PARAM_CASES])
def test_a_parameter_out_of_range_names_its_key(key: str, value: object, says: str) -> None:
    params = PipelineParams()
    section, _, leaf = key.rpartition(".")
    setattr(getattr(params, section) if section else params, leaf, value)
    with pytest.raises(ConfigError, match=None) as err:
        check_params(params)
    assert says in str(err.value)


PLUGIN_CASES = [
    ("detector", {"name": "geometric", "bogus": 1}, "unknown config key detector.bogus"),
    ("detector", {"name": "geometric", "scale": 0}, "detector.scale must be in (0, 1]"),
    ("detector", {"name": "geometric", "scale": "big"}, "detector.scale"),
    ("detector", {"name": "doesnotexist"}, "available detector plugins"),
    ("embedder", {"name": "color_hist", "nonsense": True}, "unknown config key embedder"),
    ("map", {"name": "tsdf", "voxel_size": 0}, "map.voxel_size must be > 0"),
    ("reasoner", {"name": "rules", "extra_key": 1}, "unknown config key reasoner.extra_key"),
]


@pytest.mark.parametrize("kind,node,says", PLUGIN_CASES,
                         ids=[f"{k}-{'-'.join(map(str, n.values()))}" for k, n, _ in PLUGIN_CASES])
def test_a_bad_plugin_value_is_one_config_error(kind: str, node: dict, says: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_registry().create(kind, node, kind)
    assert says in str(err.value) and "\n" not in str(err.value)


def test_a_multirun_leaves_out_only_the_unknown_plugin_name() -> None:
    known = {"detector": ["geometric", "oracle"], "embedder": ["color_hist"]}
    argv = ["-m", "detector=geometric,nosuch,oracle", "embedder=color_hist",
            "detector.scale=0.5,1.0", "pipeline.seed=choice(1,2)"]
    assert reject_unknown(argv, known) == ["-m", "detector=geometric,oracle",
                                           "embedder=color_hist", "detector.scale=0.5,1.0",
                                           "pipeline.seed=choice(1,2)"]
    assert [r["override"] for r in REJECTED] == ["detector=nosuch"]
    assert reject_unknown(["detector=nosuch,other"], known) == ["detector=nosuch,other"]
    REJECTED.clear()


# --- hostile text in labels --------------------------------------------------------------------

HOSTILE_LABELS = {"nul": "door\x00", "bel": "door\x07", "escape": "door\x1b[2J",
                  "c1": "door\x85\x9b", "surrogate": "door\ud800", "huge": "door" * 5000,
                  "newline": "door\nhandle"}


@pytest.mark.parametrize("name", sorted(HOSTILE_LABELS))
def test_hostile_labels_are_cleaned_and_every_export_loads(name: str, tmp_path: Path) -> None:
    import mujoco

    from physgraph_core.scene_io import load_graph
    from physgraph_core.testing.synthetic import synthetic_graph

    bad = HOSTILE_LABELS[name]
    graph = synthetic_graph()  # rebuilt through the constructors, as every source builds it
    obj, part = graph.objects[0], graph.objects[0].parts[0]
    material = dataclasses.replace(part.material, name=bad)
    parts = [dataclasses.replace(part, label=bad, material=material), *obj.parts[1:]]
    graph.objects[0] = dataclasses.replace(obj, label=bad, parts=parts)
    graph.edges[0] = dataclasses.replace(graph.edges[0], relation=bad)
    labels = [graph.objects[0].label, graph.objects[0].parts[0].label, graph.edges[0].relation,
              graph.objects[0].parts[0].material.name]
    for text in labels:
        assert text.startswith("door") and len(text) <= 200
        assert not any(ord(c) < 32 or 0x7F <= ord(c) <= 0x9F or 0xD800 <= ord(c) <= 0xDFFF
                       for c in text), repr(text)
    reg = load_registry()
    for exporter in ("json", "mujoco", "urdf", "viewer"):
        reg.create("exporter", {"name": exporter}).export(graph, tmp_path)
    load_graph(tmp_path / "scene_graph.json")
    mujoco.MjModel.from_xml_path(str(tmp_path / "mujoco" / "scene.xml"))
    ET.parse(tmp_path / "urdf" / "scene.urdf")
    (tmp_path / "viewer" / "index.html").read_text(encoding="utf-8")


def test_a_model_label_is_cleaned_before_it_is_cached() -> None:
    from physgraph_plugins.reasoners.vlm_answer import clean_label

    assert clean_label("Cabinet\ud800\x07 Door") == "cabinet door"


# --- the machine says no -------------------------------------------------------------------


@pytest.mark.parametrize("exc,says", [
    (PermissionError(errno.EACCES, "Permission denied", "/ro/run"), "/ro/run: [Errno 13]"),
    (OSError(errno.ENOSPC, "No space left on device", "/full/x.npz"), "[Errno 28] No space"),
    (OSError(errno.EROFS, "Read-only file system", "/mnt/ro"), "Read-only"),
    (MemoryError(), "out of memory"),
    (RecursionError("maximum recursion depth exceeded"), "nested too deeply"),
], ids=["permission", "disk-full", "read-only", "memory", "recursion"])
def test_a_system_limit_fails_the_run_in_one_line(tmp_path: Path, caplog, exc: BaseException,
                                                  says: str) -> None:
    def work(_digest: str) -> None:
        raise exc

    with pytest.raises(SystemExit) as stop:
        run_recorded(tmp_path, False, lambda: "abc", work, {"code": 0})
    assert stop.value.code == 2
    status = read_status(tmp_path)
    assert status is not None and status["state"] == "failed"
    shown = [r for r in caplog.records if r.levelno >= logging.ERROR
             and not getattr(r, "file_only", False)]
    assert len(shown) == 1 and shown[0].exc_info is None and says in shown[0].getMessage()
    assert as_user_error(ValueError("a bug")) is None  # a bug keeps its traceback


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=300)


def test_make_scene_refuses_an_absurd_size_before_allocating(tmp_path: Path) -> None:
    res = _cli("make-scene", "--seed", "1", "--out", str(tmp_path / "s"), "--frames", "2",
               "--size", "100000x100000")
    assert res.returncode == 2 and "size at most 8192x8192" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "s").exists()


def test_query_on_deeply_nested_json_names_the_file(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from physgraph_core.cli.main import main

    (tmp_path / "scene_graph.json").write_text(DEEP)
    assert main(["query", str(tmp_path), "open the door", "--allow-incomplete"]) == 2
    err = capsys.readouterr().err
    assert "nested too deeply" in err and str(tmp_path / "scene_graph.json") in err
