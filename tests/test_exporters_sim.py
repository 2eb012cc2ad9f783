"""Simulation checks of the ``mujoco`` and ``urdf`` exporters (shared ``sim_model``).

(a) The MJCF loads in MuJoCo; for every joint, qpos set through its range moves the part's
    geometry about (hinge: distances to the predicted axis line are kept and the angle
    matches) or along (slide: displacement parallel to the axis) the scene graph's axis;
    position actuators drive each joint under gravity without NaN or warnings.
(b) The URDF loads with yourdfpy with the same joints (type, axis, limits), and forward
    kinematics moves each child link as predicted (nested links ride along).
(c) Labels and ids with XML specials and path separators never break a document or
    create a file outside the output folder.
(d) Marching-cubes meshes are watertight; degenerate point sets fall back (recorded).
"""

from __future__ import annotations

import importlib
import json
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
import yourdfpy

from physgraph_core.testing.synthetic import box_surface_points, synthetic_graph
from physgraph_core.types import AABB, Joint, Material, ObjectNode, PartEdge, PartNode, SceneGraph

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_exporters import assert_stable, exporters_by_name  # noqa: E402  (loads physgraph_plugins)

sim_model = importlib.import_module("physgraph_plugins.exporters.sim_model")
mjcf = importlib.import_module("physgraph_plugins.exporters.mujoco_mjcf")
urdf_mod = importlib.import_module("physgraph_plugins.exporters.urdf")

WOOD = Material("wood", 1.1e10, 0.3, 600.0)
STEEL = Material("steel", 2.0e11, 0.29, 7850.0)
dense_box = box_surface_points  # a dense scan of every face of a box
EVIL = "../../evil <b>&\"quote\" 'x'/..\\y"


def dense_cabinet(obj_id: str = "cab", label: str = "cabinet", offset=(0.0, 0.0, 0.0),
                  state: float | None = None) -> ObjectNode:
    """Body, hinged door (axis not axis-aligned on purpose: tilted z), drawer with a handle
    on it (fixed, rides on the drawer), a knob that turns on the door (nested joint)."""
    o = np.asarray(offset, float)
    door_axis = np.array([0.0, 0.05, 1.0]) / np.linalg.norm([0.0, 0.05, 1.0])
    parts = [
        PartNode(f"{obj_id}/body", "body", None, WOOD,
                 points=dense_box(o + [-0.4, -0.225, 0.0], o + [0.4, 0.225, 0.9])),
        PartNode(f"{obj_id}/door", "door",
                 Joint("revolute", door_axis, o + [-0.37, -0.235, 0.5], (0.0, 1.6), state),
                 WOOD, points=dense_box(o + [-0.37, -0.245, 0.45], o + [0.0, -0.225, 0.85])),
        PartNode(f"{obj_id}/drawer", "drawer",
                 Joint("prismatic", np.array([0.0, -1.0, 0.0]), o + [0.2, -0.235, 0.3],
                       (0.0, 0.35), None),
                 STEEL, points=dense_box(o + [0.02, -0.245, 0.1], o + [0.37, -0.225, 0.4])),
        PartNode(f"{obj_id}/handle", "handle", None, STEEL,
                 points=dense_box(o + [0.15, -0.28, 0.23], o + [0.25, -0.245, 0.27], 0.008)),
        PartNode(f"{obj_id}/knob", "knob",
                 Joint("revolute", np.array([0.0, -1.0, 0.0]), o + [-0.05, -0.26, 0.65],
                       (-1.0, 1.0)),
                 STEEL, points=dense_box(o + [-0.07, -0.275, 0.63], o + [-0.03, -0.245, 0.67],
                                         0.006)),
    ]
    edges = [PartEdge(f"{obj_id}/door", f"{obj_id}/body", "hinged to"),
             PartEdge(f"{obj_id}/handle", f"{obj_id}/drawer", "attached to"),
             PartEdge(f"{obj_id}/knob", f"{obj_id}/door", "mounted on")]
    return ObjectNode(obj_id, label, AABB(o + [-0.4, -0.28, 0.0], o + [0.4, 0.225, 0.9]),
                      30.0, parts=parts, part_edges=edges)


def dense_graph() -> SceneGraph:
    return SceneGraph([dense_cabinet(), dense_cabinet("cab2", "cabinet", (1.2, 0.0, 0.0),
                                                      state=0.4)],
                      provenance={"up": [0.0, 0.0, 1.0]})


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("sim") / "run"
    graph = dense_graph()
    exp = exporters_by_name()
    written = exp["mujoco"].export(graph, out) + exp["urdf"].export(graph, out)
    return {"graph": graph, "out": out, "written": written}


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _rotate(points: np.ndarray, axis: np.ndarray, origin: np.ndarray, angle: float):
    from scipy.spatial.transform import Rotation

    return (points - origin) @ Rotation.from_rotvec(_unit(axis) * angle).as_matrix().T + origin


def _all_joints(graph: SceneGraph):
    for obj in graph.objects:
        for part in obj.parts:
            if part.joint is not None:
                yield obj, part


# --- (a) MuJoCo -----------------------------------------------------------------------


def _mj(out: Path, actuate: dict[str, float] | None = None):
    xml = out / "mujoco" / "scene.xml"
    if actuate:
        root = ET.parse(xml).getroot()
        act = ET.SubElement(root, "actuator")
        for joint in actuate:
            ET.SubElement(act, "position", name=f"act_{joint}", joint=joint, kp="50", kv="5")
        xml = xml.with_name("actuated.xml")
        xml.write_bytes(ET.tostring(root))
    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    names = {t.get("data"): t.get("name").removeprefix("id:")
             for t in ET.parse(out / "mujoco" / "scene.xml").getroot().iter("text")
             if t.get("name", "").startswith("id:")}
    return model, data, names


def _geom_world(model, data, geom_id: int) -> np.ndarray:
    """World vertices of a mesh geom (or the 8 corners of a box geom)."""
    if model.geom_type[geom_id] == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[geom_id])
        local = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
    else:
        local = np.array(np.meshgrid(*[[-s, s] for s in model.geom_size[geom_id]])).reshape(3, -1).T
    return data.geom_xpos[geom_id] + local @ data.geom_xmat[geom_id].reshape(3, 3).T


def test_mjcf_joints_move_parts_about_and_along_predicted_axes(exported: dict) -> None:
    model, data, names = _mj(exported["out"])
    graph: SceneGraph = exported["graph"]
    n = 0
    for obj, part in _all_joints(graph):
        j = model.joint(names[part.id])
        joint = part.joint
        q0 = 0.0 if joint.state is None else joint.state
        assert model.qpos0[j.qposadr[0]] == pytest.approx(q0)
        assert j.type[0] == (mujoco.mjtJoint.mjJNT_HINGE if joint.type == "revolute"
                             else mujoco.mjtJoint.mjJNT_SLIDE)
        np.testing.assert_allclose(j.range, joint.limits)
        geom = model.geom(names[part.id]).id
        data.qpos[:] = model.qpos0
        mujoco.mj_kinematics(model, data)
        before = _geom_world(model, data, geom)
        np.testing.assert_allclose(data.xaxis[j.id], _unit(joint.axis), atol=1e-9)
        np.testing.assert_allclose(data.xanchor[j.id], joint.origin, atol=1e-9)
        for q in np.linspace(*joint.limits, 5):
            data.qpos[:] = model.qpos0
            data.qpos[j.qposadr[0]] = q
            mujoco.mj_kinematics(model, data)
            after = _geom_world(model, data, geom)
            if joint.type == "revolute":
                predicted = _rotate(before, joint.axis, joint.origin, q - q0)
            else:
                predicted = before + (q - q0) * _unit(joint.axis)
            np.testing.assert_allclose(after, predicted, atol=1e-7)
            if joint.type == "revolute":  # the same, as distance and angle about the line
                a = _unit(joint.axis)
                rel_b, rel_a = before - joint.origin, after - joint.origin
                rad_b = rel_b - np.outer(rel_b @ a, a)
                rad_a = rel_a - np.outer(rel_a @ a, a)
                np.testing.assert_allclose(np.linalg.norm(rad_a, axis=1),
                                           np.linalg.norm(rad_b, axis=1), atol=1e-7)
                far = int(np.argmax(np.linalg.norm(rad_b, axis=1)))
                ang = np.arctan2(np.cross(rad_b[far], rad_a[far]) @ a, rad_b[far] @ rad_a[far])
                assert ang == pytest.approx(q - q0, abs=1e-7)
            else:
                d = after - before
                np.testing.assert_allclose(np.cross(d, _unit(joint.axis)), 0.0, atol=1e-9)
            n += 1
    assert n == 6 * 5


def test_mjcf_handle_rides_on_drawer_and_knob_on_door(exported: dict) -> None:
    model, data, names = _mj(exported["out"])
    assert model.body(names["cab/knob"]).parentid[0] == model.body(names["cab/door"]).id
    handle = model.geom(names["cab/handle"])
    assert handle.bodyid[0] == model.body(names["cab/drawer"]).id


def test_mjcf_position_actuators_drive_joints_stably(exported: dict) -> None:
    graph: SceneGraph = exported["graph"]
    probe, _, names = _mj(exported["out"])
    targets = {names[p.id]: float(np.mean(p.joint.limits)) for _, p in _all_joints(graph)}
    model, data, _ = _mj(exported["out"], actuate=targets)
    assert np.allclose(model.opt.gravity, [0, 0, -9.81])
    for name, target in targets.items():
        data.ctrl[model.actuator(f"act_{name}").id] = target
    for _ in range(1500):
        mujoco.mj_step(model, data)
    assert_stable(data)
    for name, target in targets.items():
        j = model.joint(name)
        lo, hi = j.range
        assert data.qpos[j.qposadr[0]] == pytest.approx(target, abs=0.05 * (hi - lo) + 0.01)


def test_mjcf_inertials_are_positive_definite_and_sum_to_mass(exported: dict) -> None:
    model, _, names = _mj(exported["out"])
    for b in range(1, model.nbody):
        i = model.body_inertia[b]
        assert np.all(i > 0) and model.body_mass[b] > 0
        s = np.sort(i)
        assert s[0] + s[1] >= s[2] * (1 - 1e-9)
    for obj in exported["graph"].objects:
        assert model.body_subtreemass[model.body(names[obj.id]).id] == pytest.approx(obj.mass_kg)
    # the steel drawer is denser than the wooden door: heavier per volume
    door, drawer = (model.body(names[f"cab/{p}"]).id for p in ("door", "drawer"))
    assert model.body_mass[drawer] > model.body_mass[door]


def test_mjcf_shape_kinds_are_recorded(exported: dict) -> None:
    root = ET.parse(exported["out"] / "mujoco" / "scene.xml").getroot()
    kinds = {t.get("name"): t.get("data") for t in root.iter("text")
             if t.get("name", "").startswith("shape:")}
    assert kinds and set(kinds.values()) == {"marching_cubes"}


# --- (b) URDF ----------------------------------------------------------------------------


def _urdf(out: Path) -> tuple[yourdfpy.URDF, dict]:
    robot = yourdfpy.URDF.load(str(out / "urdf" / "scene.urdf"))
    names = json.loads((out / "urdf" / "names.json").read_text())
    return robot, {v["id"]: k for k, v in names.items()}


def test_urdf_joints_match_the_graph(exported: dict) -> None:
    robot, names = _urdf(exported["out"])
    assert robot.validate()
    graph: SceneGraph = exported["graph"]
    moving = {names[p.id]: p for _, p in _all_joints(graph)}
    assert set(robot.actuated_joint_names) == set(moving)
    for name, part in moving.items():
        j = robot.joint_map[name]
        assert j.type == part.joint.type and j.child == name
        np.testing.assert_allclose(j.axis, _unit(part.joint.axis), atol=1e-12)
        assert (j.limit.lower, j.limit.upper) == pytest.approx(part.joint.limits)
        assert j.limit.effort > 0 and j.limit.velocity > 0
    fixed = [j for j in robot.joint_map.values() if j.type == "fixed"]
    assert len(fixed) == len(graph.objects) + sum(
        1 for o in graph.objects for p in o.parts if p.joint is None)


def test_urdf_forward_kinematics_moves_links_as_predicted(exported: dict) -> None:
    robot, names = _urdf(exported["out"])
    graph: SceneGraph = exported["graph"]
    probe = np.array([[0.3, -0.1, 0.2], [-0.2, 0.05, 0.1], [0.0, 0.0, 0.0]])  # link frame
    for _, part in _all_joints(graph):
        name, joint = names[part.id], part.joint
        q0 = 0.0 if joint.state is None else joint.state
        robot.update_cfg({name: q0})
        t0 = robot.get_transform(name, "world")
        np.testing.assert_allclose(t0[:3, :3], np.eye(3), atol=1e-9)  # world-aligned at q0
        np.testing.assert_allclose(t0[:3, 3], joint.origin, atol=1e-9)
        before = probe @ t0[:3, :3].T + t0[:3, 3]
        for q in np.linspace(*joint.limits, 4):
            robot.update_cfg({name: q})
            t = robot.get_transform(name, "world")
            after = probe @ t[:3, :3].T + t[:3, 3]
            if joint.type == "revolute":
                predicted = _rotate(before, joint.axis, joint.origin, q - q0)
            else:
                predicted = before + (q - q0) * _unit(joint.axis)
            np.testing.assert_allclose(after, predicted, atol=1e-9)
        robot.update_cfg({name: q0})
    # the handle link rides on the drawer
    drawer = names["cab/drawer"]
    h0 = robot.get_transform(names["cab/handle"], "world").copy()
    robot.update_cfg({drawer: 0.2})
    h1 = robot.get_transform(names["cab/handle"], "world")
    np.testing.assert_allclose(h1[:3, 3] - h0[:3, 3], [0.0, -0.2, 0.0], atol=1e-12)
    robot.update_cfg({drawer: 0.0})


def test_urdf_inertials_and_meshes(exported: dict) -> None:
    robot, names = _urdf(exported["out"])
    folder = exported["out"] / "urdf"
    total = 0.0
    for link in robot.link_map.values():
        if link.inertial is None:
            continue
        w = np.linalg.eigvalsh(link.inertial.inertia)
        assert np.all(w > 0) and w[0] + w[1] >= w[2] * (1 - 1e-9)
        total += link.inertial.mass
        for el in link.visuals + link.collisions:
            if el.geometry.mesh is not None:
                path = (folder / el.geometry.mesh.filename).resolve()
                assert folder.resolve() in path.parents and path.is_file()
    assert total == pytest.approx(sum(o.mass_kg for o in exported["graph"].objects))


# --- (c) names ------------------------------------------------------------------------


def evil_graph() -> SceneGraph:
    g = synthetic_graph()
    for obj in g.objects:
        obj.label = EVIL
        for p in obj.parts:
            p.label = EVIL + p.label
            p.id = f"{EVIL}/{p.id}"
        for e in obj.part_edges:
            e.source, e.target = f"{EVIL}/{e.source}", f"{EVIL}/{e.target}"
    g.objects[0].id = "../../" + EVIL
    return g


def test_labels_with_xml_specials_and_paths_stay_inside(tmp_path: Path) -> None:
    out = tmp_path / "run"
    exp = exporters_by_name()
    graph = evil_graph()
    written = exp["mujoco"].export(graph, out) + exp["urdf"].export(graph, out)
    files = {p for p in tmp_path.rglob("*") if p.is_file()}
    assert files == set(map(Path, written)) | {out / "mujoco" / "scene.xml"}
    for path in files:
        assert out.resolve() in path.resolve().parents
        assert re.fullmatch(r"[A-Za-z0-9_.]+", path.name), path
    for xml in (out / "mujoco" / "scene.xml", out / "urdf" / "scene.urdf"):
        root = ET.parse(xml).getroot()  # well formed
        for el in root.iter():
            for key in ("name", "link", "joint", "mesh", "body1", "body2"):
                if el.tag != "text" and el.get(key) is not None:
                    assert re.fullmatch(r"[A-Za-z0-9_]+", el.get(key)), (el.tag, el.get(key))
            if el.get("filename"):
                assert re.fullmatch(r"meshes/[A-Za-z0-9_]+\.stl", el.get("filename"))
    labels = {t.get("data") for t in ET.parse(out / "mujoco" / "scene.xml").getroot()
              .iter("text")}
    assert EVIL in labels
    names = json.loads((out / "urdf" / "names.json").read_text())
    assert {v["label"] for v in names.values()} >= {EVIL, EVIL + "door"}
    assert {v["id"] for v in names.values()} >= {"../../" + EVIL, f"{EVIL}/0.1"}
    mujoco.MjModel.from_xml_path(str(out / "mujoco" / "scene.xml"))
    assert yourdfpy.URDF.load(str(out / "urdf" / "scene.urdf")).validate()


# --- (d) meshes --------------------------------------------------------------------------


def test_marching_cubes_meshes_are_watertight(exported: dict) -> None:
    folder = exported["out"]
    names = json.loads((folder / "urdf" / "names.json").read_text())
    n = 0
    for name, meta in names.items():
        if meta.get("shape") != "marching_cubes":
            continue
        for sub in ("urdf", "mujoco"):
            mesh = trimesh.load(folder / sub / "meshes" / f"{name}.stl", force="mesh")
            assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
            n += 1
    assert n == 2 * 10


def test_marching_cubes_follows_the_points() -> None:
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.4, 0.8])
    mesh = sim_model.marching_cubes_mesh(dense_box(lo, hi, 0.02))
    assert mesh is not None and mesh.is_watertight
    # filled, not a shell; the surface lies about half a voxel outside the points
    assert 0.6 * 0.4 * 0.8 < mesh.volume < 0.625 * 0.425 * 0.825 * 1.03
    voxel = 0.8 / 32
    assert np.all(mesh.bounds[0] <= lo) and np.all(mesh.bounds[0] >= lo - 1.5 * voxel)
    assert np.all(mesh.bounds[1] >= hi) and np.all(mesh.bounds[1] <= hi + 1.5 * voxel)
    # a one-sided scan (a sheet) becomes a thin closed slab
    rng = np.random.default_rng(0)
    sheet = np.c_[rng.uniform(0, 0.5, 4000), np.zeros(4000), rng.uniform(0, 0.7, 4000)]
    slab = sim_model.marching_cubes_mesh(sheet)
    assert slab is not None and slab.is_watertight and np.ptp(slab.vertices[:, 1]) < 0.05


def test_degenerate_fields_fall_back_and_are_recorded() -> None:
    obj = dense_cabinet()
    few = PartNode("few", "knob", None, STEEL, points=dense_box([0, 0, 0], [0.02, 0.02, 0.02],
                                                                0.02))  # 8 corners
    line = PartNode("line", "rod", None, STEEL, points=np.c_[np.linspace(0, 1, 50),
                                                             np.zeros(50), np.zeros(50)])
    none = PartNode("none", "leg", None, WOOD, points=None)
    assert sim_model.part_shape(obj, few).kind == "convex_hull"
    assert sim_model.part_shape(obj, line).kind in ("box", "marching_cubes")
    assert sim_model.part_shape(obj, none).kind == "box"
    obj.parts += [few, none]
    model = sim_model.object_model(obj, sim_model.NameTable())
    kinds = {p.raw_id: p.shape.kind for p in model.parts}
    assert kinds["few"] == "convex_hull" and kinds["none"] == "box"
    assert sum(p.mass for p in model.parts) == pytest.approx(obj.mass_kg)
    xml, _ = mjcf.build_scene(SceneGraph([obj]), mjcf.MujocoExporterConfig(name="mujoco"))
    root = ET.fromstring(xml)
    shapes = {t.get("name"): t.get("data") for t in root.iter("text")}
    assert shapes["shape:part_few"] == "convex_hull" and shapes["shape:part_none"] == "box"


def test_positive_inertia_repairs_bad_tensors() -> None:
    for bad in (np.zeros((3, 3)), np.diag([1.0, 0.0, 0.0]), np.diag([1.0, 1e-9, 5.0]),
                np.full((3, 3), np.nan)):
        fixed = sim_model.positive_inertia(bad, 0.5)
        w = np.linalg.eigvalsh(fixed)
        assert np.all(w > 0) and w[0] + w[1] >= w[2] * (1 - 1e-9)


def test_a_drawer_resting_on_the_floor_and_against_a_neighbour_still_opens(tmp_path: Path) -> None:
    """Meshes from a point field stand proud of the surface: a bottom drawer touches the
    floor and the cabinet beside it at rest. Those resting contacts are excluded, so the
    actuator opens it; its contacts with everything else stay."""
    cab = dense_cabinet()
    drawer = next(p for p in cab.parts if p.label == "drawer")
    drawer.points = dense_box([0.02, -0.245, 0.0], [0.37, -0.225, 0.3])  # down to the floor
    drawer.joint = Joint("prismatic", np.array([0.0, -1.0, 0.0]), np.array([0.2, -0.235, 0.15]),
                         (0.0, 0.35), None)
    neighbour = dense_cabinet("nb", "cabinet", (0.8, 0.0, 0.0))  # side by side, touching
    graph = SceneGraph([cab, neighbour], provenance={"up": [0.0, 0.0, 1.0]})
    out = tmp_path / "run"
    exporters_by_name()["mujoco"].export(graph, out)
    excluded = {(e.get("body1"), e.get("body2"))
                for e in ET.parse(out / "mujoco" / "scene.xml").getroot().iter("exclude")}
    _, _, names = _mj(out)
    body = names[drawer.id]
    assert ("world", body) in excluded
    model, data, _ = _mj(out, actuate={body: 0.3})
    data.ctrl[model.actuator(f"act_{body}").id] = 0.3
    for _ in range(1500):
        mujoco.mj_step(model, data)
    assert data.qpos[model.joint(body).qposadr[0]] == pytest.approx(0.3, abs=0.03)


# --- the actuation check (physgraph bench, scripts/check_exports.py) ---------------------


def test_actuation_check_moves_every_joint_through_its_range(exported: dict) -> None:
    from physgraph_plugins.exporters.actuation_check import check_scene, predicted_axes

    xml = exported["out"] / "mujoco" / "scene.xml"
    axes = predicted_axes(exported["graph"], xml)
    assert len(axes) == 6
    report = check_scene(xml, axes)
    assert report.finite and report.warnings == 0
    assert [j.passed for j in report.joints] == [True] * 6, report.to_dict()
    _, _, names = _mj(exported["out"])
    limits = {names[p.id]: p.joint.limits for _, p in _all_joints(exported["graph"])}
    for j in report.joints:
        lo, hi = limits[j.joint]
        assert j.target == pytest.approx(hi) and j.reached > lo + 0.9 * (hi - lo)
        assert j.axis_error_deg < 1.0
    assert report.to_dict()["passed"] == 6


def test_actuation_check_names_what_blocks_a_joint_and_a_wrong_axis(tmp_path: Path) -> None:
    """A box standing 15 cm in front of the drawer stops it; a graph axis 30 deg off from
    what the part does fails the axis test."""
    from physgraph_plugins.exporters.actuation_check import check_scene, predicted_axes

    cab = dense_cabinet()
    crate = ObjectNode("crate", "box", AABB(np.array([0.1, -0.45, 0.15]),
                                            np.array([0.3, -0.40, 0.35])), 20.0,  # fixed
                       parts=[PartNode("crate/body", "body", None, WOOD,
                                       points=dense_box([0.1, -0.45, 0.15], [0.3, -0.40, 0.35]))])
    graph = SceneGraph([cab, crate], provenance={"up": [0.0, 0.0, 1.0]})
    out = tmp_path / "run"
    exporters_by_name()["mujoco"].export(graph, out)
    xml = out / "mujoco" / "scene.xml"
    axes = predicted_axes(graph, xml)
    report = {j.joint: j for j in check_scene(xml, axes).joints}
    _, _, names = _mj(out)
    drawer = report[names["cab/drawer"]]
    assert not drawer.passed and drawer.blocked_by == [names["crate"]]
    assert 0.1 < drawer.reached < 0.2  # it moved until it hit the crate
    assert report[names["cab/door"]].passed
    tilt = np.array([0.0, -np.cos(np.radians(30)), np.sin(np.radians(30))])
    off = check_scene(xml, {**axes, names["cab/drawer"]: tilt})
    drawer_off = {j.joint: j for j in off.joints}[names["cab/drawer"]]
    assert drawer_off.axis_error_deg == pytest.approx(30.0, abs=0.5)
