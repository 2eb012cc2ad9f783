"""Shell mass (surface x wall x density), density spans, and the movable parts the rule
reasoner looks for on a category (knobs, caps, lids, sliding doors)."""

from __future__ import annotations

import numpy as np
import pytest

from physgraph_core.pipeline.articulation import lift_joint
from physgraph_core.pipeline.material_field import density_bounds, surface_field
from physgraph_core.registry import load_registry
from physgraph_core.types import (AABB, Frame, Gaussians, Intrinsics, Material, PartView,
                                  ReasoningView)

WOOD = Material("wood", 1.1e10, 0.3, 700.0, "test")
STEEL = Material("steel", 2e11, 0.3, 7900.0, "test")
ABS = Material("abs", 2e9, 0.35, 1060.0, "test")


def _sheet(w: float, h: float, yaw_deg: float, spacing: float = 0.01) -> Gaussians:
    """A vertical w x h sheet of flat Gaussians (thin along its normal), turned by yaw."""
    u, v = np.meshgrid(np.arange(0, w, spacing), np.arange(0, h, spacing))
    pts = np.stack([u.ravel(), np.zeros(u.size), v.ravel()], 1)
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    cov = R @ np.diag([spacing**2, 1e-8, spacing**2]) @ R.T
    n = len(pts)
    pts = pts @ R.T + np.array([0.0037, 0.0161, 0.0])  # off the grid planes (no aliasing)
    return Gaussians(pts.astype(np.float32), np.repeat(cov[None], n, 0).astype(np.float32),
                     np.full(n, 0.9, np.float32), np.zeros((n, 3), np.float32),
                     np.zeros((n, 4), np.float32))


@pytest.mark.parametrize("yaw", [0.0, 22.0, 37.0, 52.0])
def test_surface_area_of_a_sheet_does_not_depend_on_its_orientation(yaw: float) -> None:
    g = _sheet(1.0, 0.5, yaw)
    field = surface_field(g, np.zeros(len(g), np.int64), [WOOD], cell=0.02)
    assert field.area_m2[0] == pytest.approx(0.5, rel=0.12)
    # 18 mm board: 0.5 m2 x 0.018 m x 700 kg/m3 = 6.3 kg
    assert field.mass_kg(0.018) == pytest.approx(6.3, rel=0.12)


def test_surface_area_is_split_by_material_and_closed_shells_count_their_box() -> None:
    g = _sheet(1.0, 0.5, 0.0)
    labels = (g.means[:, 0] > 0.5).astype(np.int64)  # right half steel
    field = surface_field(g, labels, [WOOD, STEEL], cell=0.02)
    assert field.area_m2[0] == pytest.approx(field.area_m2[1], rel=0.1)
    box = AABB(np.zeros(3), np.array([1.0, 0.5, 0.5]))  # faces: 2 (0.5 + 0.25 + 0.5) = 2.5 m2
    closed = field.closed(box)
    assert closed.area_m2.sum() == pytest.approx(2.5)
    assert closed.area_m2[0] / closed.area_m2[1] == pytest.approx(field.area_m2[0] / field.area_m2[1])


def test_density_span_ignores_an_unlikely_outsider() -> None:
    assert density_bounds([(WOOD, 0.8), (STEEL, 0.1), (ABS, 0.1)]) == (700.0, 700.0)
    assert density_bounds([(WOOD, 0.6), (STEEL, 0.1), (ABS, 0.3)]) == (700.0, 1060.0)
    assert density_bounds([(WOOD, 0.5), (STEEL, 0.5)]) == (700.0, 7900.0)
    assert density_bounds([(STEEL, 1.0)]) == (7900.0, 7900.0)


def _part(index: int, centroid, normal, extent, verts3d=None, area: int = 400) -> PartView:
    v3 = np.asarray(verts3d if verts3d is not None else np.zeros((4, 3)), float)
    e = np.roll(v3, -1, 0) - v3
    e = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-9)
    v2 = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)[: len(v3)]
    return PartView(index, np.zeros((4, 4), bool), v2, v3, e, np.asarray(centroid, float),
                    np.asarray(normal, float), extent, np.zeros(3), area,
                    np.asarray(centroid, float)[None] + np.zeros((20, 3)))


def _reason(label: str, parts: list[PartView], aabb: AABB):
    reasoner = load_registry().create("reasoner", {"name": "rules"}, "reasoner")
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)  # looking along +y
    pose[:3, 3] = [0.3, -2.0, 1.0]
    K = Intrinsics(4, 4, 2.0, 2.0, 2.0, 2.0)
    frame = Frame(0, np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32), K, pose)
    view = ReasoningView("1", label, frame, np.ones((4, 4), bool), parts, aabb,
                         np.array([0.0, 0.0, 1.0]))
    return view, reasoner.reason(view)


def test_oven_knobs_turn_about_the_panel_normal_and_bottle_caps_about_up() -> None:
    aabb = AABB(np.zeros(3), np.array([0.6, 0.6, 0.9]))
    front = _part(0, [0.3, 0.0, 0.45], [0, -1, 0], (0.6, 0.9), area=5000)
    knob = _part(1, [0.1, -0.02, 0.8], [0, -1, 0], (0.04, 0.04), area=60)
    bar = _part(2, [0.3, -0.03, 0.6], [0, -1, 0], (0.35, 0.02), area=80)
    view, ans = _reason("oven", [front, knob, bar], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[1].label == "knob" and by[1].motion == "revolute" and by[1].hinge is None
    assert by[2].label == "handle"  # long and thin: not a knob
    j = lift_joint(knob, by[1], aabb, view.up)
    np.testing.assert_allclose(j.axis, [0, -1, 0]) and np.testing.assert_allclose(j.origin, knob.centroid)
    assert j.limits == pytest.approx((0.0, 4.7124))
    assert ans.wall_thickness_m is not None and ans.closed_shell

    b_aabb = AABB(np.zeros(3), np.array([0.08, 0.08, 0.26]))
    body = _part(0, [0.04, 0.0, 0.12], [0, -1, 0], (0.08, 0.22), area=3000)
    cap = _part(1, [0.04, 0.0, 0.25], [0.3, -0.95, 0], (0.03, 0.02), area=50)  # side of the cap
    view, ans = _reason("bottle", [body, cap], b_aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[1].label == "cap" and by[0].label != "cap"
    j = lift_joint(cap, by[1], b_aabb, view.up)
    np.testing.assert_allclose(j.axis, [0, 0, 1])  # the vertical, not the patch's normal


def test_box_lid_hinges_on_its_far_edge_and_sliding_fronts_slide_sideways() -> None:
    aabb = AABB(np.zeros(3), np.array([0.3, 0.2, 0.15]))
    side = _part(0, [0.15, 0.0, 0.07], [0, -1, 0], (0.3, 0.15), area=3000)
    lid_v = [[0, 0, 0.15], [0.3, 0, 0.15], [0.3, 0.2, 0.15], [0, 0.2, 0.15]]
    lid = _part(1, [0.15, 0.1, 0.15], [0, 0, 1], (0.3, 0.2), lid_v, area=2000)
    view, ans = _reason("box", [side, lid], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[1].label == "lid" and by[1].motion == "revolute"
    j = lift_joint(lid, by[1], aabb, view.up)
    np.testing.assert_allclose(np.abs(j.axis), [1, 0, 0], atol=1e-9)
    assert j.origin[1] == pytest.approx(0.2)  # the edge away from the camera (at y = -2)
    # opening lifts the lid: a positive turn moves its centre up
    assert np.cross(j.axis, lid.centroid - j.origin) @ np.array([0, 0, 1.0]) > 0

    c_aabb = AABB(np.zeros(3), np.array([1.0, 0.45, 0.9]))
    body = _part(0, [0.5, 0.0, 0.45], [0, -1, 0], (1.0, 0.9), area=9000)
    door_v = [[0, 0, 0.05], [0.5, 0, 0.05], [0.5, 0, 0.85], [0, 0, 0.85]]
    door = _part(1, [0.25, -0.01, 0.45], [0, -1, 0], (0.5, 0.8), door_v, area=4000)
    view, ans = _reason("sliding_cabinet", [body, door], c_aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[1].label == "door" and by[1].motion == "prismatic"
    j = lift_joint(door, by[1], c_aabb, view.up)
    np.testing.assert_allclose(np.abs(j.axis), [1, 0, 0], atol=1e-9)


def test_two_fronts_a_finger_apart_in_depth_are_sliding_doors_flush_ones_hinged() -> None:
    aabb = AABB(np.zeros(3), np.array([1.6, 0.45, 0.9]))
    body = _part(0, [0.8, 0.0, 0.45], [0, -1, 0], (1.6, 0.9), area=20000)

    def door(i: int, x0: float, y: float) -> PartView:
        v = [[x0, y, 0.05], [x0 + 0.8, y, 0.05], [x0 + 0.8, y, 0.85], [x0, y, 0.85]]
        return _part(i, [x0 + 0.4, y, 0.45], [0, -1, 0], (0.8, 0.8), v, area=6000)

    _, ans = _reason("cabinet", [body, door(1, 0.0, -0.02), door(2, 0.8, -0.045)], aabb)
    assert [a.motion for a in ans.parts[1:]] == ["prismatic", "prismatic"]
    _, ans = _reason("cabinet", [body, door(1, 0.0, -0.02), door(2, 0.8, -0.02)], aabb)
    assert [a.motion for a in ans.parts[1:]] == ["revolute", "revolute"]
    # a microwave's door stands proud of its control panel, and never slides
    # (``sliding: false``); the same pair on a cabinet is a sliding pair
    m_aabb = AABB(np.zeros(3), np.array([0.5, 0.4, 0.3]))
    m_door = _part(1, [0.18, -0.03, 0.15], [0, -1, 0], (0.35, 0.28),
                   [[0.0, -0.03, 0.01], [0.35, -0.03, 0.01], [0.35, -0.03, 0.29], [0.0, -0.03, 0.29]],
                   area=6000)
    panel = _part(2, [0.43, -0.005, 0.15], [0, -1, 0], (0.13, 0.28), area=2000)
    _, ans = _reason("microwave", [m_door, panel], m_aabb)
    assert "prismatic" not in [a.motion for a in ans.parts]
    _, ans = _reason("cabinet", [m_door, panel], m_aabb)
    assert [a.motion for a in ans.parts] == ["prismatic", "prismatic"]


def test_a_microwave_door_spanning_most_of_its_front_is_a_door_not_the_body() -> None:
    """80 % of the front face: a door on a microwave (front_share 0.9), the body's own
    face on a plain cabinet (0.75)."""
    aabb = AABB(np.zeros(3), np.array([0.48, 0.36, 0.28]))
    shell = _part(0, [0.24, 0.18, 0.14], [1, 0, 0], (0.36, 0.28), area=6000)  # a side
    v = [[0.0, 0, 0.0], [0.37, 0, 0.0], [0.37, 0, 0.28], [0.0, 0, 0.28]]
    door = _part(1, [0.185, -0.01, 0.14], [0, -1, 0], (0.37, 0.28), v, area=4000)
    _, ans = _reason("microwave", [shell, door], aabb)
    by = {a.part_index: a for a in ans.parts}
    assert by[1].label == "door" and by[1].motion == "revolute"
    _, ans = _reason("cabinet", [shell, door], aabb)
    assert {a.part_index: a for a in ans.parts}[1].label == "body"
