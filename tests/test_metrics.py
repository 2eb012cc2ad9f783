"""The paper's metrics on hand-worked cases (arithmetic in the comments), a perfect
prediction scoring perfectly in every section, and ``physgraph eval`` end to end."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.cli.main import main as cli_main
from physgraph_core.errors import InputError
from physgraph_core.metrics import (
    AffordanceQuery,
    evaluate,
    evaluate_run,
    PartVisibility,
    load_ground_truth,
    load_prediction,
)
from physgraph_core.metrics.affordance import affordance_metrics
from physgraph_core.metrics.labels import in_top_k, lexical_similarity, normalise_label
from physgraph_core.metrics.mass import mass_errors, mass_metrics
from physgraph_core.metrics.objects import match_objects
from physgraph_core.metrics.pooled import pool_metrics
from physgraph_core.metrics.segmentation import confusion_matrix, scores_from_confusion
from physgraph_core.metrics.voxels import voxel_iou, voxel_iou_matrix
from physgraph_core.point_sets import PointSets, save_points
from physgraph_core.scene_io import save_graph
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

WOOD = Material("wood", 1.0e10, 0.3, 700.0)
V = 0.02  # the default voxel size


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> AABB:
    return AABB(np.array(lo, dtype=float), np.array(hi, dtype=float))


def obj(oid: str, label: str, lo: tuple[float, float, float] = (0, 0, 0),
        hi: tuple[float, float, float] = (1, 1, 1), mass: float = 1.0,
        parts: list[PartNode] | None = None, **kw: object) -> ObjectNode:
    node = ObjectNode(oid, label, box(lo, hi), mass, parts=parts or [])
    for key, value in kw.items():
        setattr(node, key, value)
    return node


def part(pid: str, label: str, joint: Joint | None = None,
         points: np.ndarray | None = None) -> PartNode:
    return PartNode(pid, label, joint, WOOD, points=points)


def revolute(origin: tuple[float, float, float], axis: tuple[float, float, float]) -> Joint:
    return Joint("revolute", np.array(axis, float), np.array(origin, float), (0.0, 1.5))


def prismatic(origin: tuple[float, float, float], axis: tuple[float, float, float]) -> Joint:
    return Joint("prismatic", np.array(axis, float), np.array(origin, float), (0.0, 0.4))


def voxels(*cells: tuple[int, int, int]) -> np.ndarray:
    """One point at the centre of each named 2 cm voxel (no floor() boundary cases)."""
    return (np.array(cells, dtype=float) + 0.5) * V


def grid(lo: tuple[float, float, float], hi: tuple[float, float, float],
         step: float = 0.05) -> np.ndarray:
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


# --- labels -------------------------------------------------------------------------------


def test_label_normalisation_and_lexical_similarity() -> None:
    assert normalise_label("  Kitchen_Cabinet-Door ") == "kitchen cabinet door"
    assert lexical_similarity("Top_Drawer", "top drawer") == 1.0
    # tokens {top, drawer} vs {drawer}: |∩| = 1, |∪| = 2 -> 0.5
    assert lexical_similarity("top drawer", "drawer") == 0.5
    assert lexical_similarity("mug", "cup") == 0.0


def test_top_k_ties_count_against() -> None:
    vocab = ["cabinet", "door", "table"]
    # "cabinet door" vs cabinet: 1/2, vs door: 1/2, vs table: 0 -> door ties with cabinet,
    # so its conservative rank is 2: not within top 1, within top 2
    assert not in_top_k("cabinet door", "door", vocab, 1)
    assert in_top_k("cabinet door", "door", vocab, 2)
    # similarity 0 never recalls, even when K covers the whole vocabulary
    assert not in_top_k("chair", "table", vocab, 3)
    # exact match is rank 1
    assert in_top_k("Door", "door", vocab, 1)


# --- objects ------------------------------------------------------------------------------


def test_object_matching_keeps_pairs_with_iou_at_least_0_1() -> None:
    gt = [obj("a", "x", (0, 0, 0), (1, 1, 1)), obj("b", "y", (5, 0, 0), (6, 1, 1))]
    # pred 0 overlaps a on [0.5, 1] x [0, 1]^2: inter 0.5, union 1 + 1 - 0.5 = 1.5 -> 1/3
    # pred 1 overlaps b on [5.9, 6]: inter 0.1, union 1.9 -> 0.0526 < 0.1 -> not matched
    pred = [obj("p", "x", (0.5, 0, 0), (1.5, 1, 1)), obj("q", "y", (5.9, 0, 0), (6.9, 1, 1))]
    pairs = match_objects(pred, gt)
    assert [(m.pred, m.gt) for m in pairs] == [(0, 0)]
    assert pairs[0].iou == pytest.approx(1 / 3)


# --- segmentation -------------------------------------------------------------------------


def test_semantic_segmentation_hand_worked() -> None:
    # 10 GT points on a line 1 m apart: x = 0..5 chair (6 points), x = 6..9 table (4).
    gt_xyz = np.array([[x, 0.0, 0.0] for x in range(10)])
    gt_labels = ["chair"] * 6 + ["table"] * 4
    # predictions on x = 0..8; x = 5 (a chair) predicted as table; nothing within 5 cm of
    # x = 9 -> unlabelled
    pred_xyz = gt_xyz[:9]
    pred_labels = ["chair"] * 5 + ["table"] * 4
    classes, conf = confusion_matrix(gt_xyz, gt_labels, pred_xyz, pred_labels, 0.05)
    assert classes == ["chair", "table"]
    #                 chair table unlabelled
    assert conf.tolist() == [[5, 1, 0],   # chair row: 6 points
                             [0, 3, 1]]   # table row: 4 points
    s = scores_from_confusion(conf)
    # IoU chair = 5 / (6 + 5 - 5) = 5/6; IoU table = 3 / (4 + 4 - 3) = 3/5
    assert s["iou"] == pytest.approx([5 / 6, 3 / 5])
    assert s["miou"] == pytest.approx((5 / 6 + 3 / 5) / 2)  # = 43/60
    assert s["fmiou"] == pytest.approx(0.6 * 5 / 6 + 0.4 * 3 / 5)  # = 0.74
    assert s["macc"] == pytest.approx((5 / 6 + 3 / 4) / 2)  # = 19/24
    assert s["facc"] == pytest.approx(8 / 10)
    # without a distance limit (ConceptGraphs) x = 9 takes x = 8's label: table row 0 4 0
    _, conf_inf = confusion_matrix(gt_xyz, gt_labels, pred_xyz, pred_labels, None)
    assert conf_inf.tolist() == [[5, 1, 0], [0, 4, 0]]


def test_prediction_with_a_non_gt_label_is_unlabelled() -> None:
    gt_xyz = np.zeros((2, 3)) + [[0, 0, 0], [1, 0, 0]]
    # the point at x = 1 is predicted "sofa", not a GT class -> unlabelled, no FP
    _, conf = confusion_matrix(gt_xyz, ["chair", "table"], gt_xyz, ["Chair", "sofa"])
    assert conf.tolist() == [[1, 0, 0], [0, 0, 1]]
    s = scores_from_confusion(conf)
    assert s["miou"] == pytest.approx(0.5) and s["facc"] == pytest.approx(0.5)


def test_instance_iou_hungarian_mean_over_gt() -> None:
    gt = SceneGraph([obj("a", "x"), obj("b", "y", (3, 0, 0), (4, 1, 1))])
    pred = SceneGraph([obj("p", "x")])
    gt_pts = PointSets(objects={"a": voxels((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)),
                                "b": voxels((100, 0, 0))})
    # pred shares 2 of a's 4 voxels and adds 2 more: IoU = 2 / 6 = 1/3; b unmatched = 0
    pred_pts = PointSets(objects={"p": voxels((0, 0, 0), (1, 0, 0), (9, 0, 0), (9, 1, 0))})
    m = evaluate(pred, gt, pred_pts, gt_pts)["segmentation"]
    assert m["instance_mean_iou"] == pytest.approx((1 / 3 + 0) / 2)


def test_voxel_iou_matrix_matches_pairwise() -> None:
    a = voxels((0, 0, 0), (1, 0, 0))
    b = voxels((1, 0, 0), (2, 0, 0), (3, 0, 0))
    assert voxel_iou(a, b) == pytest.approx(1 / 4)  # 1 shared of 4 occupied
    np.testing.assert_allclose(voxel_iou_matrix([a, b], [b]), [[0.25], [1.0]])
    assert voxel_iou(np.zeros((0, 3)), np.zeros((0, 3))) == 0.0


# --- mass ---------------------------------------------------------------------------------


def test_mass_metrics_hand_worked() -> None:
    # p = [2, 5], g = [1, 10]: ADE = (1 + 5) / 2 = 3; ALDE = (ln 2 + ln 2) / 2 = ln 2;
    # APE = (1/1 + 5/10) / 2 = 0.75; MnRE = (min(2, 1/2) + min(1/2, 2)) / 2 = 0.5
    m = mass_errors([2.0, 5.0], [1.0, 10.0])
    assert m["ade"] == pytest.approx(3.0)
    assert m["alde"] == pytest.approx(math.log(2))
    assert m["ape"] == pytest.approx(0.75)
    assert m["mnre"] == pytest.approx(0.5)
    assert m["n_evaluated"] == 2 and m["n_invalid_pred"] == 0


def test_mass_point_estimate_is_the_stated_mass_else_the_range_mean() -> None:
    # mass 8 with a range (1, 3): scored at 8; truth 4 -> ALDE = ln 2
    stated = obj("p", "x", mass=8.0, mass_range_kg=(1.0, 3.0))
    # range only (mass 0): scored at the mean 2; truth 4 -> ALDE = ln 2
    range_only = obj("r", "z", mass=0.0, mass_range_kg=(1.0, 3.0))
    zero = obj("q", "y", mass=0.0)
    m = mass_metrics([(stated, obj("a", "x", mass=4.0)), (range_only, obj("c", "z", mass=4.0)),
                      (zero, obj("b", "y", mass=1.0))])
    assert m["ade"] == pytest.approx((4.0 + 2.0) / 2)
    assert m["alde"] == pytest.approx(math.log(2))
    assert m["n_evaluated"] == 2 and m["n_invalid_pred"] == 1


# --- articulation -------------------------------------------------------------------------


def _art_scene(gt_joints: list[Joint], pred_joints: list[Joint]) -> dict[str, object]:
    """Part i of the prediction lies on GT part i (its points), whatever its joint."""
    def patch(i: int) -> np.ndarray:
        return grid((i, 5.0, 0.0), (i + 0.2, 5.2, 0.2))

    gt = SceneGraph([obj("1", "cabinet", parts=[part(f"g{i}", "door", j, patch(i))
                                                for i, j in enumerate(gt_joints)])])
    pred = SceneGraph([obj("1", "cabinet", parts=[part(f"p{i}", "door", j, patch(i))
                                                  for i, j in enumerate(pred_joints)])])
    return evaluate(pred, gt)["articulation"]


def test_parallel_hinges_4_cm_apart() -> None:
    # two vertical lines through (0, 0) and (0.04, 0): distance 0.04 m, angle 0
    a = _art_scene([revolute((0, 0, 0), (0, 0, 1))], [revolute((0.04, 0, 0.5), (0, 0, -1))])
    assert a["hinge_min_distance_m"] == pytest.approx(0.04)
    assert a["orientation_error_deg"] == pytest.approx(0.0, abs=1e-6)
    assert a["joint_type_accuracy"] == 1.0 and a["n_pred"] == a["n_gt"] == 1


def test_skew_hinge_at_90_degrees() -> None:
    # z axis through the origin vs x axis through (0, 0.3, 0): common normal is y,
    # distance |(0, 0.3, 0) . y| = 0.3 m; angle between z and x = 90 deg
    a = _art_scene([revolute((0, 0, 0), (0, 0, 1))], [revolute((0, 0.3, 0), (2, 0, 0))])
    assert a["hinge_min_distance_m"] == pytest.approx(0.3)
    assert a["orientation_error_deg"] == pytest.approx(90.0)


def test_prismatic_has_orientation_error_only_and_missed_joints_lower_the_recall() -> None:
    # GT: a drawer sliding along -y and a door; pred: only the drawer, sliding along x
    # (same origin -> matched). OE = 90 deg; no revolute pair -> no MD;
    # joint accuracy = 1 correct / 1 predicted joint; recall = 1 / 2 GT joints
    a = _art_scene([prismatic((0, 0, 0), (0, -1, 0)), revolute((3, 3, 0), (0, 0, 1))],
                   [prismatic((0, 0, 0), (1, 0, 0))])
    assert a["orientation_error_deg"] == pytest.approx(90.0)
    assert a["hinge_min_distance_m"] is None
    assert a["joint_type_accuracy"] == 1.0
    assert a["joint_type_recall"] == pytest.approx(0.5)
    assert (a["n_gt"], a["n_pred"], a["n_matched"]) == (2, 1, 1)


def test_a_joint_on_a_part_that_does_not_move_lowers_the_accuracy_not_the_recall() -> None:
    # the paper's Joint Acc. is over Pred #: a side panel read as a door is a wrong joint
    door = grid((0, -0.02, 0), (0.5, 0.0, 1.0), 0.02)
    side = grid((0.6, -0.5, 0), (0.62, 0.0, 1.0), 0.02)
    gt = SceneGraph([obj("1", "cabinet", parts=[
        part("g0", "door", revolute((0, 0, 0), (0, 0, 1)), door),
        part("g1", "body", None, side)])])
    pred = SceneGraph([obj("1", "cabinet", parts=[
        part("p0", "door", revolute((0, 0, 0), (0, 0, 1)), door),
        part("p1", "door", revolute((0.6, 0, 0), (0, 0, 1)), side)])])
    a = evaluate(pred, gt)["articulation"]
    assert (a["n_pred"], a["n_matched"], a["n_type_correct"]) == (2, 1, 1)
    assert a["joint_type_accuracy"] == pytest.approx(0.5)
    assert a["joint_type_recall"] == 1.0


def test_wrong_joint_type_is_matched_but_not_accurate() -> None:
    a = _art_scene([revolute((0, 0, 0), (0, 0, 1))], [prismatic((0.1, 0, 0), (0, 0, 1))])
    assert a["n_matched"] == 1 and a["joint_type_accuracy"] == 0.0


def test_joints_are_paired_by_the_parts_they_move_not_by_nearest_axis_lines() -> None:
    # GT: a door hinged at x = 0 and a knob at x = 0.45 turning about y. Pred: the same
    # two parts (same points), the door hinged on the wrong edge (x = 0.44, its line
    # passes 1 cm from the knob's axis) and the knob's axis 5 cm high. Pairing the axis
    # lines would cross them (0.01 + 0.45 < 0.44 + 0.05); the parts pair door with door.
    door_pts, knob_pts = grid((0, -0.02, 0), (0.5, 0.0, 1.0), 0.02), grid((0.43, -0.06, 0.48),
                                                                    (0.47, -0.02, 0.52), 0.01)
    gt = SceneGraph([obj("1", "cabinet", parts=[
        part("g0", "door", revolute((0, 0, 0), (0, 0, 1)), door_pts),
        part("g1", "knob", revolute((0.45, 0, 0.5), (0, 1, 0)), knob_pts)])])
    pred = SceneGraph([obj("1", "cabinet", parts=[
        part("p0", "door", revolute((0.44, 0, 0), (0, 0, 1)), door_pts),
        part("p1", "knob", revolute((0.45, 0, 0.55), (0, 1, 0)), knob_pts)])])
    m = evaluate(pred, gt)
    assert {(j["pred"], j["gt"]) for j in m["matching"]["joints"]} == {("p0", "g0"), ("p1", "g1")}
    assert m["articulation"]["hinge_min_distance_m"] == pytest.approx((0.44 + 0.05) / 2)
    assert m["articulation"]["orientation_error_deg"] == pytest.approx(0.0, abs=1e-6)


def test_a_fixed_fragment_on_a_drawer_does_not_take_the_drawers_joint_match() -> None:
    # an over-segmented front: a fixed patch lies wholly on the GT drawer, the predicted
    # drawer 60 % on it (the rest on the body); the part matching pairs the drawer with
    # the patch, the joint matching pairs it with the predicted drawer
    drawer = grid((0, -0.02, 0.5), (0.6, 0.0, 0.7), 0.02)
    body = grid((0, -0.02, 0), (0.6, 0.0, 0.4), 0.02)
    gt = SceneGraph([obj("1", "cabinet", parts=[
        part("g0", "body", None, body), part("g1", "drawer", prismatic((0.3, 0, 0.6), (0, -1, 0)),
                                              drawer)])])
    patch = drawer[: len(drawer) // 2]
    moving = np.concatenate([drawer[: int(0.6 * len(drawer))], body[: int(0.4 * len(drawer))]])
    pred = SceneGraph([obj("1", "cabinet", parts=[
        part("p0", "top", None, patch),
        part("p1", "drawer", prismatic((0.3, 0, 0.6), (0, -1, 0)), moving)])])
    m = evaluate(pred, gt)
    assert {(x["pred"], x["gt"]) for x in m["matching"]["parts"]} >= {("p0", "g1")}
    assert [(j["pred"], j["gt"]) for j in m["matching"]["joints"]] == [("p1", "g1")]
    assert m["articulation"]["joint_type_accuracy"] == 1.0


def test_recall_over_observable_joints_leaves_out_parts_the_frames_never_showed() -> None:
    # GT: g0 a door the frames show, g1 a knob seen twice at 100 px of 640 x 480, g2 a
    # drawer never seen; pred: g0 right, a wrong type on g2
    gt = SceneGraph([obj("1", "cabinet", parts=[
        part("g0", "door", revolute((0, 0, 0), (0, 0, 1))),
        part("g1", "knob", revolute((3, 0, 0), (0, 1, 0))),
        part("g2", "drawer", prismatic((0, 3, 0), (0, 1, 0)))])])
    pred = SceneGraph([obj("1", "cabinet", parts=[
        part("p0", "door", revolute((0.02, 0, 0), (0, 0, 1))),
        part("p2", "door", revolute((0, 3, 0), (0, 0, 1)))])])
    vis = PartVisibility(640 * 480, {"g0": (40, 20000), "g1": (2, 100), "g2": (0, 0)})
    assert vis.observable() == {"g0"}
    assert vis.observable(min_share=0.0003, min_frames=2) == {"g0", "g1"}
    a = evaluate(pred, gt, gt_visibility=vis)["articulation"]
    assert a["joint_type_accuracy"] == pytest.approx(1 / 2)
    assert a["joint_type_recall"] == pytest.approx(1 / 3)
    assert (a["n_gt_observable"], a["n_type_correct_observable"]) == (1, 1)
    assert a["joint_type_recall_observable"] == 1.0
    assert "n_gt_observable" not in evaluate(pred, gt)["articulation"]
    pooled = pool_metrics([{"articulation": a}, {"articulation": a}])["articulation"]
    assert pooled["n_gt_observable"] == 2 and pooled["joint_type_recall_observable"] == 1.0


def test_part_visibility_file_is_read_and_checked(tmp_path: Path) -> None:
    run, scene = _write_dirs(tmp_path, {})
    vis = scene / "gt" / "part_visibility.json"
    vis.write_text(json.dumps({"version": 1, "image_px": 100,
                               "parts": {"102": {"frames": 3, "max_px": 50}}}))
    truth = load_ground_truth(scene)
    assert truth.visibility is not None and truth.visibility.parts == {"102": (3, 50)}
    vis.write_text(json.dumps({"version": 1, "image_px": 100, "parts": {"102": {"frames": "3"}}}))
    with pytest.raises(InputError, match=r"part_visibility\.json.*parts/102"):
        load_ground_truth(scene)


# --- scene graph --------------------------------------------------------------------------


def test_object_recall_one_of_two() -> None:
    gt = SceneGraph([obj("1", "cabinet"), obj("2", "table", (3, 0, 0), (4, 1, 1))])
    # the cabinet is matched and named; nothing overlaps the table
    pred = SceneGraph([obj("a", "Cabinet"), obj("b", "table", (9, 0, 0), (10, 1, 1))])
    sg = evaluate(pred, gt, top_k=(1, 3))["scene_graph"]
    assert sg["objects"]["recall"] == {"1": 0.5, "3": 0.5}
    assert sg["objects"]["n_gt"] == 2


def test_object_recall_depends_on_label_rank() -> None:
    gt = SceneGraph([obj("1", "drawer"), obj("2", "table", (3, 0, 0), (4, 1, 1))])
    # GT vocabulary {drawer, table}. "table drawer" scores 1/2 against both: a tie, so
    # rank 2 for either -> "drawer" not in R@1 but in R@3; "table" exact -> rank 1
    pred = SceneGraph([obj("a", "table drawer"), obj("b", "table", (3, 0, 0), (4, 1, 1))])
    sg = evaluate(pred, gt, top_k=(1, 3))["scene_graph"]
    assert sg["objects"]["recall"] == {"1": 0.5, "3": 1.0}


def test_functional_element_recall() -> None:
    # GT cabinet: body (not functional), door (revolute -> functional), handle (label)
    gt_parts = [part("101", "body", points=grid((0, 0, 0), (1, 1, 1))),
                part("102", "door", revolute((0, 0, 0), (0, 0, 1)),
                     points=grid((0, -0.05, 0), (0.5, 0, 1))),
                part("103", "handle", points=grid((0.4, -0.1, 0.5), (0.45, -0.05, 0.6)))]
    gt = SceneGraph([obj("1", "cabinet", parts=gt_parts)])
    # pred: door found (same points); the handle found where it is but called "knob"
    # (similarity 0 -> never recalled)
    pred_parts = [part("p2", "door", revolute((0, 0, 0), (0, 0, 1)),
                       points=gt_parts[1].points),
                  part("p3", "knob", points=gt_parts[2].points)]
    pred = SceneGraph([obj("a", "cabinet", parts=pred_parts)])
    m = evaluate(pred, gt, top_k=(1, 3))
    sg = m["scene_graph"]
    assert sg["functional"]["n_gt"] == 2
    assert sg["functional"]["recall"] == {"1": 0.5, "3": 0.5}
    # all nodes: cabinet (hit) + door (hit) + handle (miss) = 2 / 3
    assert sg["nodes"]["recall"]["1"] == pytest.approx(2 / 3)
    assert {(p["pred"], p["gt"]) for p in m["matching"]["parts"]} == {("p2", "102"),
                                                                      ("p3", "103")}


def test_parts_match_by_point_overlap_before_centroids() -> None:
    # GT drawer: a 0.4 m deep box (front face at y = 0); GT handle: a small block on that
    # front. The prediction saw only the drawer's front face (y in [0, 0.01]).
    drawer = grid((0, 0, 0), (0.4, 0.4, 0.2), 0.02)
    handle = grid((0.16, -0.04, 0.08), (0.24, 0, 0.12), 0.01)
    front = drawer[drawer[:, 1] < 0.02]
    gt = SceneGraph([obj("1", "cabinet", parts=[
        part("102", "drawer", prismatic((0.2, 0.2, 0.1), (0, -1, 0)), points=drawer),
        part("103", "handle", points=handle)])])
    pred = SceneGraph([obj("a", "cabinet", parts=[part("d", "drawer", points=front)])])
    # centroids: front (0.2, 0.01, 0.1) is 0.03 m from the handle's (0.2, -0.02, 0.1) but
    # 0.19 m from the drawer's (0.2, 0.2, 0.1) -> a centroid rule would pick the handle.
    # Overlap: every front point is a drawer point (fraction 1); only the 8 of the 200
    # front points right behind the handle have a handle point within 2 cm (0.04)
    # -> the drawer is matched, by overlap
    m = evaluate(pred, gt)
    assert [(p["pred"], p["gt"], p["by"]) for p in m["matching"]["parts"]] == [
        ("d", "102", "point_overlap")]
    assert m["matching"]["parts"][0]["score"] == pytest.approx(1.0)


def test_edge_and_triplet_recall() -> None:
    table = obj("1", "table")
    mug = obj("2", "mug", (0.2, 0.2, 1), (0.3, 0.3, 1.1))
    lamp = obj("3", "lamp", (0.6, 0.6, 1), (0.8, 0.8, 1.5))
    gt = SceneGraph([table, mug, lamp], edges=[ObjectEdge("2", "1", "on"),
                                               ObjectEdge("3", "1", "on")])
    pred = copy.deepcopy(gt)
    # mug edge as in GT but worded "on top of" (vs vocabulary {on}: 1/3 > 0, rank 1);
    # lamp edge reversed: the edge counts, the triplet (direction) does not
    pred.edges = [ObjectEdge("2", "1", "on top of"), ObjectEdge("1", "3", "on")]
    sg = evaluate(pred, gt, top_k=(1,))["scene_graph"]
    assert sg["edges"]["recall"] == {"1": 1.0}      # 2 / 2
    assert sg["triplets"]["recall"] == {"1": 0.5}   # 1 / 2
    # an endpoint not recalled -> neither edge nor triplet
    pred.objects[1].label = "cup"
    sg = evaluate(pred, gt, top_k=(1,))["scene_graph"]
    assert sg["edges"]["recall"] == {"1": 0.5} and sg["triplets"]["recall"] == {"1": 0.0}


# --- affordance ---------------------------------------------------------------------------


def test_affordance_success_at_iou_0_25_and_below() -> None:
    gt_parts = {"102": voxels((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)),
                "103": voxels((0, 5, 0), (1, 5, 0), (2, 5, 0), (3, 5, 0))}
    pred_parts = {"p1": voxels((0, 0, 0)),                 # 1 of 4 -> IoU 1/4 = 0.25
                  "p2": voxels((0, 5, 0), (9, 9, 9))}      # 1 shared, union 5 -> 0.2
    queries = [AffordanceQuery("q0", "open the door", ("102",)),
               AffordanceQuery("q1", "pull the handle", ("103",)),
               AffordanceQuery("q2", "unanswered", ("102",))]
    m = affordance_metrics(queries, {"q0": ["p1"], "q1": ["p2"]}, pred_parts, gt_parts)
    assert [q["iou"] for q in m["queries"]] == pytest.approx([0.25, 0.2, 0.0])
    assert [q["success"] for q in m["queries"]] == [True, False, False]  # >= 0.25 passes
    assert m["success_rate"] == pytest.approx(1 / 3)
    assert m["mean_iou"] == pytest.approx((0.25 + 0.2) / 3)
    assert m["n_answered"] == 2


# --- perfect prediction -------------------------------------------------------------------


def _gt_scene() -> tuple[SceneGraph, PointSets, list[AffordanceQuery]]:
    cab_parts = [part("101", "body"), part("102", "door", revolute((0, -0.02, 0), (0, 0, 1))),
                 part("103", "drawer", prismatic((0.75, -0.02, 0.8), (0, -1, 0))),
                 part("104", "handle")]
    cabinet = obj("1", "cabinet", (0, -0.04, 0), (1, 0.5, 1), 30.0, cab_parts,
                  part_edges=[PartEdge("104", "102", "pull to open"),
                              PartEdge("102", "101", "hinged to")])
    table = obj("2", "table", (2, 0, 0), (3, 1, 0.75), 15.0)
    mug = obj("3", "mug", (2.4, 0.4, 0.75), (2.5, 0.5, 0.85), 0.3,
              [part("301", "body")])
    gt = SceneGraph([cabinet, table, mug], [ObjectEdge("3", "2", "on"),
                                            ObjectEdge("1", "2", "next to")])
    points = PointSets(
        objects={"1": grid((0, -0.04, 0), (1, 0.5, 1)), "2": grid((2, 0, 0), (3, 1, 0.75)),
                 "3": grid((2.4, 0.4, 0.75), (2.5, 0.5, 0.85), 0.02)},
        parts={"101": grid((0, 0, 0), (1, 0.5, 1)), "102": grid((0, -0.04, 0), (0.5, 0, 1)),
               "103": grid((0.5, -0.04, 0.6), (1, 0, 1)),
               "104": grid((0.4, -0.1, 0.5), (0.46, -0.04, 0.6), 0.02),
               "301": grid((2.4, 0.4, 0.75), (2.5, 0.5, 0.85), 0.02)})
    queries = [AffordanceQuery("q0", "open the door", ("102",), "1", "open"),
               AffordanceQuery("q1", "open the drawer by its handle", ("103", "104"), "1")]
    return gt, points, queries


def test_perfect_prediction_scores_perfectly_everywhere() -> None:
    gt, points, queries = _gt_scene()
    answers = {q.id: list(q.part_ids) for q in queries}
    m = evaluate(copy.deepcopy(gt), gt, copy.deepcopy(points), points, answers, queries,
                 top_k=(1, 3))
    assert m["objects"]["n_matched"] == m["objects"]["n_gt"] == 3
    assert m["objects"]["mean_iou"] == pytest.approx(1.0)
    seg = m["segmentation"]
    for key in ("miou", "fmiou", "macc", "facc", "instance_mean_iou"):
        assert seg[key] == pytest.approx(1.0), key
    assert m["mass"]["ade"] == pytest.approx(0.0) and m["mass"]["alde"] == pytest.approx(0.0)
    assert m["mass"]["ape"] == pytest.approx(0.0) and m["mass"]["mnre"] == pytest.approx(1.0)
    art = m["articulation"]
    assert art["joint_type_accuracy"] == 1.0 and art["n_pred"] == art["n_gt"] == 2
    assert art["hinge_min_distance_m"] == pytest.approx(0.0)
    assert art["orientation_error_deg"] == pytest.approx(0.0, abs=1e-6)
    sg = m["scene_graph"]
    assert (sg["functional"]["n_gt"], sg["edges"]["n_gt"]) == (3, 4)  # door, drawer, handle
    for key in ("objects", "functional", "nodes", "edges", "triplets"):
        assert sg[key]["recall"] == {"1": 1.0, "3": 1.0}, key
    assert m["affordance"]["success_rate"] == 1.0
    assert m["affordance"]["mean_iou"] == pytest.approx(1.0)
    assert m["matching"]["rules"]["object_iou_min"] == 0.1
    assert len(m["matching"]["objects"]) == 3 and len(m["matching"]["joints"]) == 2
    json.dumps(m)  # JSON-native throughout


def test_sections_without_their_inputs_are_left_out() -> None:
    gt, _, _ = _gt_scene()
    m = evaluate(copy.deepcopy(gt), gt)
    assert "segmentation" not in m and "affordance" not in m
    assert {"objects", "mass", "articulation", "scene_graph", "matching"} <= set(m)


# --- files and the CLI --------------------------------------------------------------------


def _write_dirs(tmp_path: Path, answers: dict[str, list[str]]) -> tuple[Path, Path]:
    gt, points, queries = _gt_scene()
    scene, run = tmp_path / "scene", tmp_path / "run"
    save_graph(gt, scene / "gt" / "scene_graph.json")
    save_points(scene / "gt" / "points.npz", points)
    (scene / "gt" / "affordances.json").write_text(json.dumps({"version": 1, "queries": [
        {"id": q.id, "query": q.query, "object_id": q.object_id, "part_ids": list(q.part_ids),
         "action": q.action} for q in queries]}))
    save_graph(gt, run / "scene_graph.json")
    save_points(run / "geometry.npz", points)
    (run / "affordances.json").write_text(json.dumps({"answers": [
        {"query_id": k, "query": "", "part_ids": v} for k, v in answers.items()]}))
    return run, scene


def test_eval_cli_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run, scene = _write_dirs(tmp_path, {"q0": ["102"]})  # q1 left unanswered
    rc = cli_main(["eval", str(run), "--gt", str(scene), "--top-k", "1", "3"])
    out = capsys.readouterr().out
    assert rc == 0
    m = json.loads((run / "metrics.json").read_text())
    assert m["segmentation"]["miou"] == pytest.approx(1.0)
    assert m["affordance"]["success_rate"] == pytest.approx(0.5)
    assert m["scene_graph"]["top_k"] == [1, 3]
    for title in ("3D semantic segmentation", "Mass estimation", "Articulation estimation",
                  "Scene graph recall", "Affordance"):
        assert title in out
    assert "100.00" in out and "50.00" in out  # fractions printed as percentages
    other = tmp_path / "elsewhere.json"
    assert cli_main(["eval", str(run), "--gt", str(scene), "--out", str(other)]) == 0
    assert json.loads(other.read_text())["scene_graph"]["top_k"] == [1, 3, 5]  # the default
    assert evaluate_run(run, scene)["objects"]["n_matched"] == 3


def test_eval_cli_bad_file_names_the_file_and_field(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    run, scene = _write_dirs(tmp_path, {})
    (run / "affordances.json").write_text(json.dumps({"answers": [{"query_id": "q0",
                                                                   "part_ids": "102"}]}))
    assert cli_main(["eval", str(run), "--gt", str(scene)]) == 2
    err = capsys.readouterr().err
    assert "affordances.json" in err and "answers[0].part_ids" in err
    assert "Traceback" not in err


def test_loaders_check_point_ids_and_queries(tmp_path: Path) -> None:
    run, scene = _write_dirs(tmp_path, {})
    save_points(run / "geometry.npz", PointSets(objects={"99": np.zeros((2, 3))}))
    with pytest.raises(InputError, match=r"geometry\.npz.*object/99"):
        load_prediction(run)
    (scene / "gt" / "affordances.json").write_text(json.dumps(
        {"version": 1, "queries": [{"id": "q0", "query": "x", "part_ids": ["777"]}]}))
    with pytest.raises(InputError, match=r"affordances\.json.*queries\[0\]\.part_ids"):
        load_ground_truth(scene)
    with pytest.raises(InputError, match="gt/scene_graph.json"):
        load_ground_truth(tmp_path / "nowhere")


def test_run_summary_reads_the_nested_metrics() -> None:
    from physgraph_core.cli.summary import headline

    gt, points, queries = _gt_scene()
    m = evaluate(copy.deepcopy(gt), gt, points, points, {}, queries)
    line = headline(m)
    assert "objects 3/3 matched" in line and "joint acc 100.0%" in line
    assert "mIoU 100.0%" in line and "R5 obj 100.0%" in line and "affordance 0.0%" in line
