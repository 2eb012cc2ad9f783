"""Tests of physgraph_core.scene_io: lossless round trips and errors that name the field."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any, Callable

import jsonschema
import numpy as np
import pytest

from physgraph_core.errors import InputError
from physgraph_core.scene_io import (
    SCHEMA_VERSION,
    graph_from_dict,
    graph_to_dict,
    load_graph,
    load_schema,
    save_graph,
    validate_graph_dict,
)
from physgraph_core.types import (
    AABB,
    Joint,
    Material,
    ObjectEdge,
    ObjectNode,
    PartEdge,
    PartNode,
    SceneGraph,
)

REPO = Path(__file__).resolve().parents[1]
WOOD = Material("wood", 1.1e10, 0.3, 600.0, source="table")
STEEL = Material("steel", 2.0e11, 0.29, 7850.0, source="vlm")


def make_graph() -> SceneGraph:
    """A graph using every serialized field, with numpy float32 values (as stages make)."""
    f32 = np.float32
    door = PartNode(
        id="p2", label="door <&\"'/>", material=WOOD,
        joint=Joint("revolute", np.array([0, 0, 1], f32), np.array([0.1, 0.2, 0.3], f32),
                    (f32(0.0), f32(1.7))),
        material_candidates=[(WOOD, 0.7), (STEEL, f32(0.3))],
        points=np.random.default_rng(0).random((10, 3)), confidence=f32(0.9),
    )
    drawer = PartNode(
        id="p3", label="drawer", material=STEEL,
        joint=Joint("prismatic", np.array([0.0, -1.0, 0.0]), np.array([1 / 3, 0.0, 0.1]),
                    (0.0, 0.35)),
    )
    body = PartNode(id="p1", label="body", joint=None, material=WOOD)
    cabinet = ObjectNode(
        id="1", label="cabinet", aabb=AABB(np.array([0, 0, 0], f32), np.array([0.6, 0.4, 0.8])),
        mass_kg=f32(31.7), parts=[body, door, drawer],
        part_edges=[PartEdge("p2", "p1", "door hinged to body")],
        mass_range_kg=(20.0, 45.5), feature=np.ones(8, f32), n_detections=12, keyframes=[3, 9],
    )
    table = ObjectNode(id="2", label="table", aabb=AABB(np.zeros(3), np.ones(3)), mass_kg=0.1)
    return SceneGraph(
        objects=[cabinet, table],
        edges=[ObjectEdge("1", "2", "next to", confidence=0.55)],
        provenance={"run": "abc", "up": np.array([0.0, 0.0, 1.0]), "n": np.int64(3),
                    "out": Path("/tmp/x"), "nested": {"t": (1, 2)}},
    )


def _no_numpy(value: Any) -> None:
    assert not isinstance(value, (np.generic, np.ndarray, tuple)), value
    if isinstance(value, dict):
        for v in value.values():
            _no_numpy(v)
    elif isinstance(value, list):
        for v in value:
            _no_numpy(v)


def test_round_trip_is_lossless() -> None:
    graph = make_graph()
    d1 = graph_to_dict(graph)
    _no_numpy(d1)
    assert d1["schema_version"] == SCHEMA_VERSION == "1.0"
    assert json.loads(json.dumps(d1)) == d1
    g2 = graph_from_dict(d1)
    assert graph_to_dict(g2) == d1
    cab = g2.objects[0]
    door = cab.parts[1]
    # float32 inputs come back as the exact same values, as float64
    assert door.joint is not None and door.joint.limits == (0.0, float(np.float32(1.7)))
    assert cab.mass_kg == float(np.float32(31.7))
    assert door.joint.origin.dtype == np.float64
    assert door.material_candidates[1] == (STEEL, float(np.float32(0.3)))
    assert cab.mass_range_kg == (20.0, 45.5) and cab.keyframes == [3, 9]
    assert cab.n_detections == 12 and cab.part_edges[0].description == "door hinged to body"
    assert g2.objects[1].mass_range_kg is None
    assert g2.edges[0] == ObjectEdge("1", "2", "next to", 0.55)
    # pipeline-only geometry is not serialized
    assert door.points is None and cab.feature is None and cab.gaussians is None
    assert g2.provenance["out"] == "/tmp/x" and g2.provenance["nested"] == {"t": [1, 2]}


def test_save_load_save_is_identical(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    save_graph(make_graph(), a)
    save_graph(load_graph(a), b)
    assert a.read_bytes() == b.read_bytes()
    assert graph_to_dict(load_graph(b)) == graph_to_dict(load_graph(a))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]  # no temp left


def test_saved_file_validates_with_jsonschema_directly(tmp_path: Path) -> None:
    path = save_graph(make_graph(), tmp_path / "scene_graph.json")
    schema = json.loads((REPO / "physgraph_core/schemas/scene_graph.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(json.loads(path.read_text()))


def test_docs_schema_is_the_packaged_schema() -> None:
    packaged = REPO / "physgraph_core/schemas/scene_graph.schema.json"
    docs = REPO / "docs/scene_graph.schema.json"
    assert docs.read_text(encoding="utf-8") == packaged.read_text(encoding="utf-8")
    assert load_schema() == json.loads(packaged.read_text())


def _set(path: list[Any], value: Any) -> Callable[[dict], None]:
    def mutate(d: dict) -> None:
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return mutate


def _delete(path: list[Any]) -> Callable[[dict], None]:
    def mutate(d: dict) -> None:
        node = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return mutate


JOINT = ["objects", 0, "parts", 1, "joint"]
BAD_CASES = [
    (_delete(["objects", 0, "mass_kg"]), "objects[0].mass_kg"),
    (_set([*JOINT, "type"], "screw"), "objects[0].parts[1].joint.type"),
    (_set([*JOINT, "axis"], [0.0, 0.0, 0.0]), "objects[0].parts[1].joint.axis"),
    (_set([*JOINT, "axis"], [0.0, 1.0]), "objects[0].parts[1].joint.axis"),
    (_set([*JOINT, "limits"], [1.0, 0.5]), "objects[0].parts[1].joint.limits"),
    (_set([*JOINT, "origin", 2], float("nan")), "objects[0].parts[1].joint.origin[2]"),
    (_delete(["objects", 0, "parts", 2, "joint"]), "objects[0].parts[2].joint"),
    (_set(["objects", 0, "parts", 0, "material", "poisson_ratio"], 0.7),
     "objects[0].parts[0].material.poisson_ratio"),
    (_set(["objects", 0, "parts", 0, "material", "density_kg_m3"], -1.0),
     "objects[0].parts[0].material.density_kg_m3"),
    (_set(["objects", 1, "mass_kg"], "heavy"), "objects[1].mass_kg"),
    (_set(["objects", 0, "aabb", "min"], [0, 0]), "objects[0].aabb.min"),
    (_set(["objects", 1, "id"], "1"), "objects[1].id"),
    (_set(["edges", 0, "target"], "99"), "edges[0].target"),
    (_set(["objects", 0, "part_edges", 0, "source"], "nope"), "objects[0].part_edges[0].source"),
    (_set(["schema_version"], "2.0"), "schema_version"),
    (_delete(["edges"]), "edges"),
]


@pytest.mark.parametrize(("mutate", "field"), BAD_CASES, ids=[c[1] + str(i)
                                                          for i, c in enumerate(BAD_CASES)])
def test_bad_graph_names_file_and_field(tmp_path: Path, mutate: Callable[[dict], None],
                                        field: str) -> None:
    d = graph_to_dict(make_graph())
    mutate(d)
    path = tmp_path / "bad_scene.json"
    path.write_text(json.dumps(d))
    with pytest.raises(InputError) as info:
        load_graph(path)
    assert info.value.field == field
    assert field in str(info.value) and str(path) in str(info.value)
    with pytest.raises(InputError, match="my-source"):
        graph_from_dict(d, source="my-source")


def test_save_refuses_an_invalid_graph(tmp_path: Path) -> None:
    graph = make_graph()
    joint = graph.objects[0].parts[2].joint
    assert joint is not None
    joint.axis = np.zeros(3)
    target = tmp_path / "g.json"
    with pytest.raises(InputError, match=r"objects\[0\]\.parts\[2\]\.joint\.axis"):
        save_graph(graph, target)
    assert not target.exists()


def test_valid_dict_passes_and_is_not_mutated() -> None:
    d = graph_to_dict(make_graph())
    before = copy.deepcopy(d)
    validate_graph_dict(d)
    graph_from_dict(d).provenance["run"] = "changed"
    assert d == before


def test_unreadable_files_name_the_file(tmp_path: Path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text('{"schema_version": "1.0",')
    with pytest.raises(InputError, match="broken.json"):
        load_graph(broken)
    with pytest.raises(InputError, match="missing.json"):
        load_graph(tmp_path / "missing.json")
    with pytest.raises(InputError, match="<root>"):
        graph_from_dict([1, 2])


def test_optional_fields_may_be_absent() -> None:
    minimal = {
        "schema_version": "1.0",
        "objects": [{"id": "a", "label": "box", "aabb": {"min": [0, 0, 0], "max": [1, 1, 1]},
                     "mass_kg": 2, "parts": [
                         {"id": "p", "label": "body", "joint": None,
                          "material": {"name": "wood", "youngs_modulus_pa": 1e10,
                                       "poisson_ratio": 0.3, "density_kg_m3": 600}}]}],
        "edges": [],
        "extra_future_field": {"ignored": True},
    }
    graph = graph_from_dict(minimal)
    part = graph.objects[0].parts[0]
    assert part.confidence == 1.0 and part.material.source == "" and graph.provenance == {}
    assert isinstance(graph.objects[0].mass_kg, float)


def test_a_graph_read_back_gets_its_part_points_from_the_geometry_file(tmp_path: Path) -> None:
    from physgraph_core.point_sets import attach_points, graph_points, load_points, save_points
    from physgraph_core.testing.synthetic import synthetic_graph

    graph = synthetic_graph()
    save_points(tmp_path / "geometry.npz", graph_points(graph))
    back = load_graph(save_graph(graph, tmp_path / "scene_graph.json"))
    assert all(p.points is None for o in back.objects for p in o.parts)
    assert attach_points(back, load_points(tmp_path / "geometry.npz")) is back
    for o, b in zip(graph.objects, back.objects):
        for p, q in zip(o.parts, b.parts):
            if p.points is None:
                assert q.points is None
            else:
                assert np.allclose(q.points, p.points, atol=1e-6)
