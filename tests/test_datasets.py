"""Tests of the dataset readers (scene folder, Replica) on tiny synthetic folders."""

from __future__ import annotations

import json
import os
import sys
import types
from pathlib import Path

import cv2
import numpy as np
import pytest

from physgraph_core.errors import ConfigError, InputError
from physgraph_core.geometry import backproject, pixel_rays, project
from physgraph_core.registry import Registry
from physgraph_core.types import Intrinsics, SceneGraph
from physgraph_plugins import datasets
from physgraph_plugins.datasets.replica import ReplicaConfig, ReplicaSource
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

W, H = 32, 24
K = Intrinsics(width=W, height=H, fx=30.0, fy=30.0, cx=15.5, cy=11.5)
WALL_N, WALL_D = np.array([1.0, 0.0, 0.0]), -3.0  # the world plane x = 3 (a wall)
RED_BGR = (0, 0, 255)


def look_pose(position, yaw: float = 0.0) -> np.ndarray:
    """Camera-to-world pose of an OpenCV camera looking along world +x (z up), yawed."""
    base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # cols: x, y, z
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ base
    T[:3, 3] = position
    return T


POSES = [look_pose([0.0, 0.0, 1.0]), look_pose([0.5, 0.3, 1.2], 0.15),
         look_pose([-0.4, -0.2, 0.8], -0.2), look_pose([0.1, 0.4, 1.0], 0.05),
         look_pose([0.2, -0.3, 1.1], -0.1)]


def wall_depth(pose: np.ndarray) -> np.ndarray:
    """Z-depth (metres) of the wall seen from ``pose``."""
    rays_w = pixel_rays(K) @ pose[:3, :3].T
    return -(pose[:3, 3] @ WALL_N + WALL_D) / (rays_w @ WALL_N)


def write_png(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), img)


def pose_lines(poses) -> str:
    return "".join(" ".join(f"{x:.12g}" for x in np.asarray(p).ravel()) + "\n" for p in poses)


def make_scene(root: Path, n: int = 3, scale: float = 1000.0, gt: bool = False,
               **meta_overrides) -> Path:
    meta = {"format": "physgraph-scene", "version": 1,
            "intrinsics": {"width": W, "height": H, "fx": K.fx, "fy": K.fy, "cx": K.cx,
                           "cy": K.cy},
            "depth_scale": scale, "up": [0, 0, 1], "frames": n, "rgb_ext": ".png"}
    meta.update(meta_overrides)
    root.mkdir(parents=True, exist_ok=True)
    (root / "scene.json").write_text(json.dumps(meta))
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[:] = RED_BGR
    for i in range(n):
        write_png(root / "rgb" / f"{i:06d}.png", rgb)
        write_png(root / "depth" / f"{i:06d}.png",
                  np.round(wall_depth(POSES[i]) * scale).astype(np.uint16))
        if gt:
            ids = np.zeros((H, W), np.uint16)
            ids[4:10, 5:20] = 7 + i
            write_png(root / "gt" / "instances" / f"{i:06d}.png", ids)
    (root / "poses.txt").write_text(pose_lines(POSES[:n]))
    return root


def scene(root: Path, **cfg) -> SceneFolderSource:
    return SceneFolderSource(SceneFolderConfig(path=str(root), **cfg))


CAM = {"w": W, "h": H, "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "scale": 5000.0}


def make_replica(root: Path, n: int = 3, scale: float = 5000.0, cam_params: str = "parent"
                 ) -> Path:
    res = root / "results"
    res.mkdir(parents=True)
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[:] = RED_BGR
    for i in range(n):
        write_png(res / f"frame{i:06d}.jpg", rgb)
        write_png(res / f"depth{i:06d}.png",
                  np.round(wall_depth(POSES[i]) * scale).astype(np.uint16))
    (root / "traj.txt").write_text(pose_lines(POSES[:n]))
    if cam_params != "none":
        where = root.parent if cam_params == "parent" else root
        (where / "cam_params.json").write_text(json.dumps({"camera": {**CAM, "scale": scale}}))
    return root


def raises_input(fn, *words: str) -> InputError:
    with pytest.raises(InputError) as info:
        fn()
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{w!r} not in error message: {msg}"
    return info.value


# --- scene folder: happy path ---------------------------------------------------------


def test_scene_frames_depth_rgb_and_poses(tmp_path):
    src = scene(make_scene(tmp_path / "s"))
    assert len(src) == 3 and src.intrinsics == K
    assert np.allclose(src.up, [0, 0, 1])
    for i, frame in enumerate(src):
        assert frame.index == i
        assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
        assert np.allclose(frame.depth, wall_depth(POSES[i]), atol=6e-4)  # mm quantisation
        assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3)
        assert np.all(frame.rgb[..., 0] == 255) and np.all(frame.rgb[..., 1:] == 0)  # RGB
        assert np.allclose(frame.pose, POSES[i])
        assert frame.gt_instances is None and frame.gt_parts is None
    assert src.frame(0).depth[H // 2, W // 2] == pytest.approx(3.0, abs=0.02)
    assert src.ground_truth() is None


def test_scene_stride_and_max_frames(tmp_path):
    root = make_scene(tmp_path / "s", n=5)
    src = scene(root, stride=2)
    assert len(src) == 3 and src.frame_ids == [0, 2, 4]
    assert np.allclose(src.frame(1).pose, POSES[2])
    assert np.allclose(src.frame(1).depth, wall_depth(POSES[2]), atol=6e-4)
    assert len(scene(root, max_frames=2)) == 2
    src = scene(root, stride=2, max_frames=2)
    assert src.frame_ids == [0, 2] and np.allclose(src.poses, np.stack([POSES[0], POSES[2]]))
    with pytest.raises(IndexError):
        src.frame(2)
    with pytest.raises(ConfigError, match="stride"):
        scene(root, stride=0)


def test_scene_depth_trunc_and_jpg_and_up(tmp_path):
    root = make_scene(tmp_path / "s", up=[0, 2, 0], rgb_ext=".jpg")
    for i in range(3):
        os.replace(root / "rgb" / f"{i:06d}.png", root / "rgb" / f"{i:06d}.jpg")
    true = wall_depth(POSES[2])
    trunc = float(np.median(true))
    src = scene(root, depth_trunc=trunc)
    assert np.allclose(src.up, [0, 1, 0])
    d = src.frame(2).depth
    far = true > trunc + 1e-3
    assert far.any() and np.all(d[far] == 0) and np.all(d[~far] > 0)


def test_scene_gt_maps_and_ground_truth(tmp_path, monkeypatch):
    root = make_scene(tmp_path / "s", gt=True)
    f = scene(root).frame(1)
    assert f.gt_instances is not None and f.gt_instances[5, 6] == 8 and f.gt_instances[0, 0] == 0
    assert f.gt_parts is None
    (root / "gt" / "scene_graph.json").write_text("{}")
    seen = []
    fake = types.ModuleType("physgraph_core.scene_io")
    fake.load_graph = lambda path: seen.append(Path(path)) or SceneGraph()
    monkeypatch.setitem(sys.modules, "physgraph_core.scene_io", fake)
    assert isinstance(scene(root).ground_truth(), SceneGraph)
    assert seen == [root / "gt" / "scene_graph.json"]


def test_static_plane_from_two_poses_coincides_in_world(tmp_path):
    """The pose convention (camera-to-world, OpenCV axes) puts both views on one wall."""
    src = scene(make_scene(tmp_path / "s"))
    f0, f1 = src.frame(0), src.frame(1)
    p0 = backproject(f0.depth, f0.intrinsics, f0.pose)
    p1 = backproject(f1.depth, f1.intrinsics, f1.pose)
    assert np.abs(p0 @ WALL_N + WALL_D).max() < 2e-3
    assert np.abs(p1 @ WALL_N + WALL_D).max() < 2e-3
    # frame 0's points, seen from frame 1, land where frame 1 measured the same depth
    uv, z = project(p0, K, f1.pose)
    px = np.round(uv).astype(int)
    inside = (z > 0) & (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
    assert inside.sum() > 100
    measured = f1.depth[px[inside, 1], px[inside, 0]]
    assert np.median(np.abs(z[inside] - measured)) < 0.05
    # the same rays with the pose inverted (world-to-camera) would not coincide
    wrong = backproject(f1.depth, f1.intrinsics, np.linalg.inv(f1.pose))
    assert np.abs(wrong @ WALL_N + WALL_D).max() > 0.1


def test_registry_builds_both_readers(tmp_path):
    reg = Registry()
    datasets.physgraph_register(registry=reg)
    assert {"replica", "scene"} <= set(reg.names("dataset"))
    src = reg.create("dataset", {"name": "scene", "path": str(make_scene(tmp_path / "s")),
                                 "stride": 2})
    assert isinstance(src, SceneFolderSource) and len(src) == 2
    rep = reg.create("dataset", {"name": "replica",
                                 "path": str(make_replica(tmp_path / "Replica" / "room0"))})
    assert isinstance(rep, ReplicaSource) and len(rep) == 3
    with pytest.raises(ConfigError, match="path"):
        reg.create("dataset", {"name": "scene"})


# --- scene folder: bad input ----------------------------------------------------------


def test_missing_frame_file(tmp_path):
    root = make_scene(tmp_path / "s")
    (root / "rgb" / "000001.png").unlink()
    src = scene(root)  # lazy: construction does not read images
    raises_input(lambda: src.frame(1), "000001.png", "frame 1", "missing")
    (root / "depth" / "000002.png").unlink()
    raises_input(lambda: src.frame(2), "000002.png", "frame 2")


def test_unreadable_image(tmp_path):
    root = make_scene(tmp_path / "s")
    (root / "depth" / "000000.png").write_bytes(b"not a png")
    raises_input(lambda: scene(root).frame(0), "000000.png", "frame 0", "unreadable")


def test_depth_wrong_dtype(tmp_path):
    root = make_scene(tmp_path / "s")
    write_png(root / "depth" / "000001.png", np.full((H, W), 200, np.uint8))
    raises_input(lambda: scene(root).frame(1), "000001.png", "frame 1", "uint16")


def test_depth_wrong_size(tmp_path):
    root = make_scene(tmp_path / "s")
    write_png(root / "depth" / "000000.png", np.full((H // 2, W // 2), 2000, np.uint16))
    raises_input(lambda: scene(root).frame(0), "000000.png", "frame 0", "16x12")


def test_rgb_wrong_size_and_channels(tmp_path):
    root = make_scene(tmp_path / "s")
    write_png(root / "rgb" / "000002.png", np.zeros((H, W + 1, 3), np.uint8))
    raises_input(lambda: scene(root).frame(2), "000002.png", "frame 2", "33x24")
    write_png(root / "rgb" / "000002.png", np.zeros((H, W), np.uint8))
    raises_input(lambda: scene(root).frame(2), "000002.png", "frame 2", "3 channels")


def test_poses_line_with_15_numbers(tmp_path):
    root = make_scene(tmp_path / "s")
    lines = (root / "poses.txt").read_text().splitlines()
    lines[1] = " ".join(lines[1].split()[:15])
    (root / "poses.txt").write_text("\n".join(lines) + "\n")
    raises_input(lambda: scene(root), "poses.txt", "line 2", "15 numbers")


def test_fewer_poses_than_frames(tmp_path):
    root = make_scene(tmp_path / "s")
    (root / "poses.txt").write_text(pose_lines(POSES[:2]))
    raises_input(lambda: scene(root), "poses.txt", "2 poses", "3 frames")


def test_non_rigid_pose(tmp_path):
    root = make_scene(tmp_path / "s")
    bad = [p.copy() for p in POSES[:3]]
    bad[2][:3, :3] *= 1.05  # scaled rotation
    (root / "poses.txt").write_text(pose_lines(bad))
    raises_input(lambda: scene(root), "poses.txt", "frame 2", "line 3", "rigid")


def test_scene_json_missing_intrinsics(tmp_path):
    root = make_scene(tmp_path / "s")
    meta = json.loads((root / "scene.json").read_text())
    del meta["intrinsics"]
    (root / "scene.json").write_text(json.dumps(meta))
    raises_input(lambda: scene(root), "scene.json", "'intrinsics'")


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda m: m["intrinsics"].pop("fx"), "'intrinsics.fx'"),
        (lambda m: m["intrinsics"].__setitem__("width", "32"), "'intrinsics.width'"),
        (lambda m: m.__setitem__("depth_scale", "1000"), "'depth_scale'"),
        (lambda m: m.__setitem__("depth_scale", 0), "'depth_scale'"),
        (lambda m: m.pop("frames"), "'frames'"),
        (lambda m: m.__setitem__("format", "other"), "'format'"),
        (lambda m: m.__setitem__("version", 2), "'version'"),
        (lambda m: m.__setitem__("up", [0, 0]), "'up'"),
        (lambda m: m.__setitem__("rgb_ext", ".bmp"), "'rgb_ext'"),
    ],
    ids=["no-fx", "width-str", "scale-str", "scale-zero", "no-frames", "format", "version",
         "up", "rgb-ext"],
)
def test_scene_json_bad_fields(tmp_path, edit, field):
    root = make_scene(tmp_path / "s")
    meta = json.loads((root / "scene.json").read_text())
    edit(meta)
    (root / "scene.json").write_text(json.dumps(meta))
    raises_input(lambda: scene(root), "scene.json", field)


def test_scene_json_missing_or_malformed_and_folder_missing(tmp_path):
    root = make_scene(tmp_path / "s")
    (root / "scene.json").write_text('{"format": ')
    raises_input(lambda: scene(root), "scene.json", "invalid JSON")
    (root / "scene.json").unlink()
    raises_input(lambda: scene(root), "scene.json", "missing")
    raises_input(lambda: scene(tmp_path / "nope"), "nope", "not found")
    (root / "poses.txt").unlink()
    make_scene(root)
    (root / "poses.txt").unlink()
    raises_input(lambda: scene(root), "poses.txt", "missing")


# --- Replica --------------------------------------------------------------------------


def test_replica_cam_params_in_parent(tmp_path):
    root = make_replica(tmp_path / "Replica" / "room0")
    src = ReplicaSource(ReplicaConfig(path=str(root)))
    assert src.cam_params_path == tmp_path / "Replica" / "cam_params.json"
    assert src.intrinsics == K and src.depth_scale == 5000.0
    assert len(src) == 3 and np.allclose(src.up, [0, 0, 1])
    for i, f in enumerate(src):
        assert np.allclose(f.depth, wall_depth(POSES[i]), atol=2e-4)
        assert np.allclose(f.pose, POSES[i])
        assert f.rgb[..., 0].min() > 240 and f.rgb[..., 1:].max() < 15  # JPEG red, RGB order
    src = ReplicaSource(ReplicaConfig(path=str(root), stride=2, up=[0.0, -1.0, 0.0]))
    assert src.frame_ids == [0, 2] and np.allclose(src.up, [0, -1, 0])
    assert np.allclose(src.frame(1).pose, POSES[2])


def test_replica_cam_params_in_scene_folder_wins(tmp_path):
    root = make_replica(tmp_path / "Replica" / "room0", cam_params="here")
    (tmp_path / "Replica" / "cam_params.json").write_text(json.dumps({"camera": {"w": 1}}))
    src = ReplicaSource(ReplicaConfig(path=str(root)))
    assert src.cam_params_path == root / "cam_params.json" and src.intrinsics == K


def test_replica_without_cam_params_uses_config_then_defaults(tmp_path):
    root = make_replica(tmp_path / "room0", scale=6553.5, cam_params="none")
    src = ReplicaSource(ReplicaConfig(path=str(root)))
    assert src.cam_params_path is None
    assert src.intrinsics == Intrinsics(1200, 680, 600.0, 600.0, 599.5, 339.5)
    assert src.depth_scale == 6553.5
    raises_input(lambda: src.frame(0), "frame000000.jpg", "frame 0", "32x24")
    src = ReplicaSource(ReplicaConfig(path=str(root), width=W, height=H, fx=K.fx, fy=K.fy,
                                      cx=K.cx, cy=K.cy))
    assert src.intrinsics == K
    assert np.allclose(src.frame(0).depth, wall_depth(POSES[0]), atol=2e-4)
    # a config value overrides cam_params.json too
    (root / "cam_params.json").write_text(json.dumps({"camera": CAM}))
    src = ReplicaSource(ReplicaConfig(path=str(root), fx=31.0, depth_scale=6553.5))
    assert src.intrinsics.fx == 31.0 and src.intrinsics.fy == K.fy
    assert src.depth_scale == 6553.5


def test_replica_bad_inputs(tmp_path):
    root = make_replica(tmp_path / "Replica" / "room0")
    (root / "results" / "depth000001.png").unlink()
    raises_input(lambda: ReplicaSource(ReplicaConfig(path=str(root))).frame(1),
                 "depth000001.png", "frame 1")
    (root / "traj.txt").write_text(pose_lines(POSES[:2]))
    raises_input(lambda: ReplicaSource(ReplicaConfig(path=str(root))), "traj.txt", "2 poses")
    (tmp_path / "Replica" / "cam_params.json").write_text(
        json.dumps({"camera": {**CAM, "fx": "600"}}))
    raises_input(lambda: ReplicaSource(ReplicaConfig(path=str(root))), "cam_params.json",
                 "'camera.fx'")
    with pytest.raises(ConfigError, match="up"):
        ReplicaSource(ReplicaConfig(path=str(root), up=[0.0, 0.0]))
    empty = tmp_path / "empty"
    (empty / "results").mkdir(parents=True)
    raises_input(lambda: ReplicaSource(ReplicaConfig(path=str(empty))), "results",
                 "frame*.jpg")


# --- real data (optional) -------------------------------------------------------------


def _data_root() -> Path:
    env = os.environ.get("PHYSGRAPH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def test_real_rgbd_through_scene_folder(tmp_path):
    """ICL-NUIM frames (Open3D test data) converted to a scene folder reproject consistently."""
    src_dir = _data_root() / "rgbd_open3d_testdata" / "rgbd"
    if not src_dir.is_dir():
        pytest.skip(f"real RGB-D test data not found at {src_dir} (set PHYSGRAPH_DATA)")
    log = (src_dir / "trajectory.log").read_text().split("\n")
    poses = [np.array([[float(x) for x in log[5 * k + 1 + r].split()] for r in range(4)])
             for k in range(5)]
    root = tmp_path / "icl"
    for sub in ("rgb", "depth"):
        (root / sub).mkdir(parents=True)
    for k in range(5):
        (root / "rgb" / f"{k:06d}.jpg").write_bytes((src_dir / "color" / f"{k:05d}.jpg")
                                                    .read_bytes())
        (root / "depth" / f"{k:06d}.png").write_bytes((src_dir / "depth" / f"{k:05d}.png")
                                                      .read_bytes())
    (root / "poses.txt").write_text(pose_lines(poses))
    (root / "scene.json").write_text(json.dumps({
        "format": "physgraph-scene", "version": 1,
        "intrinsics": {"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5,
                       "cy": 239.5},
        "depth_scale": 1000.0, "frames": 5, "rgb_ext": ".jpg"}))
    src = scene(root)
    f0, f1 = src.frame(0), src.frame(4)  # about 10 cm apart
    assert f0.rgb.shape == (480, 640, 3) and 0.3 < np.median(f0.depth[f0.depth > 0]) < 6.0
    pts = backproject(f0.depth, f0.intrinsics, f0.pose, stride=4)
    uv, z = project(pts, f1.intrinsics, f1.pose)
    px = np.round(uv[z > 0]).astype(int)
    z = z[z > 0]
    inside = (px[:, 0] >= 0) & (px[:, 0] < 640) & (px[:, 1] >= 0) & (px[:, 1] < 480)
    measured = f1.depth[px[inside, 1], px[inside, 0]]
    ok = measured > 0
    assert ok.sum() > 5000
    # about 5 mm with camera-to-world poses; about 13 cm if they were read as world-to-camera
    assert np.median(np.abs(z[inside][ok] - measured[ok])) < 0.03
