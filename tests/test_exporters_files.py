"""The ``ply`` and ``glb`` exporters, read back with trimesh as a viewer would."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")

from physgraph_core.registry import load_registry  # noqa: E402
from physgraph_core.testing.synthetic import synthetic_graph  # noqa: E402
from physgraph_core.types import Gaussians, SceneGraph  # noqa: E402
from physgraph_plugins.exporters.colors import rgba8  # noqa: E402
from physgraph_plugins.exporters.ply_export import SH_C0  # noqa: E402


def _export(name: str, graph: SceneGraph, out: Path) -> list[Path]:
    return load_registry().create("exporter", {"name": name}).export(graph, out)


def _gaussians(n: int, seed: int = 0) -> Gaussians:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3, 3))
    cov = (a @ a.transpose(0, 2, 1) * 1e-4 + np.eye(3) * 1e-6).astype(np.float32)
    return Gaussians(rng.uniform(-1, 1, (n, 3)).astype(np.float32), cov,
                     rng.uniform(0.05, 0.95, n).astype(np.float32),
                     rng.uniform(0, 1, (n, 3)).astype(np.float32), np.zeros((n, 4), np.float32))


def _vertex_table(path: Path) -> np.ndarray:
    return trimesh.load(path, process=False).metadata["_ply_raw"]["vertex"]["data"]


def test_points_ply_has_every_part_point_with_its_indices_and_colour(tmp_path: Path) -> None:
    graph = synthetic_graph()
    written = _export("ply", graph, tmp_path)
    assert {p.name for p in written} == {"points.ply", "index.json"}  # no map, no splats
    table = _vertex_table(tmp_path / "ply" / "points.ply")
    index = json.loads((tmp_path / "ply" / "index.json").read_text())
    parts = [(o, p) for o in graph.objects for p in o.parts if p.points is not None]
    assert len(table) == sum(len(p.points) for _, p in parts)
    assert [e["id"] for e in index["parts"]] == [p.id for _, p in parts]
    for k, (obj, part) in enumerate(parts):
        rows = table[table["part"] == k]
        assert len(rows) == len(part.points)
        np.testing.assert_allclose(np.stack([rows["x"], rows["y"], rows["z"]], 1),
                                   part.points, atol=1e-6)
        assert {tuple(c) for c in np.stack([rows["red"], rows["green"], rows["blue"],
                                            rows["alpha"]], 1)} == {rgba8(k)}
        assert index["objects"][int(rows["object"][0])]["id"] == obj.id
        assert index["materials"][int(rows["material"][0])]["name"] == part.material.name


def test_gaussians_ply_is_the_3dgs_layout_and_round_trips(tmp_path: Path) -> None:
    graph = synthetic_graph()
    g = _gaussians(25)
    graph.objects[1].gaussians = g
    _export("ply", graph, tmp_path)
    t = _vertex_table(tmp_path / "ply" / "gaussians.ply")
    assert set(t.dtype.names) >= {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1",
                                  "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
                                  "rot_0", "rot_1", "rot_2", "rot_3", "object"}
    assert len(t) == 25 and set(t["object"]) == {1}
    np.testing.assert_allclose(np.stack([t["x"], t["y"], t["z"]], 1), g.means, atol=1e-6)
    colors = 0.5 + SH_C0 * np.stack([t[f"f_dc_{i}"] for i in range(3)], 1)
    np.testing.assert_allclose(colors, g.colors, atol=1e-5)
    np.testing.assert_allclose(1 / (1 + np.exp(-t["opacity"])), g.opacities, atol=1e-5)
    # covariance = R diag(exp(scale))^2 R^T, R from the w-first quaternion: what 3DGS reads
    from scipy.spatial.transform import Rotation

    quat = np.stack([t["rot_1"], t["rot_2"], t["rot_3"], t["rot_0"]], 1)  # to x, y, z, w
    rot = Rotation.from_quat(quat).as_matrix()
    s = np.exp(np.stack([t[f"scale_{i}"] for i in range(3)], 1))
    cov = rot @ (s[:, :, None] ** 2 * np.eye(3)) @ rot.transpose(0, 2, 1)
    np.testing.assert_allclose(cov, g.covariances, rtol=1e-3, atol=1e-9)


def test_glb_has_one_coloured_node_per_part(tmp_path: Path) -> None:
    graph = synthetic_graph()
    _export("glb", graph, tmp_path)
    scene = trimesh.load(tmp_path / "glb" / "scene.glb")
    names = [f"{o.id}/{p.id}" for o in graph.objects for p in o.parts]
    assert sorted(scene.geometry) == sorted(names)
    for k, name in enumerate(names):
        mesh = scene.geometry[name]
        assert len(mesh.faces) > 0
        colors = np.unique(np.asarray(mesh.visual.face_colors), axis=0)
        assert [tuple(c) for c in colors] == [rgba8(k)]
    index = json.loads((tmp_path / "glb" / "index.json").read_text())["nodes"]
    assert [n["node"] for n in index] == names
    assert index[1]["part_label"] == "door" and index[1]["material"] == "wood"


def test_an_empty_graph_writes_only_the_indices(tmp_path: Path) -> None:
    assert [p.name for p in _export("ply", SceneGraph(), tmp_path)] == ["index.json"]
    assert [p.name for p in _export("glb", SceneGraph(), tmp_path)] == ["index.json"]
    assert json.loads((tmp_path / "glb" / "index.json").read_text()) == {"nodes": []}


# --- rerun ------------------------------------------------------------------------------------


def _rrd_rows(path: Path) -> dict[str, dict[str, int]]:
    """Entity path -> {column: number of values} over the whole recording, read back with
    rerun's own reader (no viewer)."""
    chunk = pytest.importorskip("rerun.chunk")
    out: dict[str, dict[str, int]] = {}
    for c in chunk.RrdReader(path).stream().to_chunks():
        batch = c.to_record_batch()
        cols = out.setdefault(c.entity_path, {})
        for name in batch.schema.names:
            if ":" in name:
                column = batch.column(name)
                n = sum(len(v) if v is not None else 0 for v in column.to_pylist())
                cols[name] = cols.get(name, 0) + n
    return out


def test_rerun_recording_reads_back_with_every_part_joint_and_relation(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    graph = synthetic_graph()
    (rrd,) = _export("rerun", graph, tmp_path)
    rows = _rrd_rows(rrd)
    for obj in graph.objects:
        assert rows[f"/world/objects/{obj.id}/box"]["Boxes3D:half_sizes"] == 1
        for part in obj.parts:
            path = f"/world/objects/{obj.id}/parts/{part.id}"
            if part.points is None:
                assert path not in rows
            else:
                assert rows[path]["Points3D:positions"] == len(part.points)
    joints = [p for o in graph.objects for p in o.parts if p.joint is not None]
    assert {k for k in rows if k.startswith("/world/joints/")} == {
        f"/world/joints/{p.id}" for p in joints}
    assert rows["/graph"]["GraphNodes:node_ids"] == len(graph.objects)
    assert rows["/graph"]["GraphEdges:edges"] == len(graph.edges)
    assert not any(k.startswith("/world/camera") for k in rows)  # no scene named: no frames


def test_rerun_recording_of_a_run_has_its_frames_and_poses(small_scene: Path,
                                                          tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    graph = synthetic_graph()
    graph.provenance["config"] = {"dataset": {"name": "scene", "path": str(small_scene)}}
    # a run's detections.json: frames 0 and 2 are logged (stride 2), frame 1 is not
    det = {"label": "cabinet", "score": 0.9, "box": [10, 20, 60, 90]}
    (tmp_path / "detections.json").write_text(json.dumps({"frames": [
        {"frame": 0, "detections": [{**det, "object": "0"}, {**det, "object": None}]},
        {"frame": 1, "detections": [{**det, "object": "0"}]},
        {"frame": 2, "detections": [{**det, "object": "2"}]}]}))
    load_registry().create("exporter", {"name": "rerun", "frame_stride": 2}).export(
        graph, tmp_path)
    rows = _rrd_rows(tmp_path / "rerun" / "scene.rrd")
    n = len(range(0, 6, 2))  # the 6-frame scene, every 2nd frame
    assert rows["/world/camera"]["Transform3D:translation"] == n
    assert rows["/world/camera"]["Pinhole:image_from_camera"] == n
    assert len([1 for k in rows["/world/camera/image"] if k.startswith("Image:")]) >= 1
    assert rows["/world/camera/depth"]["DepthImage:buffer"] == n
    boxes = rows["/world/camera/image/detections"]
    assert boxes["Boxes2D:half_sizes"] == 3 and boxes["Boxes2D:class_ids"] == 3
    chunk = pytest.importorskip("rerun.chunk")
    ids = [v for c in chunk.RrdReader(tmp_path / "rerun" / "scene.rrd").stream().to_chunks()
           if c.entity_path == "/world/camera/image/detections"
           for row in c.to_record_batch().column("Boxes2D:class_ids").to_pylist() for v in row]
    assert sorted(ids) == [0, 2, 65535]  # the objects they joined; none for a dropped one
