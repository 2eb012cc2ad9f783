"""Training targets of the learned backends (``physgraph_plugins.learned.labels``).

A small rendered demo scene (cabinet: drawer over a hinged door; table, mug, box) is
checked against facts computed here independently from the ground-truth joints and
poses; synthetic views check the motion rule case by case; a Meta-World dial (shared
data) must turn about its normal.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.errors import InputError
from physgraph_core.geometry import project
from physgraph_core.types import AABB, Intrinsics, Joint, JointType
from physgraph_plugins.learned import labels as L

W, H = 160, 120


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from physgraph_bench.synth import build_demo_scene, write_scene

    out = tmp_path_factory.mktemp("learned_labels") / "demo"
    write_scene(build_demo_scene(seed=0, n_frames=4, width=W, height=H), out, progress=False)
    return out


@pytest.fixture(scope="module")
def targets(demo: Path) -> L.SceneTargets:
    return L.SceneTargets(demo)


def _part(t: L.SceneTargets, object_label: str, part_label: str) -> tuple[int, Joint | None]:
    for obj in t.graph.objects:
        if obj.label == object_label:
            for p in obj.parts:
                if p.label == part_label:
                    return int(p.id), p.joint
    raise AssertionError(f"no {part_label} on a {object_label}")


def _object(t: L.SceneTargets, label: str) -> int:
    return next(int(o.id) for o in t.graph.objects if o.label == label)


# --- class tables ---------------------------------------------------------------------------


def test_class_tables() -> None:
    assert L.PART_CLASSES == ("background", "body", "door", "drawer", "lid", "handle", "knob",
                              "button", "other")
    assert L.MOTION_CLASSES == ("ignore", "fixed", "hinge_left", "hinge_right", "hinge_top",
                                "hinge_bottom", "turn_normal", "slide_normal", "slide_plane")
    kb_path = Path(L.__file__).parents[1] / "reasoners" / "knowledge_base.json"
    kb = json.loads(kb_path.read_text(encoding="utf-8"))
    assert L.CATEGORY_CLASSES == ("background", *kb["categories"], "other")


@pytest.mark.parametrize("label,cls", [
    ("body", "body"), ("frame", "body"), ("base", "body"), ("top", "body"), ("shelf", "body"),
    ("leg", "body"), ("seat", "body"), ("door", "door"), ("top_door", "door"),
    ("drawer", "drawer"), ("drawer1_bottom", "drawer"), ("lid", "lid"), ("cap", "lid"),
    ("rotation_lid", "lid"), ("handle", "handle"), ("knob", "knob"), ("button", "button"),
    ("switch", "button"), ("helper", "other"), ("wheel", "other"), ("", "other")])
def test_part_class(label: str, cls: str) -> None:
    assert L.PART_CLASSES[L.part_class(label)] == cls


@pytest.mark.parametrize("label,cls", [
    ("cabinet", "cabinet"), ("drawer_cabinet", "chest_of_drawers"),
    ("chest_of_drawers", "chest_of_drawers"), ("Chest of Drawers", "chest_of_drawers"),
    ("fridge", "refrigerator"), ("kitchen_counter", "cabinet"), ("door", "door"),
    ("sliding_cabinet", "sliding_cabinet"), ("oven", "oven"), ("microwave", "microwave"),
    ("mug", "mug"), ("bottle", "bottle"), ("box", "box"), ("jar", "bottle"), ("can", "bottle"),
    ("window", "other"), ("laptop", "other"), ("dial", "other"), ("ball", "other"),
    ("background", "other")])
def test_category_class(label: str, cls: str) -> None:
    assert L.CATEGORY_CLASSES[L.category_class(label)] == cls


# --- the demo scene -------------------------------------------------------------------------


def test_drawer_door_body(targets: L.SceneTargets) -> None:
    drawer, _ = _part(targets, "cabinet", "drawer")
    door, door_joint = _part(targets, "cabinet", "door")
    body, _ = _part(targets, "cabinet", "body")
    assert door_joint is not None and door_joint.type == "revolute"
    seen_door = 0
    for i in range(len(targets)):
        f = targets.frame(i)
        on = f.part == drawer
        assert on.sum() > 20, f"frame {i}: drawer not visible"
        assert set(np.unique(f.part_class[on])) == {L.PART_CLASSES.index("drawer")}
        assert set(np.unique(f.motion[on])) == {L.SLIDE_NORMAL}
        bod = f.part == body
        assert set(np.unique(f.part_class[bod])) == {L.PART_CLASSES.index("body")}
        assert set(np.unique(f.motion[bod])) == {L.FIXED}
        d = f.part == door
        if d.sum() < 20:
            continue
        seen_door += 1
        assert set(np.unique(f.part_class[d])) == {L.PART_CLASSES.index("door")}
        # Independently: where the (vertical) hinge line crosses the door's centroid row.
        rows, cols = np.nonzero(d)
        cx, cy = cols.mean(), rows.mean()
        ends = np.stack([door_joint.origin - 0.3 * door_joint.axis,
                         door_joint.origin + 0.3 * door_joint.axis])
        uv, z = project(ends, f.intrinsics, f.pose)
        assert (z > 0).all()
        s = (cy - uv[0, 1]) / (uv[1, 1] - uv[0, 1])
        line_x = uv[0, 0] + s * (uv[1, 0] - uv[0, 0])
        assert abs(line_x - cx) > 3, "hinge line too close to the door's middle to tell"
        want = L.HINGE_RIGHT if line_x > cx else L.HINGE_LEFT
        assert set(np.unique(f.motion[d])) == {want}, f"frame {i}"
        assert f.part_motion[door] == want
    assert seen_door >= 2


def test_handles_fixed_and_background_zero(targets: L.SceneTargets) -> None:
    handle = L.PART_CLASSES.index("handle")
    for i in range(len(targets)):
        f = targets.frame(i)
        bg = f.instance == 0
        assert bg.any()
        assert np.array_equal(bg, f.part == 0)
        for name in ("part_class", "motion", "category"):
            a = getattr(f, name)
            assert a.dtype == np.uint8 and a.shape == (H, W)
            assert not a[bg].any(), f"{name} nonzero on background"
            assert (a[~bg] > 0).all(), f"{name} zero on an object"
        assert (f.motion[f.part_class == handle] == L.FIXED).all()
        assert f.instance.dtype == np.int32 and f.part.dtype == np.int32
        assert f.rgb.dtype == np.uint8 and f.rgb.shape == (H, W, 3)
        assert f.depth.dtype == np.float32 and f.depth.shape == (H, W)


def test_categories(targets: L.SceneTargets) -> None:
    f = targets.frame(0)
    expect = {"cabinet": "cabinet", "mug": "mug", "table": "table", "box": "box"}
    for label, cat in expect.items():
        px = f.instance == _object(targets, label)
        assert px.any(), f"{label} not in frame 0"
        assert set(np.unique(f.category[px])) == {L.CATEGORY_CLASSES.index(cat)}


def test_boundaries(targets: L.SceneTargets) -> None:
    f = targets.frame(1)
    for ids, got in ((f.instance, f.boundary), (f.part, f.part_boundary)):
        ref = np.zeros(ids.shape, bool)
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            shifted = np.roll(ids, (dy, dx), axis=(0, 1))
            diff = shifted != ids
            if dy == 1:
                diff[0] = False
            if dy == -1:
                diff[-1] = False
            if dx == 1:
                diff[:, 0] = False
            if dx == -1:
                diff[:, -1] = False
            ref |= diff
        assert np.array_equal(got.astype(bool), ref)
        assert got.dtype == np.uint8 and got.any()
    assert (f.part_boundary >= f.boundary).all()  # an object edge is a part edge


@pytest.mark.parametrize("size", [(80, 60), (120, 90), (320, 240)])
def test_resize_keeps_label_sets(targets: L.SceneTargets, size: tuple[int, int]) -> None:
    full, small = targets.frame(2), targets.frame(2, size=size)
    w, h = size
    assert small.rgb.shape == (h, w, 3) and small.rgb.dtype == np.uint8
    assert small.depth.shape == (h, w) and small.depth.dtype == np.float32
    assert set(np.unique(small.depth)) <= set(np.unique(full.depth))
    for name in ("instance", "part", "part_class", "motion", "category"):
        a, b = getattr(full, name), getattr(small, name)
        assert b.shape == (h, w) and b.dtype == a.dtype
        assert set(np.unique(b)) <= set(np.unique(a)), name
    # labels stay consistent with the ids they came from
    for pid in np.unique(small.part[small.part > 0]):
        assert len(np.unique(small.part_class[small.part == pid])) == 1
        assert len(np.unique(small.motion[small.part == pid])) == 1
    assert small.intrinsics.width == w and small.intrinsics.height == h
    assert small.intrinsics.fx == pytest.approx(full.intrinsics.fx * w / W)
    assert small.boundary.shape == (h, w)
    assert targets.frame(2, size=(W, H)).motion.tobytes() == full.motion.tobytes()


@pytest.mark.parametrize("rel", ["rgb/000002.png", "depth/000000.png", "gt/parts/000001.png",
                                 "gt/instances/000003.png", "gt/scene_graph.json",
                                 "scene.json"])
def test_missing_file_names_it(demo: Path, tmp_path: Path, rel: str) -> None:
    root = tmp_path / "scene"
    shutil.copytree(demo, root)
    (root / rel).unlink()
    with pytest.raises(InputError) as err:
        L.SceneTargets(root)
    assert str(root / rel) in str(err.value)


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        L.SceneTargets(tmp_path / "nope")


def test_len_and_caching(targets: L.SceneTargets) -> None:
    assert len(targets) == 4
    drawer, _ = _part(targets, "cabinet", "drawer")
    door, _ = _part(targets, "cabinet", "door")
    assert drawer in targets._static_motion  # decided once, from the GT points
    assert door not in targets._static_motion  # a hinge's side is read per frame


# --- the motion rule on synthetic views -------------------------------------------------------

K = Intrinsics(W, H, 100.0, 100.0, (W - 1) / 2, (H - 1) / 2)
EYE = np.eye(4)  # camera at the origin looking along +z (OpenCV axes = world axes)


def _panel(x0: float, x1: float, y0: float, y1: float, z: float = 2.0
           ) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (column, row) and depth of a fronto-parallel rectangle at depth z."""
    u0, u1 = K.fx * x0 / z + K.cx, K.fx * x1 / z + K.cx
    v0, v1 = K.fy * y0 / z + K.cy, K.fy * y1 / z + K.cy
    uu, vv = np.meshgrid(np.arange(np.ceil(u0), np.floor(u1) + 1),
                         np.arange(np.ceil(v0), np.floor(v1) + 1))
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    return uv, np.full(len(uv), z)


def _joint(kind: JointType, axis: tuple[float, float, float],
           origin: tuple[float, float, float]) -> Joint:
    return Joint(kind, np.array(axis, float), np.array(origin, float), (0.0, 1.0))


@pytest.mark.parametrize("joint,want", [
    (None, L.FIXED),
    (_joint("revolute", (0, 1, 0), (-0.3, 0, 2)), L.HINGE_LEFT),
    (_joint("revolute", (0, -1, 0), (0.3, 0, 2)), L.HINGE_RIGHT),
    (_joint("revolute", (1, 0, 0), (0, -0.2, 2)), L.HINGE_TOP),
    (_joint("revolute", (1, 0, 0), (0, 0.2, 2)), L.HINGE_BOTTOM),
    (_joint("revolute", (0, 0, -1), (0, 0, 2)), L.TURN_NORMAL),
    (_joint("prismatic", (0, 0, -1), (0, 0, 2)), L.SLIDE_NORMAL),
    (_joint("prismatic", (0.2, 0, -1), (0, 0, 2)), L.SLIDE_NORMAL),
    (_joint("prismatic", (1, 0, 0), (0, 0, 2)), L.SLIDE_PLANE),
    (_joint("prismatic", (0, 1, 0.3), (0, 0, 2)), L.SLIDE_PLANE),
])
def test_motion_rule_on_a_panel(joint: Joint | None, want: int) -> None:
    uv, z = _panel(-0.3, 0.3, -0.2, 0.2)
    assert len(uv) > 300
    assert L.motion_class(joint, uv, z, K, EYE) == want


def test_turning_in_place_seen_from_the_side() -> None:
    """A cap (vertical axis) seen from the side: no face across the axis, but it lies
    around its axis, so it turns; the same half-cylinder hinged on its edge does not."""
    theta = np.linspace(-1.4, 1.4, 40)
    ys = np.linspace(-0.05, 0.05, 20)
    tt, yy = np.meshgrid(theta, ys)
    r = 0.1
    pts = np.stack([r * np.sin(tt), yy, 2.0 - r * np.cos(tt)], -1).reshape(-1, 3)
    uv = np.stack([K.fx * pts[:, 0] / pts[:, 2] + K.cx, K.fy * pts[:, 1] / pts[:, 2] + K.cy], 1)
    cap = _joint("revolute", (0, 1, 0), (0, 0, 2))
    assert L.axis_coherence(pts, cap) < L.TURN_COHERENCE
    assert L.motion_class(cap, uv, pts[:, 2], K, EYE) == L.TURN_NORMAL
    edge = _joint("revolute", (0, 1, 0), (-0.1, 0, 2))
    assert L.motion_class(edge, uv, pts[:, 2], K, EYE) == L.HINGE_LEFT


def test_without_depth() -> None:
    """No valid depth: the object box gives the normal, the image line the hinge side."""
    uv, _ = _panel(-0.3, 0.3, -0.2, 0.2)
    zero = np.zeros(len(uv))
    box = AABB(np.array([-0.3, -0.2, 2.0]), np.array([0.3, 0.2, 2.4]))  # front face at -z
    drawer = _joint("prismatic", (0, 0, -1), (0, 0, 2))
    assert L.motion_class(drawer, uv, zero, K, EYE, box) == L.SLIDE_NORMAL
    assert L.motion_class(drawer, uv, zero, K, EYE) == L.IGNORE  # no normal at all
    door = _joint("revolute", (0, 1, 0), (0.3, 0, 2))
    assert L.motion_class(door, uv, zero, K, EYE) == L.HINGE_RIGHT
    knob_side = _joint("revolute", (0, 1, 0), (0.0, 0, 2))  # line through the middle
    assert L.motion_class(knob_side, uv, zero, K, EYE) == L.TURN_NORMAL
    assert L.motion_class(door, np.zeros((0, 2)), np.zeros(0), K, EYE) == L.IGNORE


def test_plane_fit_ignores_a_far_sliver() -> None:
    """A drawer front plus a few pixels of its back seen through the gap above it: the
    front's normal still wins (a plain PCA tilts towards the back)."""
    uv, z = _panel(-0.3, 0.3, -0.1, 0.1)
    back_uv, back_z = _panel(-0.3, 0.3, -0.125, -0.11, z=2.0)
    back_z = back_z + 0.4
    pts = L.frame_points(np.concatenate([uv, back_uv]), np.concatenate([z, back_z]), K, EYE)
    planes = L.dominant_planes(pts)
    assert abs(planes[0][0][2]) > 0.99


# --- a Meta-World dial (shared data) -------------------------------------------------------------


def _dial_xml() -> Path:
    return Path(os.environ.get("PHYSGRAPH_DATA", "")) / "metaworld_objects" / "objects" / \
        "dial.xml"


@pytest.mark.skipif(not _dial_xml().is_file(),
                    reason="Meta-World objects not in PHYSGRAPH_DATA (metaworld_objects/)")
def test_metaworld_dial_turns_about_its_normal(tmp_path: Path) -> None:
    from physgraph_bench.cli.scene_cmd import make_scene

    out = tmp_path / "dial"
    assert make_scene(["--seed", "1", "--out", str(out), "--frames", "4", "--size",
                       f"{W}x{H}", "--assets", str(_dial_xml())]) == 0
    t = L.SceneTargets(out)
    dial = next(o for o in t.graph.objects if o.label == "dial")
    assert L.CATEGORY_CLASSES[L.category_class(dial.label)] == "other"  # no KB category
    (knob,) = [p for p in dial.parts if p.joint is not None]
    pid = int(knob.id)
    seen = 0
    for i in range(len(t)):
        f = t.frame(i)
        px = f.part == pid
        if not px.any():
            continue
        seen += 1
        assert set(np.unique(f.motion[px])) == {L.TURN_NORMAL}
        assert set(np.unique(f.part_class[px])) == {L.PART_CLASSES.index("knob")}
    assert seen >= 1
