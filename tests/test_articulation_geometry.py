"""The geometry under the joints: dominant planes, the object's own axes, snapping, the
knob's supporting plane, part tracks, and the rule reasoner's cues for hinge side and
drawer versus door (moulded handles, knobs beside a door, fronts cut off, flat shelves)."""

from __future__ import annotations

import numpy as np
import pytest

from physgraph_core.geometry import dominant_plane, fit_plane
from physgraph_core.pipeline.articulation import (
    PartObservation,
    group_parts,
    lift_joint,
    object_extent,
    object_frame,
    snap_axis,
    support_normal,
)
from physgraph_core.types import AABB, Frame, Intrinsics, PartAnswer, PartView, ReasoningView
from tests.test_mass_and_parts import _part, _reason

UP = np.array([0.0, 0.0, 1.0])


def _two_faces(n_big: int, n_small: int, noise: float = 0.002) -> np.ndarray:
    """A drawer front (the x-z plane, ``n_big`` points) and its side wall (the y-z plane)."""
    rng = np.random.default_rng(0)
    front = np.c_[rng.uniform(0, 0.5, n_big), np.zeros(n_big), rng.uniform(0, 0.2, n_big)]
    side = np.c_[np.zeros(n_small), rng.uniform(0, 0.4, n_small), rng.uniform(0, 0.2, n_small)]
    return np.r_[front, side] + rng.normal(0, noise, (n_big + n_small, 3))


def test_dominant_plane_is_the_larger_face_where_least_squares_tilts_between_them() -> None:
    pts = _two_faces(1500, 900)
    normal, d, inliers = dominant_plane(pts, threshold=0.01)
    assert abs(normal @ [0, 1, 0]) > np.cos(np.radians(1.0))
    assert inliers.sum() == pytest.approx(1500, rel=0.05)
    ls_normal, _, _ = fit_plane(pts)
    assert abs(ls_normal @ [0, 1, 0]) < np.cos(np.radians(10.0))  # why RANSAC is needed
    again = dominant_plane(pts, threshold=0.01)  # seeded: the same plane every time
    np.testing.assert_array_equal(again[0], normal)
    np.testing.assert_array_equal(again[2], inliers)


def test_dominant_plane_falls_back_to_least_squares_on_too_few_points() -> None:
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    normal, _, inliers = dominant_plane(pts, min_inliers=10)
    np.testing.assert_allclose(np.abs(normal), [0, 0, 1], atol=1e-9)
    assert inliers.all()


def _face(heading_deg: float, area: float = 1.0, tilt: float = 0.0) -> PartView:
    h = np.radians(heading_deg)
    n = np.array([np.cos(h), np.sin(h), tilt])
    n = n / np.linalg.norm(n)
    return _part(0, [0, 0, 0], n, (area, 1.0))


def _heading(axes: np.ndarray) -> float:
    """The frame's heading modulo 90 degrees, in degrees."""
    return float(np.degrees(np.arctan2(axes[1, 0], axes[0, 0]))) % 90.0


def test_object_frame_is_the_heading_its_faces_agree_on_modulo_90_degrees() -> None:
    faces = [_face(20.0, 1.0), _face(110.0, 0.6), _face(-70.0, 0.3)]
    axes = object_frame(faces, UP)
    assert axes is not None
    assert _heading(axes) == pytest.approx(20.0, abs=0.5)
    np.testing.assert_allclose(axes[:, 2], UP)
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-9)
    # a door open at 45 degrees, even a large one, does not pull the heading
    with_door = object_frame(faces + [_face(65.0, 0.8)], UP)
    assert _heading(with_door) == pytest.approx(20.0, abs=0.5)
    # level patches (tops) do not vote
    assert _heading(object_frame(faces + [_face(45.0, 5.0, tilt=10.0)], UP)) == pytest.approx(20.0, abs=0.5)


def test_object_frame_is_none_for_a_round_object_or_no_upright_face() -> None:
    round_faces = [_face(h, 1.0) for h in np.arange(0.0, 90.0, 9.0)]
    assert object_frame(round_faces, UP) is None
    assert object_frame([_face(0.0, 1.0, tilt=10.0)], UP) is None


def test_object_extent_is_the_size_along_the_object_axes() -> None:
    rng = np.random.default_rng(1)
    box = rng.uniform([-0.3, -0.1, 0], [0.3, 0.1, 0.8], (4000, 3))
    a = np.radians(30.0)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    axes = object_frame([_face(30.0), _face(120.0)], UP)
    ext = object_extent(box @ R.T, axes)
    # 2nd to 98th percentile of uniform points: 96 % of each side
    np.testing.assert_allclose(np.sort(ext[:2]), [0.192, 0.576], atol=0.01)
    assert ext[2] == pytest.approx(0.768, abs=0.01)
    assert object_extent(box, None) is None


def test_snap_axis_goes_to_the_nearest_object_axis_within_its_tolerance() -> None:
    axes = object_frame([_face(20.0), _face(110.0)], UP)
    first = float(np.degrees(np.arctan2(axes[1, 0], axes[0, 0])))
    a = np.radians(first + 25.0)  # 25 degrees off the first object axis, level
    off = np.array([np.cos(a), np.sin(a), 0.0])
    np.testing.assert_allclose(snap_axis(off, UP, frame=axes), axes[:, 0], atol=1e-9)
    np.testing.assert_allclose(snap_axis(-off, UP, frame=axes), -axes[:, 0], atol=1e-9)
    b = np.radians(first + 40.0)  # 40 degrees off: kept (only made level)
    far = np.array([np.cos(b), np.sin(b), 0.05])
    kept = snap_axis(far, UP, frame=axes)
    assert abs(kept @ axes[:, 0]) < np.cos(np.radians(35.0)) and kept[2] == pytest.approx(0.0)
    tilted = np.array([0.3, 0.0, 0.95]) / np.linalg.norm([0.3, 0.0, 0.95])
    np.testing.assert_allclose(snap_axis(tilted, UP, frame=axes), UP)  # 17.5 deg from up


def _panel_points(normal: np.ndarray, centre: np.ndarray, size: float, n: int = 900) -> np.ndarray:
    rng = np.random.default_rng(2)
    u = np.cross(normal, UP)
    u = u / np.linalg.norm(u)
    v = np.cross(normal, u)
    s, t = rng.uniform(-size / 2, size / 2, (2, n))
    return centre + np.outer(s, u) + np.outer(t, v)


def test_knob_axis_comes_from_the_panel_around_it_not_the_whole_body_patch() -> None:
    front, side = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    # the body patch: a large side face and, round the corner, the front the knob sits on
    body_pts = np.r_[_panel_points(side, np.array([0.3, 0.3, 0.5]), 0.6, 3000),
                     _panel_points(front, np.array([0.2, 0.0, 0.5]), 0.2, 900)]
    body = PartView(0, np.zeros((4, 4), bool), np.zeros((4, 2)), np.zeros((4, 3)),
                    np.zeros((4, 3)), body_pts.mean(0), side, (0.6, 0.6), np.zeros(3), 20000,
                    body_pts)
    tilted = np.array([0.35, -0.94, 0.0])  # the knob's own few pixels: 20 degrees off
    knob_pts = np.array([0.2, -0.02, 0.5]) + np.random.default_rng(3).normal(0, 0.01, (40, 3))
    knob = PartView(1, np.zeros((4, 4), bool), np.zeros((4, 2)), np.zeros((4, 3)),
                    np.zeros((4, 3)), knob_pts.mean(0), tilted / np.linalg.norm(tilted),
                    (0.04, 0.04), np.zeros(3), 100, knob_pts)
    n = support_normal([body, knob], knob)
    assert n is not None and n @ front > np.cos(np.radians(2.0))
    answer = PartAnswer(1, "knob", "revolute")
    joint = lift_joint(knob, answer, AABB(np.zeros(3), np.ones(3)), UP, n)
    assert joint.axis @ front > np.cos(np.radians(2.0))
    # nothing facing the knob's way around it: no support, the knob's own normal is used
    assert support_normal([body, knob], knob, max_angle_deg=1.0) is None


def test_a_hinge_not_in_view_votes_for_turning_without_a_joint() -> None:
    part = _part(0, [0, 0, 0], [0, -1, 0], (0.5, 0.8))
    aabb = AABB(np.zeros(3), np.ones(3))
    assert lift_joint(part, PartAnswer(0, "door", "revolute", spin_axis="unseen"), aabb, UP) is None
    assert lift_joint(part, PartAnswer(0, "knob", "revolute"), aabb, UP) is not None


def _obs(index: int, label: str, normal, extent, points: np.ndarray, area: int) -> PartObservation:
    pv = _part(index, points.mean(0), normal, extent, area=area)
    pv.points = points
    return PartObservation(pv, PartAnswer(index, label, "fixed"), None, points)


def test_part_tracks_keep_a_handle_off_its_door_and_a_top_off_the_front_it_meets() -> None:
    door_pts = _panel_points(np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 0.5]), 0.4)
    handle_pts = door_pts[np.abs(door_pts[:, 0] - 0.15) < 0.01]
    door = _obs(0, "door", [0, -1, 0], (0.35, 0.3), door_pts, 20000)
    handle = _obs(1, "handle", [0, -1, 0], (0.02, 0.18), handle_pts, 700)
    tracks = group_parts([door, handle])
    assert len(tracks) == 2  # long and thin: small beside the door however long it is
    again = _obs(2, "door", [0, -1, 0], (0.35, 0.3), door_pts + 0.005, 15000)
    assert len(group_parts([door, handle, again])) == 2  # the same door in two views joins
    # a level top touching the door's upper edge, under another label: not the door
    top_pts = np.c_[door_pts[:, 0], door_pts[:, 2] - 0.5, np.full(len(door_pts), 0.7)]
    top = _obs(3, "top", [0, 0, 1], (0.4, 0.4), np.r_[top_pts, door_pts[door_pts[:, 2] > 0.6]], 30000)
    assert len(group_parts([door, top])) == 2


def test_a_strip_of_a_door_cut_off_by_the_border_joins_the_door_not_its_neighbour() -> None:
    door_pts = _grid((0.0, 0.0, 0.0), (0.5, 0.0, 1.2), 0.02)
    door = _obs(0, "door", [0, -1, 0], (0.5, 1.2), door_pts, 50000)
    # the same door in another key frame, only a 10 cm strip of it inside the image:
    # over three times smaller, under the same label, every point on the door
    strip = _obs(1, "door", [0, -1, 0], (0.1, 0.5), door_pts[door_pts[:, 0] <= 0.1][::2], 3000)
    assert len(group_parts([door, strip])) == 1
    # a neighbouring leaf's strip beside the door's edge is not the door
    beside = _obs(2, "door", [0, -1, 0], (0.1, 0.5), _grid((0.51, 0.0, 0.0), (0.61, 0.0, 0.5)), 3000)
    assert len(group_parts([door, beside])) == 2
    # nor is a patch that size under another label (a knob on the door)
    knob = _obs(3, "knob", [0, -1, 0], (0.1, 0.1), door_pts[door_pts[:, 0] <= 0.1][:30], 300)
    assert len(group_parts([door, knob])) == 2


def _frame(depth: np.ndarray) -> Frame:
    H, W = depth.shape
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)
    return Frame(0, np.zeros((H, W, 3), np.uint8), depth.astype(np.float32),
                 Intrinsics(W, H, 20.0, 20.0, (W - 1) / 2, (H - 1) / 2), pose)


def test_front_cut_off_by_the_border_or_an_occluder_is_seen_only_in_part() -> None:
    from physgraph_plugins.reasoners.rules_fronts import cut_off

    depth = np.full((40, 40), 2.0)
    mask = np.zeros((40, 40), bool)
    mask[10:20, 10:30] = True
    part = _part(0, [0, 0, 0], [0, -1, 0], (0.5, 0.2))
    part.mask = mask
    view = ReasoningView("1", "cabinet", _frame(depth), mask.copy(), [part],
                         AABB(np.zeros(3), np.ones(3)), UP)
    assert not cut_off(part, view)
    occluded = depth.copy()
    occluded[5:25, 30:36] = 1.0  # a nearer object right of the front
    view.frame = _frame(occluded)
    assert cut_off(part, view)
    edge = np.zeros((40, 40), bool)
    edge[10:20, 0:20] = True  # touching the image's left border
    part.mask = edge
    view.frame = _frame(depth)
    assert cut_off(part, view)


def test_moulded_handle_decides_the_hinge_side_of_a_door_leaf() -> None:
    rng = np.random.default_rng(4)
    aabb = AABB(np.array([0.0, -0.05, 0.0]), np.array([0.9, 0.0, 2.0]))
    leaf = rng.uniform([0.0, 0.0, 0.0], [0.9, 0.0, 2.0], (3000, 3))
    knob = np.c_[rng.uniform(0.06, 0.12, 60), np.full(60, -0.05), rng.uniform(0.95, 1.05, 60)]
    pts = np.r_[leaf, knob]  # the handle: 5 cm out of the leaf, near its left edge
    verts = [[0, 0, 0], [0.9, 0, 0], [0.9, 0, 2.0], [0, 0, 2.0]]
    part = _part(0, pts.mean(0), [0, -1, 0], (0.9, 2.0), verts, area=30000)
    part.points = pts
    view, ans = _reason("door", [part], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[0].label == "door" and by[0].motion == "revolute"
    joint = lift_joint(part, by[0], aabb, view.up)
    assert joint.origin[0] == pytest.approx(0.9)  # hinged on the edge away from the handle
    mirrored = pts * [-1, 1, 1] + [0.9, 0, 0]
    part.points = mirrored
    part.centroid = mirrored.mean(0)
    view, ans = _reason("door", [part], aabb)
    joint = lift_joint(part, ans.parts[0], aabb, view.up)
    assert joint.origin[0] == pytest.approx(0.0)


def test_chest_of_drawers_fronts_are_drawers_and_its_tall_side_is_body() -> None:
    aabb = AABB(np.zeros(3), np.array([0.8, 0.45, 1.0]))
    drawer = _part(0, [0.4, 0.0, 0.8], [0, -1, 0], (0.7, 0.18), area=6000)
    side = _part(1, [0.8, 0.2, 0.5], [1, 0, 0], (0.3, 0.9), area=8000)
    _, ans = _reason("drawer_cabinet", [drawer, side], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert (by[0].label, by[0].motion) == ("drawer", "prismatic")
    assert by[1].motion == "fixed"
    # the same tall panel on a plain cabinet is a door
    _, ans = _reason("cabinet", [drawer, _part(1, [0.4, 0.0, 0.35], [0, -1, 0], (0.35, 0.6),
                                               area=8000)], aabb)
    assert {a.part_index: a for a in ans.parts}[1].label == "door"


def test_a_short_patch_turned_across_the_fronts_is_a_drawer_wall_not_a_drawer() -> None:
    # two drawer fronts facing -y; the side wall of the upper one, pulled out, faces +x
    aabb = AABB(np.array([0.0, -0.4, 0.0]), np.array([0.8, 0.45, 1.0]))
    fronts = [_part(i, [0.4, 0.0, 0.85 - 0.25 * i], [0, -1, 0], (0.7, 0.2), area=6000)
              for i in (0, 1)]
    wall = _part(2, [0.75, -0.2, 0.85], [1, 0, 0], (0.38, 0.16), area=3000)
    for label in ("drawer_cabinet", "cabinet"):
        _, ans = _reason(label, [*fronts, wall], aabb)
        by = {a.part_index: a for a in ans.parts}
        assert [by[i].motion for i in (0, 1)] == ["prismatic", "prismatic"], label
        assert by[2].motion == "fixed", label
    # with no front beside it to say which way the object faces, it is still a drawer
    _, ans = _reason("drawer_cabinet", [wall], aabb)
    assert ans.parts[0].motion == "prismatic"


def test_a_flat_level_board_below_the_top_is_a_shelf_and_one_with_walls_an_open_drawer() -> None:
    aabb = AABB(np.zeros(3), np.array([0.8, 0.45, 0.9]))
    front = _part(0, [0.4, 0.0, 0.45], [0, -1, 0], (0.8, 0.9), area=20000)
    v = [[0.1, 0.05, 0.4], [0.7, 0.05, 0.4], [0.7, 0.4, 0.4], [0.1, 0.4, 0.4]]
    board = _part(1, [0.4, 0.2, 0.4], [0, 0, 1], (0.6, 0.35), v, area=5000)
    board.points = np.array([0.4, 0.2, 0.4]) + np.zeros((40, 3))
    _, ans = _reason("cabinet", [front, board], aabb)
    assert {a.part_index: a for a in ans.parts}[1].motion == "fixed"
    board.plane_share = 0.6  # the floor seen with the drawer's walls
    _, ans = _reason("cabinet", [front, board], aabb)
    assert {a.part_index: a for a in ans.parts}[1].motion == "prismatic"


def _grid(lo, hi, step: float = 0.02) -> np.ndarray:
    axes = [np.arange(a, b + 1e-9, step) if b > a else np.array([a]) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def test_an_open_door_is_hinged_on_the_edge_that_meets_the_body() -> None:
    from physgraph_plugins.reasoners.rules_fronts import contact_side

    # a door open 45 degrees about the vertical line x = y = 0, the body's front face
    # along x > 0 at y = 0 behind it
    s = np.linspace(0.0, 0.5, 26)
    leaf = np.array([[-t * np.sqrt(0.5), -t * np.sqrt(0.5), z] for t in s for z in np.linspace(0, 1, 21)])
    n = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0])
    door = _part(0, leaf.mean(0), n, (0.5, 1.0))
    door.points = leaf
    body = _part(1, [0.3, 0.0, 0.5], [0, -1, 0], (0.6, 1.0))
    body.points = _grid((0.01, 0.0, 0.0), (0.6, 0.0, 1.0))
    h_axis = np.array([-np.sqrt(0.5), -np.sqrt(0.5), 0.0])  # along the leaf, away from the hinge
    assert contact_side(door, [body], h_axis) == -1.0
    assert contact_side(door, [body], -h_axis) == 1.0
    # closed, with the carcass along both of its sides: no side stands out
    closed = _part(0, [0.0, -0.02, 0.5], [0, -1, 0], (0.5, 1.0))
    closed.points = _grid((-0.25, -0.02, 0.0), (0.25, -0.02, 1.0))
    frame_ = _part(1, [0.0, 0.0, 0.5], [0, 0, 1], (0.6, 0.02))
    frame_.points = np.r_[_grid((-0.3, 0.0, 0.0), (-0.26, 0.0, 1.0)), _grid((0.26, 0.0, 0.0), (0.3, 0.0, 1.0))]
    assert contact_side(closed, [frame_], np.array([1.0, 0.0, 0.0])) is None
    # a leaf beside it, parallel (a double door's other leaf), is not where a hinge is
    other = _part(2, [0.5, -0.02, 0.5], [0, -1, 0], (0.5, 1.0))
    other.points = _grid((0.26, -0.02, 0.0), (0.76, -0.02, 1.0))
    assert contact_side(closed, [other], np.array([1.0, 0.0, 0.0])) is None


def test_a_drawer_pulled_out_in_front_of_the_top_is_an_open_drawer() -> None:
    aabb = AABB(np.array([0.0, -0.4, 0.0]), np.array([0.8, 0.45, 0.75]))
    top = _part(0, [0.4, 0.2, 0.75], [0, 0, 1], (0.8, 0.45), area=30000)
    top.points = _grid((0.0, 0.0, 0.75), (0.8, 0.45, 0.75), 0.05)
    fronts = [_part(i, [0.4, 0.0, 0.6 - 0.15 * i], [0, -1, 0], (0.7, 0.13), area=6000)
              for i in (1, 2, 3)]
    # the top drawer pulled out 0.35 m: its box, seen from above, rises to 2 cm under the
    # top (so it is not below the top) and lies in front of it
    v = [[0.1, -0.35, 0.73], [0.7, -0.35, 0.73], [0.7, -0.05, 0.73], [0.1, -0.05, 0.73]]
    box = _part(4, [0.4, -0.2, 0.7], [0, 0, 1], (0.6, 0.3), v, area=9000)
    box.points = _grid((0.1, -0.35, 0.67), (0.7, -0.05, 0.73), 0.06)
    box.plane_share = 0.6
    _, ans = _reason("drawer_cabinet", [top, *fronts, box], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert (by[4].label, by[4].motion) == ("drawer", "prismatic")
    box.points = box.points + [0, 0.35, 0]  # the same board over the carcass: part of the top
    box.centroid = box.centroid + [0, 0.35, 0]
    _, ans = _reason("drawer_cabinet", [top, *fronts, box], aabb)
    assert {a.part_index: a for a in ans.parts}[4].motion == "fixed"


def test_a_panel_carrying_a_handle_is_a_front_however_much_of_its_face_it_covers() -> None:
    aabb = AABB(np.zeros(3), np.array([0.6, 0.65, 1.35]))
    lower = _part(0, [0.3, 0.0, 0.55], [0, -1, 0], (0.58, 1.1), area=60000)  # 82 % of the face
    upper = _part(1, [0.3, 0.0, 1.23], [0, -1, 0], (0.58, 0.22), area=12000)
    _, ans = _reason("fridge", [lower, upper], aabb)
    assert {a.part_index: a for a in ans.parts}[0].motion == "fixed"  # too much of the face
    handle = _part(2, [0.05, -0.04, 0.8], [0, -1, 0], (0.02, 0.3), area=500)
    handle.mask = np.zeros((4, 4), bool)
    handle.mask[1:3, 0] = True
    lower.mask = np.zeros((4, 4), bool)
    lower.mask[1:, :] = True
    upper.mask = np.zeros((4, 4), bool)
    upper.mask[0, :] = True
    _, ans = _reason("fridge", [lower, upper, handle], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert (by[0].label, by[0].motion) == ("door", "revolute")


def test_a_cut_off_short_front_is_a_door_on_a_fridge_and_a_drawer_on_a_counter() -> None:
    aabb = AABB(np.zeros(3), np.array([0.6, 0.65, 1.8]))
    # the lower edge of an open freezer door at the image's top border: short and wide
    slice_ = _part(0, [0.3, 0.0, 1.75], [0, -1, 0], (0.55, 0.1),
                   [[0.02, 0, 1.7], [0.58, 0, 1.7], [0.58, 0, 1.8], [0.02, 0, 1.8]], area=9000)
    slice_.mask = np.zeros((4, 4), bool)
    slice_.mask[0, :] = True
    body = _part(1, [0.3, 0.0, 0.8], [0, -1, 0], (0.6, 1.6), area=50000)
    body.mask = np.zeros((4, 4), bool)
    body.mask[1:, :] = True
    _, ans = _reason("fridge", [slice_, body], aabb)
    assert {a.part_index: a for a in ans.parts}[0].motion == "revolute"
    _, ans = _reason("cabinet", [slice_, body], AABB(np.zeros(3), np.array([0.6, 0.65, 0.9])))
    assert {a.part_index: a for a in ans.parts}[0].motion == "prismatic"


def test_a_patch_under_15_cm_is_no_front() -> None:
    from physgraph_plugins.reasoners.rules_fronts import is_panel

    assert not is_panel(_part(0, [0, 0, 0], [0, -1, 0], (0.12, 0.09)))
    assert is_panel(_part(0, [0, 0, 0], [0, -1, 0], (0.38, 0.09)))


def test_a_hinge_at_a_single_outstanding_corner_runs_along_its_upright_side() -> None:
    from physgraph_plugins.reasoners.rules_fronts import hinge

    # a door open part-way, its lower half out of view: the polygon's corner farthest
    # along -x is alone there; of its two sides, the upright one is the hinge
    v = [[0.0, -0.3, 1.0], [-0.2, -0.1, 1.0], [-0.2, -0.1, 0.6], [0.3, -0.2, 0.6]]
    part = _part(0, np.mean(v, 0), [np.sqrt(0.5), -np.sqrt(0.5), 0.0], (0.3, 0.4), v)
    s, e = hinge(part, np.array([-1.0, 0.0, 0.0]), part.normal)
    assert {s, e} == {1, 2}


def test_a_guessed_hinge_is_outvoted_by_a_view_that_saw_the_part_slide() -> None:
    from physgraph_core.pipeline.articulation import PartTrack, aggregate_joint
    from physgraph_core.types import Joint

    pv = _part(0, [0, 0, 0.5], [0, -1, 0], (0.5, 1.0))
    slide = PartObservation(pv, PartAnswer(0, "door", "prismatic"),
                            Joint("prismatic", np.array([1.0, 0, 0]), np.zeros(3), (0, 0.4)), pv.points)

    def guess() -> PartObservation:
        return PartObservation(pv, PartAnswer(0, "door", "revolute", confidence=0.5),
                               Joint("revolute", np.array([0, 0, 1.0]), np.zeros(3), (0, 1.5)),
                               pv.points)

    assert aggregate_joint(PartTrack([slide, guess()])).type == "prismatic"
    assert aggregate_joint(PartTrack([slide, guess(), guess(), guess()])).type == "revolute"


def test_a_fridge_panel_with_no_handle_is_its_body_at_half_a_vote() -> None:
    # a fridge's side seen whole: upright, a third of its face, no handle on it or
    # beside it. A cabinet's panel like it is a door hinged on a guess.
    aabb = AABB(np.zeros(3), np.array([0.6, 0.65, 1.8]))
    side = _part(0, [0.3, 0.0, 0.9], [0, -1, 0], (0.5, 0.75), area=30000)
    side.mask = np.zeros((4, 4), bool)
    side.mask[1:, :] = True
    top = _part(1, [0.3, 0.3, 1.8], [0, 0, 1], (0.6, 0.6), area=10000)
    top.mask = ~side.mask
    _, ans = _reason("fridge", [side, top], aabb)
    a = ans.parts[0]
    assert (a.label, a.motion, a.confidence) == ("body", "fixed", 0.5)
    _, ans = _reason("cabinet", [side, top], AABB(np.zeros(3), np.array([0.6, 0.65, 1.8])))
    assert (ans.parts[0].label, ans.parts[0].confidence) == ("door", 0.5)


def test_a_panel_that_is_all_the_view_shows_of_the_object_is_its_side_or_back() -> None:
    # a microwave seen from behind, cut by the image border: one flat upright face
    aabb = AABB(np.zeros(3), np.array([0.5, 0.4, 0.3]))
    back = _part(0, [0.25, 0.0, 0.15], [0, -1, 0], (0.3, 0.29), area=16)
    back.mask = np.ones((4, 4), bool)
    _, ans = _reason("microwave", [back], aabb)
    assert ans.parts[0].motion == "fixed"
    # the same face beside the rest of the object (a quarter of the mask) is a door
    back.mask = np.zeros((4, 4), bool)
    back.mask[:, :3] = True
    rest = _part(1, [0.45, 0.0, 0.15], [0, -1, 0], (0.1, 0.29), area=4)
    rest.mask = ~back.mask
    _, ans = _reason("microwave", [back, rest], aabb)
    assert {a.part_index: a for a in ans.parts}[0].label == "door"
    # a door leaf is the whole object: still a door
    leaf = _part(0, [0.45, 0.0, 1.0], [0, -1, 0], (0.9, 2.0), area=16)
    leaf.mask = np.ones((4, 4), bool)
    _, ans = _reason("door", [leaf], AABB(np.zeros(3), np.array([0.9, 0.05, 2.0])))
    assert ans.parts[0].label == "door"


def test_a_tall_front_reaching_deep_behind_its_plane_is_the_body_seen_through_an_opening() -> None:
    # a fridge with its door open: the body's mask is its front frame and, 0.6 m behind,
    # its inner back wall; a door leaf with bins on it stays within 0.15 m of its plane
    aabb = AABB(np.zeros(3), np.array([0.7, 0.7, 1.5]))
    frame_pts = _grid((0.0, 0.0, 0.0), (0.7, 0.0, 1.5), 0.05)
    back_pts = _grid((0.05, 0.6, 0.05), (0.65, 0.6, 1.45), 0.05)
    inside = _part(0, [0.35, 0.3, 0.75], [0, -1, 0], (0.5, 1.1), area=30000)
    inside.points = np.r_[frame_pts, back_pts]
    inside.centroid = inside.points.mean(0)
    inside.mask = np.zeros((4, 4), bool)
    inside.mask[:, 1:] = True
    handle = _part(1, [0.05, -0.04, 0.9], [0, -1, 0], (0.02, 0.3), area=300)
    handle.mask = np.zeros((4, 4), bool)
    handle.mask[1:3, 1] = True
    _, ans = _reason("fridge", [inside, handle], aabb)
    assert {a.part_index: a for a in ans.parts}[0].motion == "fixed"
    bins = _grid((0.1, 0.0, 0.2), (0.6, 0.12, 1.3), 0.05)  # 12 cm deep bins on the leaf
    inside.points = np.r_[frame_pts, bins]
    inside.centroid = inside.points.mean(0)
    _, ans = _reason("fridge", [inside, handle], aabb)
    assert {a.part_index: a for a in ans.parts}[0].label == "door"


def test_a_worktop_is_the_top_even_when_its_mask_holds_the_front_panel_below() -> None:
    # a counter's body mask: its worktop (the main plane) and the front panel under it,
    # so its centroid sits low; a faucet raises the object's box 0.3 m over the worktop
    aabb = AABB(np.zeros(3), np.array([1.4, 0.6, 1.2]))
    work = _grid((0.0, 0.0, 0.9), (1.4, 0.6, 0.9), 0.04)
    panel = _grid((0.0, 0.0, 0.1), (1.4, 0.0, 0.85), 0.1)
    body = _part(0, [0.7, 0.2, 0.7], [0, 0, 1], (1.4, 0.6),
                 [[0, 0, 0.9], [1.4, 0, 0.9], [1.4, 0.6, 0.9], [0, 0.6, 0.9]], area=50000)
    body.points = np.r_[work, panel]
    body.centroid = body.points.mean(0)
    body.plane_share = 0.6
    assert body.centroid[2] < 1.2 - 0.25 * 1.2  # under the worktop band by its centroid
    _, ans = _reason("cabinet", [body], aabb)
    assert (ans.parts[0].label, ans.parts[0].motion) == ("top", "fixed")


def test_part_labels_are_voted_by_confidence() -> None:
    from physgraph_core.pipeline.articulation import PartTrack, majority_label

    pv = _part(0, [0, 0, 0.5], [0, -1, 0], (0.5, 1.0))
    door = PartObservation(pv, PartAnswer(0, "door", "revolute"), None, pv.points)
    unsure = [PartObservation(pv, PartAnswer(0, "body", "fixed", confidence=0.4), None, pv.points)
              for _ in range(2)]
    assert majority_label(PartTrack([door, *unsure])) == "door"  # 1.0 against 0.8
    assert majority_label(PartTrack([door, *unsure, *unsure])) == "body"  # against 1.6
