"""Meta-World object files as scaled scene assets (``synth/metaworld.py``).

Expected masses, ranges and axes are read from the MJCF with mujoco here, independently of
the loader: body masses of the object (the scene's table and wall left out) times s^3,
slide ranges times s, hinge ranges as they are, axes the file's turned into the asset
frame. Sizes are checked against plausible real sizes written here, not the table's.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.errors import InputError
from physgraph_bench.synth import materials as synth_materials
from physgraph_bench.synth.asset_labels import PART_WORDS
from physgraph_bench.synth.assets import AssetSpec
from physgraph_bench.synth.catalog import file_entry
from physgraph_bench.synth.metaworld import (
    LEFT_OUT,
    METAWORLD_ASSETS,
    METAWORLD_TABLE,
    SCENE_BODIES,
    MetaWorldRow,
    metaworld_asset,
    metaworld_scale,
)
from physgraph_bench.synth.mjcf_asset import load_mjcf_asset

DATA = synth_materials.data_dir()
FOLDER = DATA / "metaworld_objects" / "objects"
needs_data = pytest.mark.skipif(not FOLDER.is_dir(), reason=f"shared data folder {FOLDER} "
                                "absent")
ROWS = {r.name: r for r in METAWORLD_TABLE}

# Plausible real sizes, metres: (width lo, hi), (height lo, hi).
PLAUSIBLE = {
    "drawer": ((0.4, 1.0), (0.4, 1.0)), "doorlockB": ((0.5, 1.2), (0.4, 1.2)),
    "doorlockA": ((0.25, 0.6), (0.2, 0.6)), "window": ((0.6, 1.6), (0.8, 1.8)),
    "window_horiz": ((0.6, 1.6), (0.6, 1.6)), "laptop": ((0.28, 0.42), (0.01, 0.06)),
    "box": ((0.2, 0.6), (0.1, 0.4)), "coffeemachine": ((0.15, 0.45), (0.25, 0.5)),
    "buttonbox": ((0.05, 0.2), (0.05, 0.2)), "faucet": ((0.05, 0.3), (0.15, 0.45)),
    "dial": ((0.03, 0.15), (0.02, 0.1)), "lever": ((0.1, 0.4), (0.15, 0.5)),
    "handle_press": ((0.1, 0.4), (0.1, 0.4)), "shelf": ((0.4, 1.2), (1.0, 2.2)),
}
LABELS = {  # part labels, parents first
    "drawer": ["body", "drawer"], "doorlockB": ["body", "door"],
    "doorlockA": ["body", "knob"], "window": ["body", "door"],
    "window_horiz": ["body", "door"], "laptop": ["body", "lid"], "box": ["body", "lid"],
    "coffeemachine": ["body", "button"], "buttonbox": ["body", "button"],
    "faucet": ["body", "handle"], "dial": ["knob"], "lever": ["body", "handle"],
    "handle_press": ["body", "handle"], "shelf": ["body"],
}


def _raw(row: MetaWorldRow) -> tuple[float, list[tuple[str, float, np.ndarray]]]:
    """Object mass (kg) and joints (type, range span, world axis) of the file, read with
    mujoco; scene bodies and their subtrees left out; a free joint: its lift slide."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(DATA / row.path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = {b for b in range(model.nbody) if model.body(b).name in SCENE_BODIES}
    for b in range(model.nbody):
        if int(model.body_parentid[b]) in scene and b:
            scene.add(b)
    mass = sum(float(model.body_mass[b]) for b in range(1, model.nbody) if b not in scene)
    joints = []
    for j in range(model.njnt):
        if int(model.jnt_bodyid[j]) in scene:
            continue
        t = int(model.jnt_type[j])
        if t == mujoco.mjtJoint.mjJNT_FREE:
            assert row.free_lift is not None
            joints.append(("prismatic", row.free_lift, np.array([0.0, 0.0, 1.0])))
        else:
            lo, hi = model.jnt_range[j]
            kind = "revolute" if t == mujoco.mjtJoint.mjJNT_HINGE else "prismatic"
            joints.append((kind, float(hi - lo), np.array(data.xaxis[j])))
    return mass, joints


@pytest.fixture(scope="module")
def assets() -> dict[str, AssetSpec]:
    return {r.name: metaworld_asset(DATA / r.path) for r in METAWORLD_TABLE}


def test_table_and_exports_are_consistent() -> None:
    assert set(ROWS) == set(PLAUSIBLE) == set(LABELS)
    assert METAWORLD_ASSETS == tuple(f"metaworld_objects/objects/{n}.xml" for n in ROWS)
    assert not set(ROWS) & set(LEFT_OUT)
    for r in METAWORLD_TABLE:
        assert r.placement in ("wall", "floor", "surface") and r.scale > 0
        assert all(lab in PART_WORDS for _, lab in r.part_labels)


@needs_data
def test_every_top_level_file_is_in_the_table_or_left_out_with_a_reason() -> None:
    names = {p.stem for p in FOLDER.glob("*.xml")}
    assert names == set(ROWS) | set(LEFT_OUT)
    with pytest.raises(InputError, match="free joint"):
        file_entry(FOLDER / "hammer.xml")


@needs_data
@pytest.mark.parametrize("name", sorted(ROWS))
def test_asset_joints_size_labels_and_placement(name: str, assets: dict[str, AssetSpec]
                                                ) -> None:
    row, asset = ROWS[name], assets[name]
    assert tuple(p.joint.type for p in asset.parts if p.joint) == row.joints
    assert [p.label for p in asset.parts] == LABELS[name]
    assert all(p.label in PART_WORDS and p.label != "helper" for p in asset.parts)
    lo, hi = asset.bounds()
    ext = hi - lo
    assert lo == pytest.approx([-ext[0] / 2, -ext[1] / 2, 0.0], abs=1e-6)
    (wlo, whi), (hlo, hhi) = PLAUSIBLE[name]
    assert wlo <= ext[0] <= whi and hlo <= ext[2] <= hhi, ext
    assert ext == pytest.approx(row.size, abs=0.01)
    assert metaworld_scale(DATA / row.path) == row.scale
    entry = file_entry(DATA / row.path)
    assert entry.placement == row.placement
    assert entry.build(np.random.default_rng(0)).label == row.label


@needs_data
@pytest.mark.parametrize("name", sorted(ROWS))
def test_masses_ranges_and_axes_follow_the_file(name: str, assets: dict[str, AssetSpec]
                                                ) -> None:
    row, asset = ROWS[name], assets[name]
    s = row.scale
    mass, raw = _raw(row)
    assert sum(p.mass_kg for p in asset.parts) == pytest.approx(mass * s ** 3, rel=1e-9)
    ours = [p.joint for p in asset.parts if p.joint is not None]
    assert len(ours) == len(raw)
    rot = asset.frame_from_file[:3, :3] / s  # file -> asset rotation
    for j, (kind, span, axis) in zip(ours, raw):
        assert j.type == kind
        want = span * s if kind == "prismatic" else span
        assert j.limits[1] - j.limits[0] == pytest.approx(want, rel=1e-9)
        assert j.limits[0] == pytest.approx(0.0, abs=1e-9) or j.limits[0] < 0 < j.limits[1]
        assert abs(float(rot @ axis @ j.axis)) == pytest.approx(1.0, abs=1e-9)
    # masses of the parts, one by one, scale with s^3 against the unscaled load
    plain = load_mjcf_asset(DATA / row.path, exclude_bodies=SCENE_BODIES,
                            geom_groups=(0, 1, 2), part_labels=dict(row.part_labels),
                            free_lift=row.free_lift)
    assert [p.mass_kg for p in asset.parts] == pytest.approx(
        [p.mass_kg * s ** 3 for p in plain.parts], rel=1e-9)


def _centroid(asset: AssetSpec, k: int, states: dict[int, float] | None = None
              ) -> np.ndarray:
    v = np.concatenate([m.vertices for m in asset.parts[k].meshes])
    mot = asset.part_motions(states)[k]
    return (mot[:3, :3] @ v.T).T.mean(0) + mot[:3, 3]


@needs_data
def test_fronts_closed_states_and_openings(assets: dict[str, AssetSpec]) -> None:
    # the file's front (-y, where the robot stands) is the asset's front
    for name in ("drawer", "coffeemachine", "buttonbox", "window_horiz", "doorlockB"):
        a = assets[name]
        assert _centroid(a, 1)[1] < _centroid(a, 0)[1], name
    drawer = assets["drawer"]
    assert drawer.parts[1].joint.axis == pytest.approx([0, -1, 0], abs=1e-9)
    for name in ("coffeemachine", "buttonbox"):  # pushed in: towards the back
        assert assets[name].parts[1].joint.axis == pytest.approx([0, 1, 0], abs=1e-9)
    sash = assets["window_horiz"].parts[1].joint
    assert abs(sash.axis[0]) == pytest.approx(1.0)
    assert assets["window"].parts[1].joint.axis == pytest.approx([0, 0, 1], abs=1e-9)
    # the laptop is closed at zero and opens upright at 90 degrees
    lap = assets["laptop"]
    assert lap.bounds()[1][2] < 0.06
    up = _centroid(lap, 1, {1: math.pi / 2})
    assert up[2] > 0.1 and lap.parts[1].joint.limits == pytest.approx((0.0, 1.57))
    # the box's lid lifts straight up off the box
    box = assets["box"]
    d = _centroid(box, 1, {1: 0.15}) - _centroid(box, 1)
    assert d == pytest.approx([0, 0, 0.15], abs=1e-9)


CHEST_MJCF = """<mujoco model="chest">
  <compiler angle="radian"/>
  <worldbody>
    <body name="table" pos="0 0 -0.5"><geom type="box" size="1 1 0.5" mass="50"/></body>
    <body name="chest">
      <geom type="box" size="0.2 0.15 0.1" pos="0 0 0.1" mass="2"/>
      <geom type="box" size="0.3 0.3 0.3" group="4" rgba="0 0 1 0.5" mass="0"/>
      <body name="drawer_link" pos="0 -0.15 0.1">
        <joint name="slide" type="slide" axis="0 -1 0" range="0 0.1"/>
        <geom type="box" size="0.18 0.01 0.08" mass="0.5"/>
      </body>
      <body name="dial" pos="0.1 -0.16 0.15">
        <joint name="hinge" type="hinge" axis="0 -1 0" range="0 1.2"/>
        <geom type="box" size="0.01 0.01 0.01" pos="0 -0.01 0" mass="0.1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_loader_scale_exclusions_groups_and_labels(tmp_path: Path) -> None:
    path = tmp_path / "chest.xml"
    path.write_text(CHEST_MJCF)
    kw = dict(exclude_bodies=("table",), geom_groups=(0, 1, 2),
              part_labels={"hinge": "knob"})
    one = load_mjcf_asset(path, **kw)
    two = load_mjcf_asset(path, scale=2.0, **kw)
    assert [p.label for p in one.parts] == ["body", "drawer", "knob"]
    assert [p.mass_kg for p in one.parts] == pytest.approx([2.0, 0.5, 0.1])
    assert [p.mass_kg for p in two.parts] == pytest.approx([16.0, 4.0, 0.8])
    ext = one.bounds()[1] - one.bounds()[0]
    assert ext == pytest.approx([0.4, 0.33, 0.2], abs=1e-6)  # no table, no collision box
    assert two.bounds() == pytest.approx(2 * one.bounds(), abs=1e-6)
    assert two.parts[1].joint.limits == pytest.approx((0.0, 0.2))
    assert two.parts[2].joint.limits == pytest.approx((0.0, 1.2))
    assert two.parts[2].joint.origin == pytest.approx(2 * one.parts[2].joint.origin)
    assert two.parts[2].joint.axis == pytest.approx(one.parts[2].joint.axis)
    plain = load_mjcf_asset(path)  # defaults: the table and the collision box are kept
    assert sum(p.mass_kg for p in plain.parts) == pytest.approx(52.6)
    assert plain.bounds()[1][0] == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(InputError, match="not in the model"):
        load_mjcf_asset(path, exclude_bodies=("nope",))
    with pytest.raises(InputError, match="not in the model"):
        load_mjcf_asset(path, part_labels={"nope": "door"})
    with pytest.raises(ValueError, match="scale"):
        load_mjcf_asset(path, scale=0.0)
