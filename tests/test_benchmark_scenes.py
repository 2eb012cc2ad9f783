"""Benchmark scenes: composition, rendering with ground truth, suites (issue 3)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from physgraph_core.cli.main import main as cli
from physgraph_core.errors import InputError
from physgraph_core.geometry import backproject
from physgraph_core.point_sets import load_points
from physgraph_core.scene_io import load_graph
from physgraph_bench.synth import furniture
from physgraph_bench.synth.compose import AssetEntry, ComposeOptions, compose_scene
from physgraph_bench.synth.render import render_frame
from physgraph_bench.synth.writer import write_scene

SMALL = ComposeOptions(frames=8, width=240, height=180)


def _entries() -> list[AssetEntry]:
    return [AssetEntry("cabinet", furniture.make_cabinet, "wall"),
            AssetEntry("table", furniture.make_table, "floor"),
            AssetEntry("mug", furniture.make_mug, "surface"),
            AssetEntry("box", furniture.make_box, "surface")]


HABITAT = ("habitat_articulated/fridge/fridge.urdf",
           "habitat_articulated/kitchen_counter/kitchen_counter.urdf")


@pytest.fixture(scope="module", params=["procedural", "habitat"])
def spec(request):
    """A composed scene with every joint half-open: procedural furniture only, or with
    the real habitat URDF assets (fridge doors, counter drawers) placed in it."""
    options = ComposeOptions(frames=8, width=240, height=180, half_open_probability=1.0)
    if request.param == "procedural":
        return compose_scene(7, _entries(), options)
    from physgraph_bench.synth.catalog import asset_entries

    root = Path(os.environ["PHYSGRAPH_DATA"])
    if not (root / HABITAT[0]).is_file():
        pytest.skip(f"shared data folder {root} absent")
    entries, names = asset_entries([root / p for p in HABITAT], procedural=False)
    return compose_scene(7, entries + _entries()[1:], options, required=names)


def _raycaster(meshes) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        t = o3d.t.geometry.TriangleMesh()
        t.vertex.positions = o3d.core.Tensor(np.asarray(m.vertices, np.float32))
        t.triangle.indices = o3d.core.Tensor(np.asarray(m.faces, np.int32))
        scene.add_triangles(t)
    return scene


def test_depth_backprojects_onto_each_parts_mesh(spec) -> None:
    """Pixels labelled part p back-project onto part p's posed mesh (sub-millimetre
    median), and onto the wrong part they do not: the ids and depth agree."""
    meshes: dict[int, list] = {}
    for obj in spec.objects:
        for mesh, _, pid in obj.world_meshes():
            meshes.setdefault(pid, []).append(mesh)
    checked = 0
    for pose in spec.poses[::3]:
        _, depth, _, part = render_frame(spec, pose)
        for pid in np.unique(part[part > 0])[:6]:
            mask = part == pid
            if mask.sum() < 30:
                continue
            pts = backproject(depth, spec.intrinsics, pose, mask=mask).astype(np.float32)
            d = _raycaster(meshes[int(pid)]).compute_distance(o3d.core.Tensor(pts)).numpy()
            assert np.median(d) < 0.005, f"part {pid}: median {np.median(d):.4f} m"
            assert np.median(d) < 0.001
            other = next(p for p in meshes if p // 100 != pid // 100)
            far = _raycaster(meshes[other]).compute_distance(o3d.core.Tensor(pts)).numpy()
            assert np.median(far) > 0.05
            checked += 1
    assert checked >= 5


def test_gt_joints_equal_asset_joints_after_placement(spec) -> None:
    gt = spec.ground_truth()
    n = 0
    for obj in spec.objects:
        node = gt.object(str(obj.id))
        by_id = {p.id: p for p in node.parts}
        for k in obj.asset.articulated():
            raw = obj.asset.parts[k].joint
            parent = obj.asset.parts[k].attached_to
            tf = obj.transform if parent is None else (
                obj.transform @ obj.asset.part_motions(obj.states)[parent])
            axis = tf[:3, :3] @ raw.axis
            origin = tf[:3, :3] @ raw.origin + tf[:3, 3]
            j = by_id[str(obj.part_ids[k])].joint
            assert j is not None and j.type == raw.type
            assert np.allclose(j.axis, axis / np.linalg.norm(axis), atol=1e-9)
            assert np.allclose(j.origin, origin, atol=1e-9)
            assert j.limits == raw.limits and j.state == obj.states.get(k, 0.0)
            n += 1
    assert n >= 2


def test_half_open_parts_are_rendered_open(spec) -> None:
    """A half-open drawer's posed mesh is displaced along its world axis by its state."""
    for obj in spec.objects:
        for k in obj.asset.articulated():
            part = obj.asset.parts[k]
            if part.label != "drawer":
                continue
            state = obj.states[k]
            assert state > 0
            closed = np.concatenate([m.vertices for m in part.meshes]).mean(axis=0)
            parent = np.eye(4) if part.attached_to is None else \
                obj.asset.part_motions(obj.states)[part.attached_to]
            tf = obj.transform @ parent
            closed_w = tf[:3, :3] @ closed + tf[:3, 3]
            posed = np.concatenate([m.vertices for m, _, pid in obj.world_meshes()
                                    if pid == obj.part_ids[k]]).mean(axis=0)
            axis = obj.world_joint(k).axis
            assert np.allclose(posed - closed_w, axis * state, atol=1e-9)
            return
    pytest.fail("no drawer in the composed scene")


def test_small_objects_rest_on_their_support(spec) -> None:
    gt = spec.ground_truth()
    assert gt.edges, "the composer placed nothing on anything"
    for e in gt.edges:
        top = spec.object(int(e.source))
        support = spec.object(int(e.target))
        bottom = top.aabb().min[2]
        centre = top.aabb().center
        scene = _raycaster([m for m, _, _ in support.world_meshes()])
        ray = np.array([[centre[0], centre[1], bottom + 0.02, 0, 0, -1]], np.float32)
        t = scene.cast_rays(o3d.core.Tensor(ray))["t_hit"].numpy()[0]
        assert e.relation in ("on", "in")
        assert abs((bottom + 0.02 - t) - bottom) < 0.002


def test_same_seed_same_bytes_and_other_seed_differs(tmp_path: Path) -> None:
    def digest(folder: Path) -> str:
        h = hashlib.sha256()
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                h.update(str(f.relative_to(folder)).encode())
                h.update(f.read_bytes())
        return h.hexdigest()

    a = write_scene(compose_scene(3, _entries(), SMALL), tmp_path / "a", progress=False)
    b = write_scene(compose_scene(3, _entries(), SMALL), tmp_path / "b", progress=False)
    c = write_scene(compose_scene(4, _entries(), SMALL), tmp_path / "c", progress=False)
    assert digest(a) == digest(b)
    assert digest(a) != digest(c)


def test_gt_files_agree_with_each_other(tmp_path: Path) -> None:
    out = write_scene(compose_scene(5, _entries(), SMALL), tmp_path / "s", progress=False)
    gt = load_graph(out / "gt" / "scene_graph.json")
    pts = load_points(out / "gt" / "points.npz")
    part_ids = {p.id for o in gt.objects for p in o.parts}
    assert set(pts.objects) == {o.id for o in gt.objects}  # every object is seen
    assert set(pts.parts) <= part_ids
    for o in gt.objects:  # visible points lie inside the object's AABB
        assert o.aabb.contains(pts.objects[o.id], margin=0.01).all()
    queries = json.loads((out / "gt" / "affordances.json").read_text())["queries"]
    assert queries and all(set(q["part_ids"]) <= part_ids for q in queries)
    assert any(q["query"].startswith("open the") for q in queries)


def test_unknown_required_asset_is_named() -> None:
    with pytest.raises(InputError, match="sofa"):
        compose_scene(0, _entries(), SMALL, required=["sofa"])


def test_bench_data_ci_suite_writes_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "ci"
    assert cli(["bench-data", "--suite", "ci", "--out", str(out)]) == 0
    manifest = json.loads((out / "suite.json").read_text())
    assert len(manifest["scenes"]) == 3
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    stamps = {}
    for scene in manifest["scenes"]:
        folder = out / scene["name"]
        src = SceneFolderSource(SceneFolderConfig(path=str(folder)))
        assert len(src) == scene["frames"] and src.ground_truth() is not None
        stamps[scene["name"]] = (folder / "scene.json").stat().st_mtime_ns
        gt = src.ground_truth()
        sources = gt.provenance["asset_sources"]
        assert set(scene["required"]) <= set(sources.values())  # every required asset is in
        for oid, name in sources.items():  # the habitat fridge keeps its URDF link masses
            if name == "fridge.urdf":
                assert gt.object(oid).mass_kg == pytest.approx(70.0 + 8.0 + 6.0)
    assert cli(["bench-data", "--suite", "ci", "--out", str(out)]) == 0
    for name, stamp in stamps.items():  # resumed: finished scenes are not rewritten
        assert (out / name / "scene.json").stat().st_mtime_ns == stamp


def test_make_scene_cli(tmp_path: Path) -> None:
    out = tmp_path / "one"
    assert cli(["make-scene", "--seed", "11", "--out", str(out), "--frames", "4",
                "--size", "160x120"]) == 0
    meta = json.loads((out / "scene.json").read_text())
    assert meta["frames"] == 4 and meta["intrinsics"]["width"] == 160
    recipe = json.loads((out / "gt" / "recipe.json").read_text())
    assert recipe["seed"] == 11


def test_make_scene_never_replaces_a_users_folder_or_file(tmp_path: Path, capsys) -> None:
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "thesis.txt").write_text("precious")
    args = ["make-scene", "--seed", "1", "--frames", "2", "--size", "64x48", "--out"]
    assert cli([*args, str(mine)]) == 2
    err = capsys.readouterr().err
    assert str(mine) in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert (mine / "thesis.txt").read_text() == "precious"
    a_file = tmp_path / "notes.txt"
    a_file.write_text("keep")
    assert cli([*args, str(a_file)]) == 2 and a_file.read_text() == "keep"
    # a scene folder is rewritten as before; --force replaces anything
    scene = tmp_path / "scene"
    assert cli([*args, str(scene)]) == 0 and cli([*args, str(scene)]) == 0
    assert cli([*args, str(mine), "--force"]) == 0
    assert not (mine / "thesis.txt").exists() and (mine / "scene.json").is_file()


def test_bench_data_refuses_a_folder_no_suite_wrote(tmp_path: Path, capsys) -> None:
    from physgraph_bench.synth.suites import check_suite_folder

    out = tmp_path / "suites"
    (out / "ci_000").mkdir(parents=True)  # a folder by a suite's scene name, not a scene
    (out / "ci_000" / "mine.txt").write_text("x")
    assert cli(["bench-data", "--suite", "ci", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "ci_000" in err and "--force" in err
    assert (out / "ci_000" / "mine.txt").is_file()
    (out / "ci_000" / "mine.txt").unlink()
    (out / "ci_000").rmdir()
    (out / "suite.json").write_text("{}")
    (out / ".ci_001.abc.partial").mkdir()  # an interrupted write's leftover is fine
    check_suite_folder(out)


def test_ground_truth_fed_back_scores_perfectly(tmp_path: Path) -> None:
    """The whole chain on a generated scene: GT graph, GT points and GT answers written as
    a run directory give perfect figures in every section of ``physgraph eval``."""
    import shutil

    from physgraph_bench.synth.catalog import procedural_entries

    scene = write_scene(compose_scene(9, procedural_entries(), SMALL), tmp_path / "scene",
                        progress=False)
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(scene / "gt" / "scene_graph.json", run / "scene_graph.json")
    shutil.copy(scene / "gt" / "points.npz", run / "geometry.npz")
    queries = json.loads((scene / "gt" / "affordances.json").read_text())["queries"]
    assert len(queries) >= 2
    (run / "affordances.json").write_text(json.dumps({"answers": [
        {"query_id": q["id"], "query": q["query"], "part_ids": q["part_ids"]} for q in queries]}))
    assert cli(["eval", str(run), "--gt", str(scene)]) == 0
    m = json.loads((run / "metrics.json").read_text())
    assert m["objects"]["n_matched"] == m["objects"]["n_gt"] > 0
    assert m["segmentation"]["miou"] == pytest.approx(1.0)
    assert m["segmentation"]["instance_mean_iou"] == pytest.approx(1.0)
    assert m["mass"]["mnre"] == pytest.approx(1.0) and m["mass"]["alde"] == pytest.approx(0.0)
    assert m["articulation"]["joint_type_accuracy"] == 1.0
    assert m["articulation"]["orientation_error_deg"] == pytest.approx(0.0, abs=1e-6)
    assert m["affordance"]["success_rate"] == 1.0
    # A wrong answer (another query's parts) is scored as a failure.
    answers = json.loads((run / "affordances.json").read_text())
    a = answers["answers"]
    a[0]["part_ids"], a[1]["part_ids"] = a[1]["part_ids"], a[0]["part_ids"]
    (run / "affordances.json").write_text(json.dumps(answers))
    assert cli(["eval", str(run), "--gt", str(scene)]) == 0
    assert json.loads((run / "metrics.json").read_text())["affordance"]["success_rate"] < 1.0


def test_position_words_name_a_drawer_stack_from_the_top() -> None:
    from physgraph_bench.synth.queries import position_words
    from physgraph_bench.synth.scene import PlacedObject

    asset = furniture.make_drawer_cabinet(np.random.default_rng(3))
    obj = PlacedObject(1, asset, np.eye(4))
    drawers = [k for k, p in enumerate(asset.parts) if p.label == "drawer"]
    words = position_words(obj, drawers)
    assert len(drawers) >= 3 and set(words) == set(drawers)
    z = {k: np.concatenate([m.vertices for m in asset.parts[k].meshes])[:, 2].mean()
         for k in drawers}
    assert words[max(z, key=z.get)] == "top" and words[min(z, key=z.get)] == "bottom"
    assert len(set(words.values())) == len(drawers)


def test_missing_mesh_in_an_asset_file_is_a_clear_cli_error(tmp_path: Path, capsys) -> None:
    urdf = tmp_path / "bad.urdf"
    urdf.write_text('<robot name="bad">\n  <link name="body">\n    <visual><geometry>\n'
                    '      <mesh filename="nowhere.glb"/>\n    </geometry></visual>\n'
                    '  </link>\n</robot>\n')
    out = tmp_path / "scene"
    assert cli(["make-scene", "--seed", "0", "--out", str(out), "--frames", "2",
                "--assets", str(urdf)]) == 2
    err = capsys.readouterr().err
    assert "bad.urdf" in err and "nowhere.glb" in err and "line" in err
    assert not out.exists()
