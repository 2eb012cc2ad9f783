"""Tests of the json and mujoco exporters: files, escaping, and a scene that simulates.

The MuJoCo checks load the exported folder and actuate it: joints have the predicted
types and world axes, a slide moves its part along the axis by qpos, a hinge rotates its
part about the axis, and 200 steps under gravity stay finite.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import ModuleType

import mujoco
import numpy as np
import pytest
from omegaconf import OmegaConf

from physgraph_core.errors import ConfigError
from physgraph_core.registry import Registry
from physgraph_core.scene_io import graph_to_dict, load_graph
from physgraph_core.types import (
    AABB,
    Joint,
    Material,
    ObjectEdge,
    ObjectNode,
    PartNode,
    SceneGraph,
)

REPO = Path(__file__).resolve().parents[1]
WEIRD = "table <&\"/../x'"
WOOD = Material("wood", 1.1e10, 0.3, 600.0)
STEEL = Material("steel", 2.0e11, 0.29, 7850.0)


def _exporters() -> ModuleType:
    """``physgraph_plugins.exporters``, installed or straight from ``plugins/``."""
    try:
        return importlib.import_module("physgraph_plugins.exporters")
    except ModuleNotFoundError:
        spec = importlib.util.spec_from_file_location(
            "physgraph_plugins", REPO / "plugins" / "__init__.py",
            submodule_search_locations=[str(REPO / "plugins")])
        assert spec is not None and spec.loader is not None
        package = importlib.util.module_from_spec(spec)
        sys.modules["physgraph_plugins"] = package
        spec.loader.exec_module(package)
        return importlib.import_module("physgraph_plugins.exporters")


exporters = _exporters()
json_export = importlib.import_module("physgraph_plugins.exporters.json_export")
mjcf = importlib.import_module("physgraph_plugins.exporters.mujoco_mjcf")


def box_points(lo: list[float], hi: list[float], n: int = 400, seed: int = 0) -> np.ndarray:
    """Points on the surface of a box (and its 8 corners, so the hull is the box)."""
    rng = np.random.default_rng(seed)
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    pts = rng.uniform(lo_, hi_, (n, 3))
    axis = rng.integers(0, 3, n)
    side = rng.integers(0, 2, n)
    pts[np.arange(n), axis] = np.where(side == 1, hi_[axis], lo_[axis])
    corners = np.array(np.meshgrid(*zip(lo_, hi_), indexing="ij")).reshape(3, -1).T
    return np.vstack([pts, corners])


DOOR_AXIS = np.array([0.0, 0.0, -2.0])  # not unit on purpose: MuJoCo normalises
DOOR_ORIGIN = np.array([1.0, -0.01, 0.3])
DRAWER_AXIS = np.array([0.0, -1.0, 0.0])
DRAWER_ORIGIN = np.array([1.3, -0.02, 0.15])


def make_scene() -> SceneGraph:
    body = PartNode("cab/body", "body", None, WOOD,
                    points=box_points([1.0, 0.0, 0.0], [1.6, 0.4, 0.8], seed=1))
    door = PartNode("cab/door 1", "door", Joint("revolute", DOOR_AXIS, DOOR_ORIGIN, (0.0, 1.5)),
                    WOOD, points=box_points([1.0, -0.02, 0.3], [1.6, 0.0, 0.8], seed=2))
    drawer = PartNode("cab/drawer", "drawer",
                      Joint("prismatic", DRAWER_AXIS, DRAWER_ORIGIN, (0.0, 0.3)), STEEL,
                      points=box_points([1.05, -0.02, 0.05], [1.55, 0.38, 0.25], seed=3))
    cabinet = ObjectNode("cabinet", "cabinet", AABB(np.array([1.0, -0.02, 0.0]),
                                                    np.array([1.6, 0.4, 0.8])),
                         30.0, parts=[body, door, drawer])
    top = PartNode("../t<1>/top", WEIRD, None, WOOD,
                   points=box_points([2.0, 0.0, 0.7], [3.0, 0.8, 0.75], seed=4))
    flat = np.random.default_rng(5).uniform([2, 0, 0], [2.1, 0.1, 0], (50, 3))  # coplanar
    leg = PartNode("../t<1>/leg", "leg", None, WOOD, points=flat)
    table = ObjectNode("../t<1>", WEIRD, AABB(np.array([2.0, 0.0, 0.0]),
                                              np.array([3.0, 0.8, 0.75])), 15.0,
                       parts=[top, leg])
    cup = ObjectNode("cup", "cup", AABB(np.array([2.4, 0.3, 0.75]), np.array([2.5, 0.4, 0.85])),
                     0.3)
    return SceneGraph([cabinet, table, cup],
                      [ObjectEdge("cup", "../t<1>", "on"), ObjectEdge("cabinet", "../t<1>",
                                                                      "next to")])


def all_files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


@pytest.fixture()
def exported(tmp_path: Path) -> dict[str, object]:
    before = all_files(tmp_path)
    out = tmp_path / "out"
    graph = make_scene()
    written = exporters_by_name()["json"].export(graph, out)
    written += exporters_by_name()["mujoco"].export(graph, out)
    new = all_files(tmp_path) - before
    return {"graph": graph, "out": out, "written": written, "new": new}


def exporters_by_name() -> dict[str, object]:
    registry = Registry()
    exporters.physgraph_register(registry=registry)
    return {name: registry.create("exporter", {"name": name}) for name in registry.names("exporter")}


def id_to_name(xml_path: Path) -> dict[str, str]:
    """Raw scene-graph id -> MuJoCo name, from the exporter's ``id:`` notes."""
    root = ET.parse(xml_path).getroot()
    return {t.get("data"): t.get("name").removeprefix("id:")
            for t in root.iter("text") if t.get("name", "").startswith("id:")}


def load(out: Path) -> tuple[mujoco.MjModel, mujoco.MjData, dict[str, str]]:
    xml = out / "mujoco" / "scene.xml"
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, id_to_name(xml)


# --- registration and files ------------------------------------------------------------


def test_plugins_register_with_typed_configs() -> None:
    registry = Registry()
    exporters.physgraph_register(registry=registry)
    assert {"json", "mujoco", "urdf"} <= set(registry.names("exporter"))
    cfg = registry.typed_config("exporter", {"name": "mujoco", "timestep": 0.001,
                                             "up": [0, 1, 0]})
    assert isinstance(cfg, mjcf.MujocoExporterConfig) and cfg.up == [0.0, 1.0, 0.0]
    assert isinstance(registry.create("exporter", {"name": "json", "indent": 4}),
                      json_export.JsonExporter)
    OmegaConf.structured(mjcf.MujocoExporterConfig(name="mujoco"))


def test_files_stay_inside_out_dir(exported: dict) -> None:
    out: Path = exported["out"]
    assert exported["new"], "nothing written"
    for path in exported["new"] | set(exported["written"]):
        assert out.resolve() in Path(path).resolve().parents
    assert set(map(Path, exported["written"])) == exported["new"]
    meshes = sorted(p.name for p in (out / "mujoco" / "meshes").iterdir())
    assert meshes and all(re.fullmatch(r"[A-Za-z0-9_]+\.stl", m) for m in meshes)
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temp leftovers


def test_json_export_round_trips(exported: dict) -> None:
    path: Path = exported["out"] / "scene_graph.json"
    assert graph_to_dict(load_graph(path)) == graph_to_dict(exported["graph"])
    assert json.loads(path.read_text())["objects"][1]["label"] == WEIRD


def test_xml_parses_with_the_label_escaped(exported: dict) -> None:
    xml = exported["out"] / "mujoco" / "scene.xml"
    text = xml.read_text(encoding="utf-8")
    assert "&lt;&amp;&quot;/../x" in text and WEIRD not in text
    root = ET.parse(xml).getroot()
    labels = {t.get("name"): t.get("data") for t in root.iter("text")}
    names = id_to_name(xml)
    assert labels[f"label:{names['../t<1>']}"] == WEIRD
    assert labels[f"label:{names['../t<1>/top']}"] == WEIRD
    for el in root.iter():
        name = el.get("name", "")
        if el.tag != "text":
            assert re.fullmatch(r"[A-Za-z0-9_]*", name), name
    assert root.find(".//geom[@type='plane']") is not None
    for body in root.iter("body"):  # only objects without articulated parts are free
        if body.find("freejoint") is not None:
            assert body.find("body") is None and body.get("name", "").startswith("obj_")


def test_bad_folder_names_are_refused() -> None:
    with pytest.raises(ConfigError):
        mjcf.MujocoExporter(mjcf.MujocoExporterConfig(name="mujoco", folder="../up"))
    with pytest.raises(ConfigError):
        json_export.JsonExporter(json_export.JsonExporterConfig(name="json",
                                                                filename="../g.json"))


# --- MuJoCo model --------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def test_joints_have_predicted_types_axes_and_anchors(exported: dict) -> None:
    model, data, names = load(exported["out"])
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    assert model.njnt == 3 and [model.joint(j).name for j in free] == [f"{names['cup']}_free"]
    door = model.joint(names["cab/door 1"])
    drawer = model.joint(names["cab/drawer"])
    assert door.type[0] == mujoco.mjtJoint.mjJNT_HINGE
    assert drawer.type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(data.xaxis[door.id], _unit(DOOR_AXIS), atol=1e-6)
    np.testing.assert_allclose(data.xaxis[drawer.id], _unit(DRAWER_AXIS), atol=1e-6)
    np.testing.assert_allclose(data.xanchor[door.id], DOOR_ORIGIN, atol=1e-9)
    np.testing.assert_allclose(door.range, [0.0, 1.5])
    np.testing.assert_allclose(drawer.range, [0.0, 0.3])
    assert door.limited[0] and drawer.limited[0]
    assert door.damping[0] > 0 and door.armature[0] > 0


def test_geometry_and_mass(exported: dict) -> None:
    model, data, names = load(exported["out"])
    graph: SceneGraph = exported["graph"]
    for part in graph.objects[0].parts:
        geom = model.geom(names[part.id])
        assert geom.type[0] == mujoco.mjtGeom.mjGEOM_MESH
        m = int(geom.dataid[0])
        verts = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
        world = data.geom_xpos[geom.id] + verts @ data.geom_xmat[geom.id].reshape(3, 3).T
        # marching cubes: the surface lies within about a voxel outside the points
        voxel = float(np.ptp(part.points, axis=0).max()) / 32
        lo, hi = part.points.min(0), part.points.max(0)
        assert np.all(world.min(0) <= lo + 1e-9) and np.all(world.min(0) >= lo - 1.5 * voxel)
        assert np.all(world.max(0) >= hi - 1e-9) and np.all(world.max(0) <= hi + 1.5 * voxel)
    # coplanar leg points: a thin marching-cubes slab; part-less cup: one box of its AABB
    leg = model.geom(names["../t<1>/leg"])
    assert leg.type[0] == mujoco.mjtGeom.mjGEOM_MESH
    m = int(leg.dataid[0])
    verts = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
    world = data.geom_xpos[leg.id] + verts @ data.geom_xmat[leg.id].reshape(3, 3).T
    flat = graph.objects[1].parts[1].points
    assert np.ptp(world[:, 2]) < 0.02 and world[:, 2].min() < 0 < world[:, 2].max()
    assert np.all(world[:, :2].min(0) <= flat[:, :2].min(0))
    cup = model.geom(names["cup"])  # free (0.3 kg), lifted onto the table top's mesh,
    # which stands up to 1.5 voxels proud of the points (see the mesh bounds above)
    np.testing.assert_allclose(data.geom_xpos[cup.id][:2], [2.45, 0.35], atol=1e-9)
    assert 0.8 <= data.geom_xpos[cup.id][2] <= 0.8 + 1.5 * (1.0 / 32) + 0.005
    np.testing.assert_allclose(model.geom_size[cup.id], [0.05, 0.05, 0.05], atol=1e-9)
    for obj in graph.objects:
        body = model.body(names[obj.id])
        assert model.body_subtreemass[body.id] == pytest.approx(obj.mass_kg, rel=1e-6)
        lift = 0.0 if obj.id != "cup" else data.xpos[body.id][2] - obj.aabb.center[2]
        np.testing.assert_allclose(data.xpos[body.id], obj.aabb.center + [0, 0, lift], atol=1e-9)
    # mass_kg split by density x mesh volume (steel drawer, wood body and door)
    cabinet = graph.objects[0]
    weights = [p.material.density_kg_m3 * mjcf.object_model(cabinet, mjcf.NameTable())
               .parts[i].shape.volume for i, p in enumerate(cabinet.parts)]
    door_mass = model.body_subtreemass[model.body(names["cab/door 1"]).id]
    assert door_mass == pytest.approx(30.0 * weights[1] / sum(weights), rel=1e-6)
    assert door_mass == pytest.approx(30.0 * 600 * 0.006 / (600 * 0.198 + 7850 * 0.02),
                                      rel=0.25)  # about the boxes' volumes


def test_slide_moves_part_along_axis_by_qpos(exported: dict) -> None:
    model, data, names = load(exported["out"])
    joint = model.joint(names["cab/drawer"])
    body = model.body(names["cab/drawer"]).id
    x0 = data.xpos[body].copy()
    q = float(np.mean(joint.range))
    data.qpos[joint.qposadr[0]] = q
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.xpos[body] - x0, q * _unit(DRAWER_AXIS), atol=1e-9)


def test_hinge_rotates_part_about_axis(exported: dict) -> None:
    model, data, names = load(exported["out"])
    graph: SceneGraph = exported["graph"]
    joint = model.joint(names["cab/door 1"])
    body = model.body(names["cab/door 1"]).id
    points = graph.objects[0].parts[1].points
    local = (points - data.xpos[body]) @ data.xmat[body].reshape(3, 3)
    q = float(np.mean(joint.range))
    data.qpos[joint.qposadr[0]] = q
    mujoco.mj_forward(model, data)
    moved = data.xpos[body] + local @ data.xmat[body].reshape(3, 3).T
    axis = _unit(DOOR_AXIS)

    def radial(p: np.ndarray) -> np.ndarray:
        rel = p - DOOR_ORIGIN
        return rel - np.outer(rel @ axis, axis)

    np.testing.assert_allclose(np.linalg.norm(radial(moved), axis=1),
                               np.linalg.norm(radial(points), axis=1), atol=1e-9)
    np.testing.assert_allclose((moved - DOOR_ORIGIN) @ axis, (points - DOOR_ORIGIN) @ axis,
                               atol=1e-9)
    np.testing.assert_allclose(data.xanchor[joint.id], DOOR_ORIGIN, atol=1e-9)
    far = np.argmax(np.linalg.norm(radial(points), axis=1))
    a, b = radial(points)[far], radial(moved)[far]
    angle = np.arctan2(np.cross(a, b) @ axis, a @ b)  # right-hand rule about the axis
    assert angle == pytest.approx(q, abs=1e-9)


def assert_stable(data) -> None:
    """A finite state and none of MuJoCo's instability warnings."""
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    for warning in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                    mujoco.mjtWarning.mjWARN_BADQVEL):
        assert data.warning[warning].number == 0


def test_simulation_is_stable(exported: dict) -> None:
    model, data, _ = load(exported["out"])
    assert np.allclose(model.opt.gravity, [0.0, 0.0, -9.81])
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert_stable(data)
    for j in range(model.njnt):  # the hinge and slide stay in range (the cup is free)
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            q, (lo, hi) = data.qpos[model.jnt_qposadr[j]], model.jnt_range[j]
            assert lo - 0.05 <= q <= hi + 0.05


def test_up_from_provenance_and_reexport(tmp_path: Path) -> None:
    graph = make_scene()
    graph.provenance["up"] = [0.0, -1.0, 0.0]
    exporter = mjcf.MujocoExporter(mjcf.MujocoExporterConfig(name="mujoco"))
    exporter.export(graph, tmp_path)
    exporter.export(graph, tmp_path)  # overwrites in place
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "mujoco" / "scene.xml"))
    np.testing.assert_allclose(model.opt.gravity, [0.0, 9.81, 0.0], atol=1e-12)
    floor = model.geom("floor")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.geom_xmat[floor.id].reshape(3, 3)[:, 2], [0, -1, 0],
                               atol=1e-12)
    assert data.geom_xpos[floor.id] @ [0, -1, 0] == pytest.approx(-0.8 - 0.005)  # table max y = 0.8
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mujoco"]


def test_empty_scene_exports() -> None:
    xml, meshes = mjcf.build_scene(SceneGraph(), mjcf.MujocoExporterConfig(name="mujoco"))
    assert meshes == {}
    mujoco.MjModel.from_xml_string(xml.decode())


def test_hull_rejects_degenerate_points() -> None:
    assert mjcf.convex_hull(None) is None
    assert mjcf.convex_hull(np.zeros((3, 3))) is None
    assert mjcf.convex_hull(np.random.default_rng(0).random((30, 3)) * [1, 1, 0]) is None
    hull = mjcf.convex_hull(box_points([0, 0, 0], [1, 2, 3]))
    assert hull is not None and hull.is_watertight and hull.volume == pytest.approx(6.0)


def test_stiffer_material_gives_stiffer_contacts() -> None:
    soft = mjcf.contact_params(Material("rubber", 1e6, 0.49, 1100.0))
    hard = mjcf.contact_params(STEEL)
    assert float(hard["solref"].split()[0]) < float(soft["solref"].split()[0])
    assert float(hard["solref"].split()[0]) >= 0.004
    assert float(hard["friction"].split()[0]) < float(soft["friction"].split()[0])


def test_sparse_parts_fall_back_to_boxes(tmp_path: Path) -> None:
    """No points, a single point, zero mass and a zero range still give a loadable scene."""
    graph = make_scene()
    cabinet = graph.objects[0]
    cabinet.mass_kg = 0.0
    door, drawer = cabinet.parts[1], cabinet.parts[2]
    door.points = None
    drawer.points = DRAWER_ORIGIN[None, :]
    assert drawer.joint is not None
    drawer.joint.limits = (0.1, 0.1)
    mjcf.MujocoExporter().export(graph, tmp_path / "out")
    model, data, names = load(tmp_path / "out")
    door_geom = model.geom(names["cab/door 1"])
    assert door_geom.type[0] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(data.geom_xpos[door_geom.id], DOOR_ORIGIN, atol=1e-9)
    assert 0.005 <= model.geom_size[door_geom.id][0] <= 0.025
    for part in (door, drawer):
        assert model.body_mass[model.body(names[part.id]).id] == pytest.approx(1e-3)
    for _ in range(50):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
