"""Part masses: the pipeline splits an object's mass by material and occupancy, the
ground truth of generated scenes has each part's mass, the metric scores the split, and
the MuJoCo export takes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from physgraph_core.metrics import evaluate
from physgraph_core.metrics.parts import PartMatch
from physgraph_core.metrics.mass import part_mass_metrics
from physgraph_core.pipeline.drawers import drawer_wall_area
from physgraph_core.pipeline.material_field import split_mass
from physgraph_core.pipeline.params import PipelineParams
from physgraph_core.pipeline.run import Components, build_scene_graph
from physgraph_core.registry import load_registry
from physgraph_core.scene_io import graph_to_dict, load_graph
from physgraph_core.testing.synthetic import synthetic_graph
from physgraph_core.types import AABB, Joint, Material, ObjectNode, PartNode
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

WOOD = Material("wood", 1.1e10, 0.3, 700.0, "test")


def test_a_closed_shell_gives_its_unseen_faces_to_the_body() -> None:
    # seen: body 4 kg, door 3 kg; the closed box makes the object 20 kg
    masses = split_mass(20.0, np.array([4.0, 3.0]), body=0, body_rest=True)
    assert masses.tolist() == pytest.approx([17.0, 3.0])
    # an open field scales every share alike
    assert split_mass(14.0, np.array([4.0, 3.0]), 0, False).tolist() == pytest.approx([8.0, 6.0])
    # nothing seen: equal shares of an open field; a closed shell's body takes it all
    assert split_mass(6.0, np.zeros(3), 0, False).tolist() == pytest.approx([2.0, 2.0, 2.0])
    assert split_mass(6.0, np.zeros(3), 0, True).tolist() == pytest.approx([6.0, 0.0, 0.0])
    # the others alone exceed the object (a field that disagrees with itself): scaled
    assert split_mass(5.0, np.array([1.0, 9.0]), 0, True).sum() == pytest.approx(5.0)


def test_a_drawer_counts_the_box_behind_its_front() -> None:
    """A 0.5 x 0.4 m front sliding 0.3 m out along its normal is a box 0.3 m deep: bottom
    0.3 x 0.48, sides 2 x 0.3 x 0.266, back 0.266 x 0.48 (walls inset 1 cm, 70 % high)."""
    rng = np.random.default_rng(0)
    front = rng.uniform([0.05, -0.02, 0.1], [0.55, 0.0, 0.5], (2000, 3))
    front[[0, 1], :] = [[0.05, -0.02, 0.1], [0.55, 0.0, 0.5]]  # its corners
    drawer = PartNode("d", "drawer", Joint("prismatic", np.array([0.0, -1.0, 0.0]),
                                           np.array([0.3, -0.01, 0.3]), (0.0, 0.3)),
                      WOOD, points=front)
    up = np.array([0.0, 0.0, 1.0])
    assert drawer_wall_area(drawer, up) == pytest.approx(0.144 + 0.1596 + 0.12768, rel=1e-6)
    # the same panel sliding sideways (a sliding door) has no box behind it
    door = PartNode("s", "door", Joint("prismatic", np.array([1.0, 0.0, 0.0]),
                                       np.array([0.3, -0.01, 0.3]), (0.0, 0.3)),
                    WOOD, points=front)
    assert drawer_wall_area(door, up) == 0.0
    assert drawer_wall_area(PartNode("b", "body", None, WOOD, points=front), up) == 0.0


def _obj(oid: str, masses: list[float | None]) -> ObjectNode:
    parts = [PartNode(f"{oid}.{i}", "door" if i else "body", None, WOOD, mass_kg=m)
             for i, m in enumerate(masses)]
    return ObjectNode(oid, "cabinet", AABB(np.zeros(3), np.ones(3)), 10.0, parts)


def test_part_mass_metric_counts_parts_within_2x_and_missing_predictions() -> None:
    pred = _obj("p", [8.0, 0.9, None])
    gt = _obj("g", [5.0, 3.0, 1.0])  # 8/5 within 2x; 0.9/3 not; the third has no prediction
    matches = [PartMatch(f"p.{i}", f"g.{i}", "location", 0.0) for i in range(3)]
    out = part_mass_metrics([(pred, gt)], {"g": matches})
    assert out["n_evaluated"] == 3 and out["n_missing_pred"] == 1
    assert out["n_within_2x"] == 1 and out["within_2x"] == pytest.approx(1 / 3)
    assert out["alde"] == pytest.approx(np.mean([abs(np.log(8 / 5)), abs(np.log(0.9 / 3))]))
    # a GT part without a mass (an older ground truth) is not scored
    gt.parts[2].mass_kg = None
    assert part_mass_metrics([(pred, gt)], {"g": matches})["n_evaluated"] == 2


def test_generated_ground_truth_has_part_masses_summing_to_the_object(small_scene: Path) -> None:
    gt = load_graph(small_scene / "gt" / "scene_graph.json")
    for obj in gt.objects:
        masses = [p.mass_kg for p in obj.parts]
        assert all(m is not None and m > 0 for m in masses), obj.label
        assert sum(masses) == pytest.approx(obj.mass_kg, rel=1e-6), obj.label


@pytest.fixture(scope="module")
def demo_graph(small_scene: Path):
    reg = load_registry()
    src = SceneFolderSource(SceneFolderConfig(path=str(small_scene)))
    comps = Components(reg.create("detector", {"name": "geometric"}),
                       reg.create("embedder", {"name": "color_hist"}),
                       reg.create("map", {"name": "gaussian"}),
                       reg.create("part_segmenter", {"name": "geometric"}),
                       reg.create("reasoner", {"name": "rules"}))
    return build_scene_graph(src, comps, PipelineParams(), progress=False)


def test_the_pipeline_splits_each_object_mass_over_its_parts(demo_graph, small_scene: Path) -> None:
    assert demo_graph.objects
    for obj in demo_graph.objects:
        if not obj.parts or obj.mass_kg <= 0:
            continue
        masses = [p.mass_kg for p in obj.parts]
        assert all(m is not None and m >= 0 for m in masses), obj.label
        assert sum(masses) == pytest.approx(obj.mass_kg, rel=1e-6), obj.label
        body = [p.mass_kg for p in obj.parts if p.label == "body"]
        moving = [p.mass_kg for p in obj.parts if p.joint is not None]
        if body and moving:  # a door is a panel, not heavier than the carcass it hangs on
            assert max(moving) < body[0], obj.label
    gt = load_graph(small_scene / "gt" / "scene_graph.json")
    parts = evaluate(demo_graph, gt)["mass"]["parts"]
    assert parts["n_evaluated"] >= 1 and parts["n_missing_pred"] == 0
    assert 0.0 <= parts["within_2x"] <= 1.0
    # the part masses survive the JSON file
    assert [p.get("mass_kg") for o in graph_to_dict(demo_graph)["objects"] for p in o["parts"]] \
        == [p.mass_kg for o in demo_graph.objects for p in o.parts]


def test_the_mujoco_export_takes_the_graph_part_masses(tmp_path: Path) -> None:
    mujoco = pytest.importorskip("mujoco")
    graph = synthetic_graph()
    cab = graph.objects[0]  # body, door, drawer, handle; 30 kg
    for p, m in zip(cab.parts, (23.5, 4.0, 2.0, 0.5)):
        p.mass_kg = m
    exporter = load_registry().create("exporter", {"name": "mujoco"}, "exporter.mujoco")
    exporter.export(graph, tmp_path)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "mujoco" / "scene.xml"))
    mass = {model.body(b).name: float(model.body_mass[b]) for b in range(model.nbody)}
    assert mass["part_0_1"] == pytest.approx(4.0)  # the door body: the door alone
    assert mass["part_0_2"] in (pytest.approx(2.0), pytest.approx(2.5))  # drawer (+ handle)
    assert mass["obj_0"] + mass["part_0_1"] + mass["part_0_2"] == pytest.approx(30.0)
