"""Tests of the synthetic scene generator, renderer and scene-folder writer."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from physgraph_core.errors import InputError

from physgraph_bench.synth import build_demo_scene, load_materials, render_frame, write_scene
from physgraph_bench.synth import materials as synth_materials
from physgraph_bench.synth import writer as synth_writer
from physgraph_core.types import AABB

SMALL = {"n_frames": 3, "width": 160, "height": 120}


@pytest.fixture(scope="module")
def small_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One small scene folder shared by the read-back tests."""
    out = tmp_path_factory.mktemp("synth") / "scene"
    write_scene(build_demo_scene(0), out, progress=False, **SMALL)
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_same_seed_gives_identical_bytes(tmp_path: Path, small_scene: Path) -> None:
    write_scene(build_demo_scene(0), tmp_path / "again", progress=False, **SMALL)
    write_scene(build_demo_scene(1), tmp_path / "other", progress=False, **SMALL)
    first = _files(small_scene)
    assert first == _files(tmp_path / "again")
    assert first["gt/scene_graph.json"] != _files(tmp_path / "other")["gt/scene_graph.json"]


def test_folder_layout_and_formats(small_scene: Path) -> None:
    meta = json.loads((small_scene / "scene.json").read_text())
    assert meta == {
        "format": "physgraph-scene", "version": 1,
        "intrinsics": {"width": 160, "height": 120, "fx": 131.25, "fy": 131.25,
                       "cx": 79.5, "cy": 59.5},
        "depth_scale": 1000.0, "up": [0.0, 0.0, 1.0], "frames": 3, "rgb_ext": ".png"}
    poses = np.loadtxt(small_scene / "poses.txt").reshape(-1, 4, 4)
    assert poses.shape == (3, 4, 4)
    for pose in poses:
        rot = pose[:3, :3]
        assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-6)
        assert np.isclose(np.linalg.det(rot), 1.0, atol=1e-6)
        assert rot[2, 1] < 0  # image y (down) points down in the z-up world
    for sub, dtype, ndim in (("rgb", np.uint8, 3), ("depth", np.uint16, 2),
                             ("gt/instances", np.uint16, 2), ("gt/parts", np.uint16, 2)):
        for i in range(3):
            img = cv2.imread(str(small_scene / sub / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert img is not None and img.dtype == dtype and img.ndim == ndim
            assert img.shape[:2] == (120, 160)


def _load_gt(root: Path) -> dict:
    return json.loads((root / "gt" / "scene_graph.json").read_text())


def _backproject(root: Path, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points, instance ids and part ids of all valid pixels of one written frame."""
    meta = json.loads((root / "scene.json").read_text())
    k = meta["intrinsics"]
    depth = cv2.imread(str(root / "depth" / f"{index:06d}.png"), cv2.IMREAD_UNCHANGED)
    inst = cv2.imread(str(root / "gt" / "instances" / f"{index:06d}.png"), cv2.IMREAD_UNCHANGED)
    part = cv2.imread(str(root / "gt" / "parts" / f"{index:06d}.png"), cv2.IMREAD_UNCHANGED)
    pose = np.loadtxt(root / "poses.txt")[index].reshape(4, 4)
    v, u = np.nonzero(depth)
    z = depth[v, u] / meta["depth_scale"]
    cam = np.stack([(u - k["cx"]) / k["fx"] * z, (v - k["cy"]) / k["fy"] * z, z], axis=1)
    return cam @ pose[:3, :3].T + pose[:3, 3], inst[v, u], part[v, u]


def test_part_visibility_counts_the_part_id_images(small_scene: Path) -> None:
    vis = json.loads((small_scene / "gt" / "part_visibility.json").read_text())
    assert vis["version"] == 1 and vis["image_px"] == 160 * 120
    frames: dict[str, int] = {}
    most: dict[str, int] = {}
    for i in range(3):
        part = cv2.imread(str(small_scene / "gt" / "parts" / f"{i:06d}.png"), cv2.IMREAD_UNCHANGED)
        ids, counts = np.unique(part[part > 0], return_counts=True)
        for pid, n in zip(ids.tolist(), counts.tolist()):
            frames[str(pid)] = frames.get(str(pid), 0) + 1
            most[str(pid)] = max(most.get(str(pid), 0), n)
    assert vis["parts"] == {k: {"frames": frames[k], "max_px": most[k]} for k in frames}
    assert len(frames) > 2


def test_depth_backprojects_into_gt_boxes(small_scene: Path) -> None:
    gt = _load_gt(small_scene)
    boxes = {int(o["id"]): AABB(np.array(o["aabb"]["min"]), np.array(o["aabb"]["max"]))
             for o in gt["objects"]}
    mug_id = next(int(o["id"]) for o in gt["objects"] if o["label"] == "mug")
    for i in range(3):
        pts, inst, _ = _backproject(small_scene, i)
        assert (inst == mug_id).sum() > 0, f"mug not visible in frame {i}"
        for oid, box in boxes.items():
            sel = inst == oid
            assert box.contains(pts[sel], margin=0.003).all(), (i, oid)


def test_part_ids_belong_to_their_objects(small_scene: Path) -> None:
    gt = _load_gt(small_scene)
    part_owner = {int(p["id"]): int(o["id"]) for o in gt["objects"] for p in o["parts"]}
    for i in range(3):
        _, inst, part = _backproject(small_scene, i)
        assert np.all((inst == 0) == (part == 0))
        for pid in np.unique(part[part > 0]):
            assert set(np.unique(inst[part == pid])) == {part_owner[int(pid)]}


def test_cabinet_joints() -> None:
    gt = build_demo_scene(3).ground_truth()
    cab = next(o for o in gt.objects if o.label == "cabinet")
    joints = [p for p in cab.parts if p.joint is not None]
    types = sorted(p.joint.type for p in joints)
    assert types == ["prismatic", "revolute"]
    assert sorted(p.label for p in cab.parts) == ["body", "door", "drawer", "handle", "handle"]
    for p in joints:
        assert np.isclose(np.linalg.norm(p.joint.axis), 1.0)
        assert p.joint.limits[0] == 0.0 and p.joint.limits[1] > 0.0
    out = next(p for p in joints if p.joint.type == "prismatic").joint.axis  # outward normal
    door = next(p for p in joints if p.joint.type == "revolute")
    assert abs(door.joint.axis[2]) > 0.99  # vertical hinge
    # A positive door angle must swing the door's far edge outwards (right-hand rule).
    spec = build_demo_scene(3)
    cab_obj = spec.object(int(cab.id))
    door_mesh = next(m for m, _, pid in cab_obj.world_meshes() if str(pid) == door.id)
    centre = door_mesh.vertices.mean(axis=0) - door.joint.origin
    a, th = door.joint.axis, 0.3
    rotated = (centre * np.cos(th) + np.cross(a, centre) * np.sin(th)
               + a * np.dot(a, centre) * (1 - np.cos(th)))
    assert np.dot(rotated - centre, out) > 0.01
    # Other objects are rigid; relations name the mug on the table.
    assert all(p.joint is None for o in gt.objects if o.label != "cabinet" for p in o.parts)
    ids = {o.label: o.id for o in gt.objects}
    assert any(e.source == ids["mug"] and e.target == ids["table"] and e.relation == "on"
               for e in gt.edges)


def test_masses_are_volume_times_density() -> None:
    spec = build_demo_scene(0)
    gt = {o.label: o for o in spec.ground_truth().objects}
    mug = spec.object(int(gt["mug"].id))
    assert mug.asset.parts[0].material == "ceramic"
    expected = sum(m.volume for m in mug.asset.parts[0].meshes) * 2400.0
    assert np.isclose(gt["mug"].mass_kg, expected)
    assert 0.2 < gt["mug"].mass_kg < 0.5
    assert 20.0 < gt["cabinet"].mass_kg < 60.0
    for obj in spec.objects:
        for part in obj.asset.parts:
            assert all(m.is_watertight for m in part.meshes)


def test_materials_read_from_csv_match_fallback(tmp_path: Path) -> None:
    from_csv = load_materials()
    if not (synth_materials.data_dir() / "materials_freecad").is_dir():
        pytest.skip(f"shared data folder {synth_materials.data_dir()} absent")
    fallback = load_materials(tmp_path)  # no CSV there: the embedded copy
    for name in ("wood", "steel", "plastic", "ceramic"):
        a, b = from_csv[name], fallback[name]
        assert (a.density_kg_m3, a.youngs_modulus_pa, a.poisson_ratio) == (
            b.density_kg_m3, b.youngs_modulus_pa, b.poisson_ratio)
        assert a.source
    assert from_csv["steel"].density_kg_m3 == 7900.0


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = synth_writer._write_frame

    def failing(root: Path, index: int, *args) -> None:  # type: ignore[no-untyped-def]
        if index == 1:
            raise RuntimeError("injected failure")
        real(root, index, *args)

    monkeypatch.setattr(synth_writer, "_write_frame", failing)
    out = tmp_path / "scene"
    with pytest.raises(RuntimeError, match="injected"):
        write_scene(build_demo_scene(0), out, progress=False, **SMALL)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    # An existing folder survives a failed (forced) overwrite untouched; unforced, a
    # folder that is not a scene is refused before anything is written.
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="not a PhysGraph scene.*--force"):
        write_scene(build_demo_scene(0), out, progress=False, **SMALL)
    with pytest.raises(RuntimeError):
        write_scene(build_demo_scene(0), out, progress=False, force=True, **SMALL)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["scene"]


def test_every_object_visible_in_most_frames() -> None:
    spec = build_demo_scene(0, n_frames=8, width=320, height=240)
    counts = {o.id: 0 for o in spec.objects}
    front = {pid: 0 for o in spec.objects if o.label == "cabinet"
             for p, pid in zip(o.asset.parts, o.part_ids) if p.joint is not None}
    for pose in spec.poses:
        rgb, depth, inst, part = render_frame(spec, pose)
        assert rgb.dtype == np.uint8 and depth.dtype == np.float32
        assert np.all((depth > 0) | (inst == 0))
        for oid in counts:
            counts[oid] += int((inst == oid).any())
        for pid in front:
            front[pid] += int((part == pid).sum() > 200)
    assert all(c >= 4 for c in counts.values()), counts
    assert all(c >= 6 for c in front.values()), front


def test_depth_noise_is_optional() -> None:
    spec = build_demo_scene(0, n_frames=1, width=80, height=60)
    clean = render_frame(spec, spec.poses[0])[1]
    noisy = render_frame(spec, spec.poses[0], depth_noise=0.002)[1]
    assert np.array_equal(clean, render_frame(spec, spec.poses[0])[1])
    assert np.array_equal(clean > 0, noisy > 0) and not np.array_equal(clean, noisy)
