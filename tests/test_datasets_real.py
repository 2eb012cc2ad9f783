"""Tests of the real-format readers: Redwood (on real data), ScanNet and TUM (on tiny
folders written in their formats) and the MultiScan annotation loader (on the sample)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from test_datasets import raises_input

from physgraph_core.errors import ConfigError
from physgraph_core.geometry import backproject
from physgraph_core.registry import Registry
from physgraph_core.testing import check_dataset
from physgraph_core.types import Intrinsics
from physgraph_plugins import datasets
from physgraph_plugins.datasets.multiscan import read_multiscan_annotation
from physgraph_plugins.datasets.redwood import (
    RedwoodConfig,
    RedwoodSource,
    read_open3d_intrinsics,
)
from physgraph_plugins.datasets.scannet import ScanNetConfig, ScanNetSource
from physgraph_plugins.datasets.tum import TUMConfig, TUMSource, associate


def data_dir(name: str) -> Path:
    """A folder of the shared real data; skips (saying where it looked) when absent."""
    root = Path(os.environ.get("PHYSGRAPH_DATA", ""))
    folder = root / name
    if not folder.is_dir():
        pytest.skip(f"real data {name!r} not found at {folder} (set PHYSGRAPH_DATA)")
    return folder




def write_png(path: Path, img: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), img)


def look_pose(position, yaw: float = 0.0) -> np.ndarray:
    """Camera-to-world pose of an OpenCV camera looking along world +x (z up), yawed."""
    base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # cols: x, y, z
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix() @ base
    T[:3, 3] = position
    return T


# --- Redwood on the real Open3D test data (ICL-NUIM living room) ----------------------


@pytest.fixture(scope="module")
def redwood() -> RedwoodSource:
    return RedwoodSource(RedwoodConfig(path=str(data_dir("rgbd_open3d_testdata") / "rgbd")))


def test_redwood_frames_and_intrinsics(redwood):
    assert redwood.intrinsics == Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    assert redwood.intrinsics_path.name == "camera_primesense.json"  # found in the parent
    assert len(redwood) == 5 and redwood.depth_scale == 1000.0
    f = redwood.frame(1)
    assert f.rgb.shape == (480, 640, 3) and f.depth.shape == (480, 640)
    assert 0.5 < float(np.median(f.depth[f.depth > 0])) < 5.0  # mm PNG read as metres
    assert f.source.endswith("00001.jpg")
    log = (redwood.root / "trajectory.log").read_text().split("\n")
    assert np.allclose(f.pose[0], [float(x) for x in log[6].split()])  # block 1, row 0
    check_dataset(redwood)


def test_redwood_frames_agree_in_world(redwood):
    """Frame 0 and 4 (10 cm apart) coincide in the world only with their own poses."""
    f0, f4 = redwood.frame(0), redwood.frame(4)
    tree = cKDTree(backproject(f0.depth, f0.intrinsics, f0.pose, stride=2))

    def median_nn(pose: np.ndarray) -> float:
        return float(np.median(tree.query(backproject(f4.depth, f4.intrinsics, pose,
                                                      stride=4))[0]))

    good = median_nn(f4.pose)
    assert good < 0.015  # measured 5 mm
    assert median_nn(np.eye(4)) > 0.3  # the camera frame is not the world frame
    assert median_nn(np.linalg.inv(f4.pose)) > 0.3  # world-to-camera read as camera-to-world
    assert median_nn(f0.pose) > 2.5 * good  # even a 10 cm pose error shows (measured 2 cm)


def test_redwood_matches_open3d_point_cloud(redwood):
    o3d = pytest.importorskip("open3d")
    K = redwood.intrinsics
    f = redwood.frame(2)
    p = redwood.paths(redwood.frame_ids[2])
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.io.read_image(str(p.rgb)), o3d.io.read_image(str(p.depth)), depth_scale=1000.0,
        depth_trunc=redwood.depth_trunc, convert_rgb_to_intensity=False)
    intr = o3d.camera.PinholeCameraIntrinsic(K.width, K.height, K.fx, K.fy, K.cx, K.cy)
    pcd = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intr, np.linalg.inv(f.pose))
    theirs = np.asarray(pcd.points)
    ours = backproject(f.depth, K, f.pose)
    assert theirs.shape == ours.shape and len(ours) > 100_000  # same pixels, same order
    assert np.abs(theirs - ours).max() < 1e-3
    assert np.abs(np.asarray(pcd.colors) * 255 - f.rgb[f.depth > 0]).max() < 1.0


def test_redwood_other_trajectory_and_bad_inputs(tmp_path, redwood):
    root = redwood.root
    odo = RedwoodSource(RedwoodConfig(path=str(root), trajectory="odometry.log"))
    assert np.allclose(odo.poses[0][:3, 3], [2.0, 2.0, -0.3])  # another world frame
    text = (root / "trajectory.log").read_text().splitlines()
    short = tmp_path / "short.log"
    short.write_text("\n".join(text[:15]) + "\n")
    raises_input(lambda: RedwoodSource(RedwoodConfig(path=str(root), trajectory=str(short))),
                 "short.log", "3 poses", "5 frames")
    bad = list(text)
    bad[7] = " ".join(bad[7].split()[:3])  # row 1 of pose 1 (file line 8) loses a number
    (tmp_path / "bad.log").write_text("\n".join(bad) + "\n")
    raises_input(lambda: RedwoodSource(RedwoodConfig(path=str(root),
                                                     trajectory=str(tmp_path / "bad.log"))),
                 "bad.log", "line 8", "3 numbers", "frame 1")
    bad = list(text)
    bad[5] = "1 2 3"
    (tmp_path / "pair.log").write_text("\n".join(bad) + "\n")
    raises_input(lambda: RedwoodSource(RedwoodConfig(path=str(root),
                                                     trajectory=str(tmp_path / "pair.log"))),
                 "pair.log", "line 6", "pairwise")


def test_open3d_intrinsics_json(tmp_path):
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"width": 64, "height": 48,
                               "intrinsic_matrix": [50.0, 0, 0, 0, 51.0, 0, 31.5, 23.5, 1]}))
    assert read_open3d_intrinsics(cam) == Intrinsics(64, 48, 50.0, 51.0, 31.5, 23.5)
    cam.write_text(json.dumps({"width": 64, "height": 48,
                               "intrinsic_matrix": [50.0, 0, 31.5, 0, 51.0, 23.5, 0, 0, 1]}))
    raises_input(lambda: read_open3d_intrinsics(cam), "cam.json", "'intrinsic_matrix'",
                 "row-major")
    cam.write_text(json.dumps({"width": 64, "intrinsic_matrix": [1] * 9}))
    raises_input(lambda: read_open3d_intrinsics(cam), "cam.json", "'height'")


# --- ScanNet (SensReader export layout) -----------------------------------------------

SCANNET_K = np.array([[577.590698, 0.0, 318.905426, 0.0], [0.0, 578.729797, 242.683609, 0.0],
                      [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
SCANNET_POSES = [look_pose([1.0, 2.0, 1.5], 0.1 * i) for i in range(5)]
PLANE_MM = 2000  # every depth pixel 2 m away


def write_matrix(path: Path, M: np.ndarray) -> None:
    """As SensReader's save_mat_to_file: one row per line, numbers as %f."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(" ".join(f"{x:f}" for x in row) + "\n" for row in M))


def make_scannet(root: Path, lost: tuple[int, ...] = (2,)) -> Path:
    """5 frames, 1296x968 colour (left red, right blue), 640x480 depth; ``lost`` are -inf."""
    color = np.zeros((968, 1296, 3), np.uint8)
    color[:, :648] = (0, 0, 255)  # BGR red
    color[:, 648:] = (255, 0, 0)  # BGR blue
    depth = np.full((480, 640), PLANE_MM, np.uint16)
    write_matrix(root / "intrinsic" / "intrinsic_depth.txt", SCANNET_K)
    write_matrix(root / "intrinsic" / "intrinsic_color.txt", SCANNET_K * 2.025)
    for i, pose in enumerate(SCANNET_POSES):
        write_png(root / "color" / f"{i}.jpg", color)
        write_png(root / "depth" / f"{i}.png", depth)
        write_matrix(root / "pose" / f"{i}.txt",
                     np.full((4, 4), -np.inf) if i in lost else pose)
    return root


def test_scannet_frames_intrinsics_and_poses(tmp_path):
    root = make_scannet(tmp_path / "scene0000_00")
    src = ScanNetSource(ScanNetConfig(path=str(root)))
    K = src.intrinsics
    assert (K.width, K.height) == (640, 480)
    assert (K.fx, K.fy, K.cx, K.cy) == (577.590698, 578.729797, 318.905426, 242.683609)
    assert src.skipped_frames == 1 and src.skipped_frame_numbers == [2]
    assert len(src) == 4 and src.frame_ids == [0, 1, 3, 4]
    f = src.frame(2)  # ScanNet frame 3
    assert f.index == 2 and f.source.endswith("3.jpg")
    assert np.allclose(f.pose, SCANNET_POSES[3], atol=1e-6)
    assert f.rgb.shape == (480, 640, 3)  # resized from 1296x968
    assert tuple(f.rgb[240, 100]) == pytest.approx((255, 0, 0), abs=8)  # RGB order
    assert tuple(f.rgb[240, 540]) == pytest.approx((0, 0, 255), abs=8)
    assert np.allclose(f.depth, 2.0)
    centre = backproject(f.depth, K, f.pose)[240 * 640 + 320]
    ray = np.array([(320 - K.cx) / K.fx, (240 - K.cy) / K.fy, 1.0]) * 2.0
    assert np.allclose(centre, f.pose[:3, :3] @ ray + f.pose[:3, 3])
    check_dataset(src)
    src = ScanNetSource(ScanNetConfig(path=str(root), depth_scale=4000.0, stride=2))
    assert src.frame_ids == [0, 3] and np.allclose(src.frame(0).depth, 0.5)
    assert np.allclose(src.poses[1], SCANNET_POSES[3], atol=1e-6)


def test_scannet_nan_pose_skipped_and_frame_errors_name_the_number(tmp_path):
    root = make_scannet(tmp_path / "s", lost=(0, 3))
    nan = SCANNET_POSES[1].copy()
    nan[0, 3] = np.nan
    write_matrix(root / "pose" / "1.txt", nan)
    src = ScanNetSource(ScanNetConfig(path=str(root)))
    assert src.frame_ids == [2, 4] and src.skipped_frames == 3
    (root / "depth" / "4.png").write_bytes(b"not a png")
    raises_input(lambda: src.frame(1), "4.png", "frame 4", "unreadable")
    for i in (2, 4):
        write_matrix(root / "pose" / f"{i}.txt", np.full((4, 4), -np.inf))
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "pose", "all 5")


def test_scannet_bad_pose_files(tmp_path):
    root = make_scannet(tmp_path / "s")
    lines = (root / "pose" / "1.txt").read_text().splitlines()
    (root / "pose" / "1.txt").write_text("\n".join([lines[0], "1 2 3"] + lines[2:]) + "\n")
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "1.txt", "line 2",
                 "3 numbers")
    (root / "pose" / "1.txt").write_text("\n".join(lines[:3]) + "\n")
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "1.txt", "3 lines")
    (root / "pose" / "1.txt").write_text("\n".join([lines[0], "1 x 3 4"] + lines[2:]) + "\n")
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "1.txt", "line 2")
    scaled = SCANNET_POSES[1].copy()
    scaled[:3, :3] *= 1.1
    write_matrix(root / "pose" / "1.txt", scaled)
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "1.txt", "rigid")
    (root / "pose" / "1.txt").unlink()
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "1.txt", "missing")
    (root / "intrinsic" / "intrinsic_depth.txt").write_text("577 0 318\n0 578 242\n0 0 1\n")
    raises_input(lambda: ScanNetSource(ScanNetConfig(path=str(root))), "intrinsic_depth.txt",
                 "3 lines", "expected 4")


# --- TUM RGB-D ------------------------------------------------------------------------

T0, DT = 1305031102.0, 1.0 / 30.0
N_TUM = 7
TUM_DEPTH_M = 1.5


def tum_pose(t: float) -> np.ndarray:
    """The synthetic camera path: linear translation, constant-rate yaw (slerp-exact)."""
    s = t - T0
    return look_pose([0.3 * s, -0.2 * s, 1.4], 0.8 * s)


def pose_line(t: float) -> str:
    T = tum_pose(t)
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    return f"{t:.6f} {T[0, 3]:.9f} {T[1, 3]:.9f} {T[2, 3]:.9f} {x:.9f} {y:.9f} {z:.9f} {w:.9f}\n"


def make_tum(root: Path) -> tuple[Path, np.ndarray]:
    """7 colour frames at 30 Hz. Depth 4 ms later, except frame 3 (25 ms: no partner);
    ground truth at 100 Hz, missing around frame 5, ending 5 ms before frame 6."""
    rgb_t = T0 + DT * np.arange(N_TUM)
    depth_t = rgb_t + 0.004
    depth_t[3] = rgb_t[3] + 0.025
    rgb = np.zeros((480, 640, 3), np.uint8)
    rgb[:] = (0, 255, 0)
    depth = np.full((480, 640), int(TUM_DEPTH_M * 5000), np.uint16)
    head = "# color images\n# file: 'synthetic.bag'\n# timestamp filename\n"
    rgb_lines, depth_lines = [head], [head.replace("color", "depth")]
    for t, td in zip(rgb_t, depth_t):
        write_png(root / "rgb" / f"{t:.6f}.png", rgb)
        write_png(root / "depth" / f"{td:.6f}.png", depth)
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png\n")
        depth_lines.append(f"{td:.6f} depth/{td:.6f}.png\n")
    (root / "rgb.txt").write_text("".join(rgb_lines))
    (root / "depth.txt").write_text("".join(depth_lines))
    gt_t = np.arange(T0 - 0.1, rgb_t[6] - 0.004, 0.01)
    gt_t = gt_t[np.abs(gt_t - rgb_t[5]) > 0.022]  # a motion-capture dropout at frame 5
    gt_t = np.append(gt_t, rgb_t[6] - 0.005)  # the last sample, 5 ms before frame 6
    (root / "groundtruth.txt").write_text(
        "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n"
        + "".join(pose_line(t) for t in gt_t))
    return root, rgb_t


def test_tum_association_interpolation_and_intrinsics(tmp_path):
    root, rgb_t = make_tum(tmp_path / "rgbd_dataset_freiburg2_synthetic")
    src = TUMSource(TUMConfig(path=str(root)))
    assert src.camera_preset == "freiburg2"
    assert src.intrinsics == Intrinsics(640, 480, 520.9, 521.0, 325.1, 249.7)
    assert src.depth_scale == 5000.0
    assert src.skip_reasons == {"no_depth": 1, "no_pose": 1} and src.skipped_frames == 2
    kept = [0, 1, 2, 4, 6]
    assert len(src) == 5 and np.allclose(src.timestamps, rgb_t[kept])
    for i, k in enumerate(kept[:4]):  # interpolated between samples 10 ms apart: exact
        f = src.frame(i)
        assert np.allclose(f.pose, tum_pose(rgb_t[k]), atol=1e-6)
        assert f.source.endswith(f"{rgb_t[k]:.6f}.png")
    last = src.frame(4)  # only the sample before it is near: that one, not extrapolated
    assert np.allclose(last.pose, tum_pose(rgb_t[6] - 0.005), atol=1e-6)
    assert not np.allclose(last.pose, tum_pose(rgb_t[6]), atol=1e-4)
    assert np.allclose(last.depth, TUM_DEPTH_M) and tuple(last.rgb[0, 0]) == (0, 255, 0)
    check_dataset(src)

    nearest = TUMSource(TUMConfig(path=str(root), interpolate=False, camera="freiburg1"))
    assert nearest.intrinsics.fx == 517.3 and nearest.intrinsics.cy == 255.3
    gt_times = np.array([float(ln.split()[0]) for ln in
                         (root / "groundtruth.txt").read_text().splitlines()[2:]])
    t1 = gt_times[np.argmin(np.abs(gt_times - rgb_t[1]))]
    assert np.allclose(nearest.frame(1).pose, tum_pose(t1), atol=1e-6)
    assert not np.allclose(nearest.frame(1).pose, tum_pose(rgb_t[1]), atol=1e-4)
    assert TUMSource(TUMConfig(path=str(root), camera="default", fx=600.0)).intrinsics == \
        Intrinsics(640, 480, 600.0, 525.0, 319.5, 239.5)
    wide = TUMSource(TUMConfig(path=str(root), max_difference=0.03))
    assert wide.skip_reasons["no_depth"] == 0  # frame 3's depth, 25 ms away, now pairs
    with pytest.raises(ConfigError, match="dataset.camera"):
        TUMSource(TUMConfig(path=str(root), camera="freiburg4"))


def test_associate_is_greedy_closest_first():
    a = np.array([0.0, 0.033, 0.066])
    b = np.array([0.004, 0.058, 0.070])  # 0.058 is closer to 0.066 than to 0.033 (25 ms)
    assert associate(a, b, 0.02) == [(0, 0), (2, 2)]  # 0.070 wins 0.066 (4 ms), 0.033 none
    assert associate(a, b, 0.03) == [(0, 0), (1, 1), (2, 2)]


@pytest.mark.parametrize("fname, line, bad, words", [
    ("groundtruth.txt", 4, "1305031102.0 1 2 3 0 0 0", ["7 numbers"]),
    ("groundtruth.txt", 5, "1305031102.1 1 2 3 0 0 0 0", ["zero quaternion"]),
    ("groundtruth.txt", 3, "1305031102.2 1 2 3 0 0 0 one", ["not all numbers"]),
    ("rgb.txt", 5, "1305031102.0 rgb/a.png extra", ["3 fields"]),
    ("depth.txt", 4, "12:00 depth/a.png", ["not all numbers"]),
])
def test_tum_bad_lines_name_file_and_line(tmp_path, fname, line, bad, words):
    root, _ = make_tum(tmp_path / "tum")
    lines = (root / fname).read_text().splitlines()
    lines[line - 1] = bad
    (root / fname).write_text("\n".join(lines) + "\n")
    raises_input(lambda: TUMSource(TUMConfig(path=str(root))), fname, f"line {line}", *words)


def test_tum_repeated_timestamp_and_missing_files(tmp_path):
    root, _ = make_tum(tmp_path / "tum")
    lines = (root / "groundtruth.txt").read_text().splitlines()
    lines.insert(5, lines[4])
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    raises_input(lambda: TUMSource(TUMConfig(path=str(root))), "groundtruth.txt",
                 "lines 5 and 6", "same timestamp")
    (root / "groundtruth.txt").unlink()
    raises_input(lambda: TUMSource(TUMConfig(path=str(root))), "groundtruth.txt", "missing")
    root, _ = make_tum(tmp_path / "tum2")
    src = TUMSource(TUMConfig(path=str(root)))  # lazy: construction reads no image
    depth = src.paths(1).depth
    depth.unlink()
    raises_input(lambda: src.frame(1), depth.name, "frame 1", "missing")
    (root / "rgb.txt").write_text("# only comments\n")
    raises_input(lambda: TUMSource(TUMConfig(path=str(root))), "rgb.txt", "no entries")


# --- MultiScan annotations ------------------------------------------------------------


@pytest.fixture(scope="module")
def multiscan_file() -> Path:
    return data_dir("multiscan_sample") / "scene_00000_00.annotations.json"


def test_multiscan_objects_parts_and_joints(multiscan_file):
    raw = json.loads(multiscan_file.read_text())
    graph = read_multiscan_annotation(multiscan_file)
    assert len(raw["objects"]) == 28 and len(raw["articulations"]) == 21  # the file's counts
    assert len(graph.objects) == len(raw["objects"])
    joints = {f"{o.id}:{p.id}": p.joint for o in graph.objects for p in o.parts if p.joint}
    assert set(joints) == set(raw["articulations"])
    for key, j in joints.items():
        a = raw["articulations"][key]
        assert np.linalg.norm(j.axis) == pytest.approx(1.0, abs=1e-12)
        assert np.allclose(j.axis, np.asarray(a["axis"]) / np.linalg.norm(a["axis"]))
        assert np.allclose(j.origin, a["origin"])
        assert j.type == {"rotation": "revolute", "translation": "prismatic"}[a["type"]]
        assert j.limits == pytest.approx((a["rangeMin"], a["rangeMax"]))
        assert j.state == a["state"]
    assert sum(j.type == "prismatic" for j in joints.values()) == 1  # the sliding door
    for o, r in zip(graph.objects, raw["objects"]):  # AABB of the box corners = file's
        assert np.allclose(o.aabb.min, r["obb"]["min"], atol=1e-9)
        assert np.allclose(o.aabb.max, r["obb"]["max"], atol=1e-9)
        assert o.mass_kg == 0.0 and all(p.material.name == "unknown" for p in o.parts)
    cab = graph.object("wall_cabinet.1")
    assert cab.label == "wall_cabinet" and len(cab.parts) == 16
    assert cab.parts[-1].id == "wall_cabinet.1" and cab.parts[-1].joint is None  # the body
    assert graph.provenance["object_types"]["bag.1"] == "movable"
    sem = read_multiscan_annotation(multiscan_file, semantic_labels=True)
    assert sem.object("wall_cabinet.1").label == "cabinet"
    assert sem.object("sliding_door.1").label == "door"


def test_multiscan_graph_saves_and_loads(tmp_path, multiscan_file):
    from physgraph_core.scene_io import load_graph, save_graph

    graph = read_multiscan_annotation(multiscan_file)
    back = load_graph(save_graph(graph, tmp_path / "gt.json"))
    assert [o.id for o in back.objects] == [o.id for o in graph.objects]
    j = back.object("sliding_door.1").parts[0].joint
    assert j is not None and j.type == "prismatic"


def _edited(tmp_path: Path, src: Path, edit) -> Path:
    doc = json.loads(src.read_text())
    edit(doc)
    out = tmp_path / src.name
    out.write_text(json.dumps(doc))
    return out


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["articulations"]["wall_cabinet.1:door.3"].__setitem__("axis", [0, 0, 0]),
     ['articulations["wall_cabinet.1:door.3"].axis', "zero length"]),
    (lambda d: d["articulations"]["door.1:door.1"].__setitem__("axis", [0, 1]),
     ['articulations["door.1:door.1"].axis', "3 numbers"]),
    (lambda d: d["articulations"]["door.1:door.1"].__setitem__("type", "hinge"),
     ['articulations["door.1:door.1"].type', "hinge"]),
    (lambda d: d["articulations"]["door.1:door.1"].pop("rangeMax"),
     ['articulations["door.1:door.1"].rangeMax', "missing"]),
    (lambda d: d["articulations"].__setitem__("door.1:door.9", {}),
     ['articulations["door.1:door.9"]', "does not list"]),
    (lambda d: d["objects"][3]["obb"].__setitem__("centroid", [0, "1", 2]),
     ["objects[3].obb.centroid[1]"]),
    (lambda d: d["objects"][0].pop("obb"), ["objects[0].obb", "missing"]),
], ids=["zero-axis", "short-axis", "type", "no-range", "unknown-part", "centroid", "no-obb"])
def test_multiscan_malformed_entries_name_file_and_json_path(tmp_path, multiscan_file, edit,
                                                             words):
    bad = _edited(tmp_path, multiscan_file, edit)
    raises_input(lambda: read_multiscan_annotation(bad), str(bad), *words)


# --- registry -------------------------------------------------------------------------


def test_registry_has_the_new_readers(tmp_path):
    reg = Registry()
    datasets.physgraph_register(registry=reg)
    assert {"scannet", "tum", "redwood", "scene", "replica"} <= set(reg.names("dataset"))
    src = reg.create("dataset", {"name": "scannet", "path": str(make_scannet(tmp_path / "s")),
                                 "max_frames": 2})
    assert isinstance(src, ScanNetSource) and src.frame_ids == [0, 1]
    root, _ = make_tum(tmp_path / "tum")
    src = reg.create("dataset", {"name": "tum", "path": str(root), "camera": "freiburg3"})
    assert isinstance(src, TUMSource) and src.intrinsics.fx == 535.4
    with pytest.raises(ConfigError, match="path"):
        reg.create("dataset", {"name": "redwood"})
