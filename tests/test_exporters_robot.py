"""What a robot does with an exported MJCF: drive the joints with the exported actuators,
let the small objects settle, pick one up. On the synthetic graph (fast) and on the demo
scene's graph built by the default pipeline (slow)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from physgraph_core.registry import load_registry  # noqa: E402
from physgraph_core.testing.synthetic import synthetic_graph  # noqa: E402
from physgraph_core.types import SceneGraph  # noqa: E402
from physgraph_plugins.exporters.robot_checks import (  # noqa: E402
    drawer_bottoms,
    drive_to_upper_limit,
    free_bodies,
    lift_with_weld,
    pull_a_box_in_the_drawer,
    rides_along,
    settle_moves,
    with_free_probe,
)


def _export(graph: SceneGraph, out: Path, **cfg: object) -> Path:
    exporter = load_registry().create("exporter", {"name": "mujoco", **cfg}, "exporter.mujoco")
    exporter.export(graph, out)
    return out / "mujoco" / "scene.xml"


def _drive(model, data, actuator: str, target: float, seconds: float) -> None:
    data.ctrl[model.actuator(actuator).id] = target
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def _robot_checks(xml: Path, graph: SceneGraph) -> None:
    model = mujoco.MjModel.from_xml_path(str(xml))
    articulated = sum(p.joint is not None for o in graph.objects for p in o.parts)
    assert model.nu == articulated >= 1
    # every joint, driven by its own actuator to its upper limit, gets there
    for a in range(model.nu):
        act = model.actuator(a)
        reached, lo, hi, data = drive_to_upper_limit(model, a, 3.0)
        assert tuple(act.ctrlrange) == pytest.approx((lo, hi))
        assert abs(reached - hi) <= 0.05 * (hi - lo) + 1e-3, (act.name, reached, hi)
        assert np.all(np.isfinite(data.qpos))
    # the small objects are free and stay where they were put (2 s, under 1 cm)
    free = free_bodies(model)
    assert free, "no object can be picked up"
    moved = settle_moves(model, 2.0)
    assert moved.max() < 0.01, dict(zip((model.body(b).name for b in free), moved))


def test_the_synthetic_scene_moves_settles_and_lifts(tmp_path: Path) -> None:
    graph = synthetic_graph()
    xml = _export(graph, tmp_path, actuators="position")
    _robot_checks(xml, graph)
    root = ET.parse(xml).getroot()
    free = {b.get("name") for b in root.iter("body") if b.find("freejoint") is not None}
    assert free == {"obj_2"}  # the 0.5 kg box; the cabinet (joints) and table (15 kg) stay
    assert lift_with_weld(xml, "obj_2") == pytest.approx(0.1, abs=0.01)


def test_velocity_actuators_open_a_joint_to_its_limit(tmp_path: Path) -> None:
    xml = _export(synthetic_graph(), tmp_path, actuators="velocity")
    model = mujoco.MjModel.from_xml_path(str(xml))
    for a in range(model.nu):
        act = model.actuator(a)
        joint = model.joint(int(act.trnid[0]))
        lo, hi = (float(v) for v in joint.range)
        assert tuple(act.ctrlrange) == pytest.approx((lo - hi, hi - lo))
        data = mujoco.MjData(model)
        _drive(model, data, act.name, hi - lo, 2.0)  # the full range per second, for 2 s
        assert float(data.qpos[int(joint.qposadr[0])]) == pytest.approx(hi, abs=0.05 * (hi - lo))


def test_no_actuators_and_everything_fixed_on_request(tmp_path: Path) -> None:
    xml = _export(synthetic_graph(), tmp_path, movable_max_kg=0.0)
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert model.nu == 0 and not free_bodies(model)
    with pytest.raises(Exception, match="actuators must be one of"):
        _export(synthetic_graph(), tmp_path / "b", actuators="torque")


@pytest.mark.slow
def test_the_demo_scene_moves_settles_and_lifts(tmp_path: Path) -> None:
    from physgraph_bench.benchmark import _components
    from physgraph_core.pipeline.run import build_scene_graph
    from physgraph_bench.synth import build_demo_scene, write_scene
    from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

    scene = tmp_path / "demo"
    write_scene(build_demo_scene(seed=0, n_frames=30), scene, progress=False)
    src = SceneFolderSource(SceneFolderConfig(path=str(scene)))
    graph = build_scene_graph(src, _components("geometric"), progress=False)
    xml = _export(graph, tmp_path / "run", actuators="position")
    _robot_checks(xml, graph)
    mug = next(o for o in graph.objects if o.label == "mug")
    assert lift_with_weld(xml, f"obj_{mug.id}") == pytest.approx(0.1, abs=0.01)


def test_a_small_object_inside_another_hull_stays_fixed(tmp_path: Path) -> None:
    """MuJoCo collides meshes as convex hulls: a bottle inside the cabinet starts deep in
    the cabinet's hull; lifting it out would put it on the roof, so it stays fixed."""
    import dataclasses

    from physgraph_core.types import AABB, ObjectNode

    graph = synthetic_graph()
    cabinet_body = graph.objects[0].parts[0]
    lo, hi = np.array([-0.05, -0.05, 0.3]), np.array([0.05, 0.05, 0.5])
    pts = np.random.default_rng(0).uniform(lo, hi, (200, 3))
    bottle = ObjectNode("9", "bottle", AABB(lo, hi), 0.4,
                        parts=[dataclasses.replace(cabinet_body, id="9.0", points=pts,
                                                   material_candidates=[])])
    graph.objects.append(bottle)
    root = ET.parse(_export(graph, tmp_path)).getroot()
    free = {b.get("name") for b in root.iter("body") if b.find("freejoint") is not None}
    assert "obj_9" not in free and "obj_2" in free
    body = next(b for b in root.iter("body") if b.get("name") == "obj_9")
    assert np.allclose(np.array(body.get("pos").split(), float), (lo + hi) / 2)


def test_each_object_loads_alone_in_mujoco_and_as_urdf(tmp_path: Path) -> None:
    import yourdfpy

    graph = synthetic_graph()
    _export(graph, tmp_path, actuators="position")
    load_registry().create("exporter", {"name": "urdf"}, "exporter.urdf").export(graph, tmp_path)
    scene = mujoco.MjModel.from_xml_path(str(tmp_path / "mujoco" / "scene.xml"))
    for obj in graph.objects:
        name = f"obj_{obj.id}"
        alone = mujoco.MjModel.from_xml_path(str(tmp_path / "mujoco" / "objects" / f"{name}.xml"))
        bodies = {alone.body(b).name for b in range(1, alone.nbody)}
        assert name in bodies and not any(b.startswith("obj_") and b != name for b in bodies)
        joints = sum(p.joint is not None for p in obj.parts)
        assert alone.nu == joints  # its own actuators
        assert alone.nmesh >= 1 and alone.body(name).mass[0] == pytest.approx(
            scene.body(name).mass[0])
        robot = yourdfpy.URDF.load(str(tmp_path / "urdf" / "objects" / f"{name}.urdf"),
                                   load_meshes=True, build_collision_scene_graph=False)
        assert robot.validate() and name in robot.link_map
        assert len(robot.actuated_joints) == joints
        urdf = tmp_path / "urdf" / "objects" / f"{name}.urdf"
        meshes = [m.get("filename") for m in ET.parse(urdf).getroot().iter("mesh")]
        assert all((urdf.parent / m).resolve().is_file() for m in meshes), meshes


def _open_box_graph() -> SceneGraph:
    """A 30 kg shelf: points on five faces of a 0.6 x 0.4 x 0.6 m box, open at the front."""
    from physgraph_core.types import AABB, ObjectNode, PartNode

    rng = np.random.default_rng(0)
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.4, 0.6])
    faces = []
    for axis in range(3):
        for side in (lo[axis], hi[axis]):
            if axis == 1 and side == lo[1]:
                continue  # the open front
            pts = rng.uniform(lo, hi, (1500, 3))
            pts[:, axis] = side
            faces.append(pts)
    wood = synthetic_graph().objects[0].parts[0].material
    body = PartNode("shelf/body", "body", None, wood, points=np.concatenate(faces))
    return SceneGraph([ObjectNode("shelf", "shelf", AABB(lo, hi), 30.0, parts=[body])],
                      provenance={"up": [0.0, 0.0, 1.0]})


def _contacts_of_a_ball_in_the_cavity(xml: Path) -> int:
    model, data = with_free_probe(xml, "ball", "0.3 0.2 0.3", 0.05, type="sphere",
                                  size="0.03")
    ball_id = model.body("ball").id
    return sum(1 for i in range(data.ncon)
               if ball_id in (model.geom_bodyid[data.contact[i].geom1],
                              model.geom_bodyid[data.contact[i].geom2]))


@pytest.mark.slow
def test_convex_decomposition_keeps_a_cavity_hollow(tmp_path: Path) -> None:
    pytest.importorskip("vhacdx")
    graph = _open_box_graph()
    hull = _export(graph, tmp_path / "hull")
    assert _contacts_of_a_ball_in_the_cavity(hull) > 0  # MuJoCo's hull fills the shelf
    parts = _export(graph, tmp_path / "vhacd", collision="vhacd", vhacd_max_hulls=12)
    assert _contacts_of_a_ball_in_the_cavity(parts) == 0  # the pieces leave it empty
    root = ET.parse(parts).getroot()
    notes = {t.get("name"): t.get("data") for t in root.iter("text")}
    assert notes["collision:scene"] == "vhacd maxConvexHulls=12"
    n_pieces = int(notes["collision:part_shelf_body"].split(":")[1])
    assert 2 <= n_pieces <= 12
    visual = root.find(".//geom[@name='part_shelf_body']")
    assert visual.get("contype") == "0" and visual.get("conaffinity") == "0"


def _cabinet_with_a_drawer() -> SceneGraph:
    """The open-front shelf of ``_open_box_graph`` with a drawer front closing it: a
    panel 2 cm thick that slides out along -y by up to 0.3 m."""
    import dataclasses

    from physgraph_core.types import Joint

    graph = _open_box_graph()
    shelf = graph.objects[0]
    rng = np.random.default_rng(1)
    lo, hi = np.array([0.05, -0.02, 0.1]), np.array([0.55, 0.0, 0.5])
    panel = rng.uniform(lo, hi, (1200, 3))
    panel[:, 1] = np.where(rng.random(1200) < 0.5, lo[1], hi[1])
    drawer = dataclasses.replace(
        shelf.parts[0], id="shelf/drawer", label="drawer", points=panel,
        joint=Joint("prismatic", np.array([0.0, -1.0, 0.0]), np.array([0.3, -0.01, 0.3]),
                    (0.0, 0.3)))
    graph.objects[0] = dataclasses.replace(shelf, parts=[*shelf.parts, drawer])
    return graph


@pytest.mark.slow
def test_a_box_in_the_drawer_rides_along_when_the_drawer_is_pulled(tmp_path: Path) -> None:
    pytest.importorskip("vhacdx")
    xml = _export(_cabinet_with_a_drawer(), tmp_path, actuators="position", collision="vhacd")
    root = ET.parse(xml).getroot()
    names = {g.get("name") for g in root.iter("geom")}
    assert {f"part_shelf_drawer_{w}" for w in ("bottom", "side_a", "side_b", "back")} <= names
    # a 4 cm box on the drawer's bottom, pulled out with it at a gripper's pace (0.1 m/s)
    model = mujoco.MjModel.from_xml_path(str(xml))
    act = model.actuator("act_part_shelf_drawer").id
    assert drawer_bottoms(model) == {act: model.geom("part_shelf_drawer_bottom").id}
    box, drawer = pull_a_box_in_the_drawer(xml, act)
    assert drawer[1] == pytest.approx(-0.3, abs=0.01)  # the drawer came out its travel
    assert box[1] == pytest.approx(-0.3, abs=0.03)  # and the box with it
    assert abs(box[0]) < 0.02 and abs(box[2]) < 0.01  # on its bottom, not tipped out
    assert rides_along(box, drawer)
    assert not rides_along(np.zeros(3), drawer)  # a box left behind does not count


def test_an_object_with_nothing_mapped_under_it_rests_on_a_pad(tmp_path: Path) -> None:
    """The box of the synthetic scene, its table taken away (its support was not mapped):
    it gets a support pad under its footprint, rests there and can be picked up; without
    pads it stays fixed where the graph put it, since it would fall."""
    graph = synthetic_graph()
    box = graph.objects[2]
    graph = SceneGraph([graph.objects[0], box], provenance=graph.provenance)
    xml = _export(graph, tmp_path / "pads")
    root = ET.parse(xml).getroot()
    body = next(b for b in root.iter("body") if b.get("name") == "obj_2")
    assert body.find("freejoint") is not None
    notes = {t.get("name"): t.get("data") for t in root.iter("text")}
    assert notes["support:obj_2"].startswith("inferred pad")
    model = mujoco.MjModel.from_xml_path(str(xml))
    pad = model.geom("support_obj_2").id
    assert int(model.geom_bodyid[pad]) == 0  # static, in the world
    assert settle_moves(model, 2.0).max() < 0.01
    assert lift_with_weld(xml, "obj_2", 0.1) == pytest.approx(0.1, abs=0.01)
    root = ET.parse(_export(graph, tmp_path / "none", support_pads=False)).getroot()
    body = next(b for b in root.iter("body") if b.get("name") == "obj_2")
    assert body.find("freejoint") is None and "support" not in ET.tostring(root).decode()
    assert np.allclose(np.array(body.get("pos").split(), float), box.aabb.center)


def _urdf_export(graph: SceneGraph, out: Path, **cfg: object) -> Path:
    load_registry().create("exporter", {"name": "urdf", **cfg}, "exporter.urdf").export(graph, out)
    return out / "urdf" / "scene.urdf"


def test_urdf_drawer_walls_are_where_the_mjcf_puts_them(tmp_path: Path) -> None:
    import json

    import yourdfpy

    graph = _cabinet_with_a_drawer()
    model = mujoco.MjModel.from_xml_path(str(_export(graph, tmp_path)))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    urdf = _urdf_export(graph, tmp_path)
    robot = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_collision_scene_graph=False)
    link = robot.link_map["part_shelf_drawer"]
    boxes = [c for c in link.collisions if c.geometry.box is not None]
    assert len(boxes) == 4 and len(link.visuals) == 1  # the walls collide; the front is seen
    world = robot.get_transform("part_shelf_drawer", "world")
    for wall in ("bottom", "side_a", "side_b", "back"):
        g = model.geom(f"part_shelf_drawer_{wall}").id
        # the box's reach along each world axis: position, sizes and orientation at once
        reach = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]
        hits = [world @ c.origin for c in boxes
                if np.allclose((world @ c.origin)[:3, 3], data.geom_xpos[g], atol=1e-6)
                and np.allclose(np.abs((world @ c.origin)[:3, :3]) @ (c.geometry.box.size / 2),
                                reach, atol=1e-6)]
        assert len(hits) == 1, wall
    names = json.loads((urdf.parent / "names.json").read_text())
    assert names["part_shelf_drawer"]["walls"] == "4"
    assert "walls" not in names["part_shelf_body"]
    flat = _urdf_export(graph, tmp_path / "none", drawer_walls=False)
    assert "box" not in flat.read_text()


@pytest.mark.slow
def test_urdf_collision_is_the_convex_pieces_and_the_visual_the_mesh(tmp_path: Path) -> None:
    import json

    import yourdfpy

    pytest.importorskip("vhacdx")
    urdf = _urdf_export(_open_box_graph(), tmp_path, collision="vhacd", vhacd_max_hulls=12)
    robot = yourdfpy.URDF.load(str(urdf), load_meshes=True, build_collision_scene_graph=False)
    link = robot.link_map["part_shelf_body"]
    meshes = [c.geometry.mesh.filename for c in link.collisions]
    assert 2 <= len(meshes) <= 12 and all("_c" in m for m in meshes)
    assert [v.geometry.mesh.filename for v in link.visuals] == ["meshes/part_shelf_body.stl"]
    assert all((urdf.parent / m).is_file() for m in meshes)
    note = json.loads((urdf.parent / "names.json").read_text())["part_shelf_body"]["collision"]
    assert note == f"vhacd maxConvexHulls=12: {len(meshes)} pieces"
    with pytest.raises(Exception, match="collision must be one of"):
        _urdf_export(_open_box_graph(), tmp_path / "bad", collision="coacd")


def test_flat_convex_pieces_are_dropped_before_mujoco_sees_them() -> None:
    import trimesh

    from physgraph_plugins.exporters.mujoco_mjcf import solid_pieces

    box = trimesh.creation.box(extents=(0.1, 0.2, 0.05))
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
                           faces=[[0, 1, 2], [1, 3, 2]], process=False)  # coplanar
    sliver = trimesh.creation.box(extents=(0.1, 0.2, 1e-6))
    assert solid_pieces([box, flat, sliver]) == [box]
    assert solid_pieces([]) == []
