"""URDF and MJCF asset loaders: the shared habitat / PartNet assets and written MJCFs.

Expected joints, masses and counts are read from the URDF text here with xml.etree and
composed by hand, independently of yourdfpy and of the loader.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from physgraph_core.errors import InputError
from physgraph_bench.synth import materials as synth_materials
from physgraph_bench.synth.assets import AssetSpec
from physgraph_bench.synth.mjcf_asset import load_mjcf_asset, load_mjcf_details
from physgraph_bench.synth.urdf_asset import LoadedAsset, load_urdf_asset, load_urdf_details

DATA = synth_materials.data_dir()
HABITAT = DATA / "habitat_articulated"
BOTTLE = DATA / "partnet_mobility_3763" / "mobility.urdf"
needs_data = pytest.mark.skipif(not HABITAT.is_dir() or not BOTTLE.is_file(),
                                reason=f"shared data folder {DATA} absent")

URDFS = sorted(HABITAT.glob("*/*.urdf")) + [BOTTLE] if HABITAT.is_dir() else []
LABELS = {  # part labels per file, in the loader's order (parents first)
    "cabinet": ["body", "door", "door"],
    "door1": ["door"], "door2": ["door"], "door3": ["door"], "doubledoor": ["door", "door"],
    "fridge": ["body", "door", "door"], "fridge_static": ["body", "door", "door"],
    "kitchen_counter": ["body"] + ["drawer"] * 7,
    "mobility": ["body", "helper", "lid"],
}


# --- an independent reading of the URDF -----------------------------------------------


def _vec(text: str | None, default: str) -> np.ndarray:
    return np.array([float(t) for t in (text or default).replace(",", " ").split()])


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _origin(el: ET.Element) -> np.ndarray:
    o = el.find("origin")
    t = np.eye(4)
    if o is not None:
        t[:3, :3] = _rpy(*_vec(o.get("rpy"), "0 0 0"))
        t[:3, 3] = _vec(o.get("xyz"), "0 0 0")
    return t


def _urdf(path: Path) -> tuple[dict[str, ET.Element], dict[str, ET.Element]]:
    """Joints by name and by child link."""
    root = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    return joints, {j.find("child").get("link"): j for j in joints.values()}


def _joint_frame(path: Path, name: str, values: dict[str, float]) -> np.ndarray:
    """World (file root) frame of joint ``name``: compose origins and the motions of the
    joints above it at ``values`` along the chain from the root."""
    joints, by_child = _urdf(path)
    chain = []
    j = joints[name]
    while j is not None:
        chain.append(j)
        j = by_child.get(j.find("parent").get("link"))
    t = np.eye(4)
    for j in reversed(chain):
        t = t @ _origin(j)
        if j is joints[name]:
            break
        q = values.get(j.get("name"), 0.0)
        axis = _vec(j.find("axis").get("xyz") if j.find("axis") is not None else None,
                    "1 0 0")
        axis = axis / np.linalg.norm(axis)
        m = np.eye(4)
        if j.get("type") == "prismatic":
            m[:3, 3] = axis * q
        elif j.get("type") in ("revolute", "continuous"):
            k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                          [-axis[1], axis[0], 0]])
            m[:3, :3] = np.eye(3) + math.sin(q) * k + (1 - math.cos(q)) * k @ k
        t = t @ m
    return t


def _link_masses(path: Path) -> dict[str, float]:
    out = {}
    for link in ET.parse(path).getroot().findall("link"):
        m = link.find("inertial/mass")
        if m is not None:
            out[link.get("name")] = float(m.get("value"))
    return out


def _centroid(asset: AssetSpec, k: int, states: dict[int, float]) -> np.ndarray:
    v = np.concatenate([m.vertices for m in asset.parts[k].meshes])
    mot = asset.part_motions(states)[k]
    return (mot[:3, :3] @ v.T).T.mean(0) + mot[:3, 3]


@pytest.fixture(scope="module")
def loaded() -> dict[str, LoadedAsset]:
    return {p.stem: load_urdf_details(p) for p in URDFS}


# --- shared data --------------------------------------------------------------------------


@needs_data
def test_every_urdf_loads_with_labels_and_joint_counts(loaded: dict[str, LoadedAsset]
                                                       ) -> None:
    assert set(loaded) == set(LABELS)
    for path in URDFS:
        asset = loaded[path.stem].asset
        assert [p.label for p in asset.parts] == LABELS[path.stem], path.stem
        joints, _ = _urdf(path)
        types = [j.get("type") for j in joints.values()]
        ours = [p.joint.type for p in asset.parts if p.joint is not None]
        assert ours.count("revolute") == types.count("revolute") + types.count("continuous")
        assert ours.count("prismatic") == types.count("prismatic")
        assert all(len(p.meshes) == len(p.colors) for p in asset.parts)
        assert all(0.0 <= c <= 1.0 for p in asset.parts for rgb in p.colors for c in rgb)


@needs_data
def test_joints_match_the_raw_urdf_through_the_normalising_transform(
        loaded: dict[str, LoadedAsset]) -> None:
    for path in URDFS:
        info = loaded[path.stem]
        joints, _ = _urdf(path)
        # Closed state: zero wherever the range holds it; the PartNet cap (range
        # -0.108..-0.008) closes at its lower limit, where it sits down on the neck.
        expected_values = {n: 0.0 for n, j in joints.items() if j.get("type") != "fixed"}
        if path == BOTTLE:
            expected_values["joint_2"] = float(joints["joint_2"].find("limit").get("lower"))
        assert info.file_values == pytest.approx(expected_values)
        tf = info.frame_from_file
        assert np.array_equal(tf, info.asset.frame_from_file)
        rot = tf[:3, :3] / info.scale
        assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) and np.linalg.det(rot) > 0
        for k, part in enumerate(info.asset.parts):
            name = info.joint_names[k]
            if name is None:
                assert part.joint is None
                continue
            el = joints[name]
            frame = _joint_frame(path, name, expected_values)
            axis = frame[:3, :3] @ _vec(el.find("axis").get("xyz"), "1 0 0")
            axis /= np.linalg.norm(axis)
            sign = info.joint_signs[name]
            assert np.allclose(part.joint.axis, sign * rot @ axis, atol=1e-9), name
            assert np.allclose(part.joint.origin, (tf @ [*frame[:3, 3], 1.0])[:3],
                               atol=1e-9), name
            c = expected_values[name]
            if el.get("type") == "continuous":
                assert part.joint.limits == pytest.approx((-math.pi, math.pi))
            else:
                lim = el.find("limit")
                lo, hi = float(lim.get("lower")), float(lim.get("upper"))
                want = sorted((sign * (lo - c), sign * (hi - c)))
                assert part.joint.limits == pytest.approx(want), name
                assert part.joint.limits[0] >= 0.0 or lo < c < hi  # positive opens
            assert sign == (-1.0 if _range_below_closed(el, c) else 1.0)


def _range_below_closed(el: ET.Element, closed: float) -> bool:
    """Whether a joint's whole range lies at or below its closed value (axis flipped)."""
    lim = el.find("limit")
    if el.get("type") == "continuous" or lim is None:
        return False
    return float(lim.get("upper")) <= closed and float(lim.get("lower")) < closed


@needs_data
def test_masses_are_the_urdf_link_masses(loaded: dict[str, LoadedAsset]) -> None:
    for path in URDFS:
        info = loaded[path.stem]
        masses = _link_masses(path)
        for k, part in enumerate(info.asset.parts):
            assert part.mass_kg == masses.get(info.part_names[k]), (path.stem, k)
    assert [p.mass_kg for p in loaded["fridge"].asset.parts] == [70.0, 8.0, 6.0]
    assert [p.mass_kg for p in loaded["kitchen_counter"].asset.parts][0] == 120.0
    assert [p.mass_kg for p in loaded["cabinet"].asset.parts] == [25.0, 2.0, 2.0]
    assert all(p.mass_kg is None for p in loaded["mobility"].asset.parts)  # volume x rho


@needs_data
def test_normalised_frame_bottom_front_and_motions(loaded: dict[str, LoadedAsset]) -> None:
    for stem, info in loaded.items():
        lo, hi = info.asset.bounds()
        assert lo[2] == pytest.approx(0.0, abs=1e-9), stem
        assert (lo[:2] + hi[:2]) == pytest.approx([0.0, 0.0], abs=1e-9), stem
    counter = loaded["kitchen_counter"].asset
    assert counter.bounds()[1][2] == pytest.approx(0.98, abs=0.01)  # ~1 m tall, not 3 m
    for k in counter.articulated():  # drawers slide out horizontally towards -y
        j = counter.parts[k].joint
        assert abs(j.axis[2]) < 1e-9
        d = _centroid(counter, k, {k: j.limits[1]}) - _centroid(counter, k, {})
        assert d == pytest.approx([0.0, -j.limits[1], 0.0], abs=1e-9)
    for stem in ("fridge", "fridge_static", "door1", "door2", "door3", "doubledoor"):
        asset = loaded[stem].asset
        for k in asset.articulated():  # vertical hinges; doors swing out towards -y
            j = asset.parts[k].joint
            assert abs(j.axis[2]) > 0.999, stem
            d = _centroid(asset, k, {k: 0.2}) - _centroid(asset, k, {})
            assert d[1] < -0.05 and abs(d[2]) < 1e-9, stem
            d = _centroid(asset, k, {k: j.limits[1]}) - _centroid(asset, k, {})
            assert d[1] < -0.1, stem
    fridge = loaded["fridge"].asset
    assert fridge.bounds()[1][2] == pytest.approx(1.92, abs=0.01)
    cabinet = loaded["cabinet"].asset  # sliding doors: sideways, in front of the body
    body_y = _centroid(cabinet, 0, {})[1]
    for k in cabinet.articulated():
        j = cabinet.parts[k].joint
        assert abs(j.axis[0]) == pytest.approx(1.0, abs=1e-9)
        assert _centroid(cabinet, k, {})[1] < body_y - 0.1
    bottle = loaded["mobility"]
    helper, lid = bottle.asset.parts[1], bottle.asset.parts[2]
    assert not helper.meshes and helper.joint.type == "prismatic"
    assert helper.joint.axis == pytest.approx([0, 0, 1], abs=1e-9)  # the cap lifts up
    assert lid.attached_to == 1 and lid.joint.type == "revolute"
    up = _centroid(bottle.asset, 2, {1: helper.joint.limits[1]})
    assert up - _centroid(bottle.asset, 2, {}) == pytest.approx([0, 0, 0.1], abs=1e-9)
    assert max(lid.colors[0]) < 0.2  # black cap (MTL Kd 0.11)


@needs_data
def test_labels_materials_and_overrides() -> None:
    fridge = load_urdf_asset(HABITAT / "fridge" / "fridge.urdf")
    assert fridge.label == "fridge" and {p.material for p in fridge.parts} == {"steel"}
    bottle = load_urdf_asset(BOTTLE, materials={"body": "pet"}, scale=0.15)
    assert bottle.label == "bottle"
    assert [p.material for p in bottle.parts if p.meshes] == ["pet", "polypropylene"]
    assert bottle.bounds()[1][2] == pytest.approx(0.15 * 1.741, abs=0.01)
    assert bottle.parts[1].joint.limits == pytest.approx((0.0, 0.015))
    counter = load_urdf_asset(HABITAT / "kitchen_counter" / "kitchen_counter.urdf",
                              label="counter")
    assert counter.label == "counter" and counter.source.startswith("urdf:")
    with pytest.raises(InputError, match="unknown material 'unobtainium'"):
        load_urdf_asset(BOTTLE, materials={"lid": "unobtainium"})


# --- bad input --------------------------------------------------------------------------

_GOOD_LINKS = """<?xml version="1.0"?>
<robot name="t">
  <link name="base"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
  <link name="lid"><visual><geometry>{geom}</geometry></visual></link>
  <joint name="hinge" type="{jtype}">
    <parent link="base"/>
    <child link="{child}"/>
    <axis xyz="{axis}"/>
    <limit lower="0" upper="1"/>
  </joint>
</robot>
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.urdf"
    p.write_text(text)
    return p


def _line_of(text: str, marker: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if marker in line)


@pytest.mark.parametrize(("kw", "marker", "what"), [
    ({"geom": '<mesh filename="nope.obj"/>'}, "nope.obj", "not found"),
    ({"axis": "0 0 0"}, "<axis", "zero axis"),
    ({"child": "ghost"}, "ghost", "does not exist"),
    ({"jtype": "floating"}, "<joint", "type 'floating'"),
])
def test_bad_urdf_names_file_and_line(tmp_path: Path, kw: dict[str, str], marker: str,
                                      what: str) -> None:
    fields = {"geom": '<box size="1 1 0.1"/>', "jtype": "revolute", "child": "lid",
              "axis": "0 0 1", **kw}
    text = _GOOD_LINKS.format(**fields)
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_urdf_asset(path)
    msg = str(err.value)
    assert what in msg and str(path) in msg and f"line {_line_of(text, marker)}" in msg


def test_good_primitive_urdf_and_unparseable_xml(tmp_path: Path) -> None:
    text = _GOOD_LINKS.format(geom='<box size="1 1 0.1"/>', jtype="revolute", child="lid",
                              axis="0 0 1")
    asset = load_urdf_asset(_write(tmp_path, text))
    assert [p.label for p in asset.parts] == ["body", "lid"]
    assert asset.bounds()[0][2] == pytest.approx(0.0)
    broken = text.replace("</joint>", "</jiont>")
    path = _write(tmp_path, broken)
    with pytest.raises(InputError) as err:
        load_urdf_asset(path)
    assert str(path) in str(err.value) and f"line {_line_of(broken, '</jiont>')}" in str(
        err.value)


# --- MJCF -------------------------------------------------------------------------------

# A cabinet whose front faces +x in the file (yawed 90 degrees): the loader turns it back.
CABINET_MJCF = """<mujoco model="box_cabinet">
  <compiler angle="radian"/>
  <asset><material name="oak" rgba="0.6 0.4 0.2 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="cabinet" pos="1 2 0" euler="0 0 1.5707963267948966">
      <geom type="box" size="0.4 0.25 0.45" pos="0 0 0.45" mass="20" material="oak"/>
      <body name="door" pos="0.38 -0.26 0.25">
        <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.6"/>
        <geom type="box" size="0.18 0.01 0.2" pos="-0.18 0 0" mass="3" rgba="0 1 0 1"/>
      </body>
      <body name="drawer" pos="-0.0 -0.26 0.75">
        <joint name="drawer_slide" type="slide" axis="0 -1 0" range="0 0.3"/>
        <geom type="box" size="0.18 0.2 0.06" pos="0 0.2 0" mass="2"/>
        <body name="drawer_handle" pos="0 -0.03 0">
          <geom type="capsule" size="0.01 0.06" euler="0 1.5707963 0" mass="0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_mjcf_cabinet_loads_with_joints_masses_and_frame(tmp_path: Path) -> None:
    import mujoco

    path = tmp_path / "cabinet.xml"
    path.write_text(CABINET_MJCF)
    info = load_mjcf_details(path)
    asset = info.asset
    assert asset.label == "box_cabinet" and asset.source.startswith("mjcf:")
    assert [p.label for p in asset.parts] == ["body", "door", "drawer"]
    assert [p.mass_kg for p in asset.parts] == pytest.approx([20.0, 3.0, 2.1])
    assert [p.joint.type if p.joint else None for p in asset.parts] == [
        None, "revolute", "prismatic"]
    assert asset.parts[0].colors == [pytest.approx((0.6, 0.4, 0.2))]
    assert len(asset.parts[2].meshes) == 2  # the welded handle rides in the drawer part
    lo, hi = asset.bounds()
    assert lo == pytest.approx([-0.4, -0.275, 0.0], abs=1e-6)  # floor plane left out
    assert hi == pytest.approx([0.4, 0.275, 0.9], abs=1e-6)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tf = info.frame_from_file
    for k, jid in ((1, 0), (2, 1)):
        j = asset.parts[k].joint
        assert j.axis == pytest.approx(tf[:3, :3] @ data.xaxis[jid], abs=1e-9)
        assert j.origin == pytest.approx((tf @ [*data.xanchor[jid], 1])[:3], abs=1e-9)
        assert j.limits == pytest.approx(tuple(model.jnt_range[jid]))
    assert asset.parts[1].joint.axis == pytest.approx([0, 0, 1], abs=1e-9)
    d = _centroid(asset, 2, {2: 0.3}) - _centroid(asset, 2, {})
    assert d == pytest.approx([0, -0.3, 0], abs=1e-9)
    d = _centroid(asset, 1, {1: 0.3}) - _centroid(asset, 1, {})
    assert d[1] < -0.04
    assert load_mjcf_asset(path, label="c", materials={"door": "glass"}).parts[1].material \
        == "glass"


def test_mjcf_free_joint_and_bad_xml(tmp_path: Path) -> None:
    path = tmp_path / "free.xml"
    path.write_text('<mujoco><worldbody><body name="b">\n<freejoint name="float"/>'
                    '<geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>')
    with pytest.raises(InputError) as err:
        load_mjcf_asset(path)
    assert "free joint 'float'" in str(err.value) and str(path) in str(err.value)
    assert "line 2" in str(err.value)
    path.write_text("<mujoco><worldbody><body></worldbod></mujoco>")
    with pytest.raises(InputError) as err:
        load_mjcf_asset(path)
    assert "cannot load MJCF" in str(err.value) and str(path) in str(err.value)


def test_mjcf_mesh_geoms_and_a_two_joint_body(tmp_path: Path) -> None:
    """A jar: cylinder body, mesh-geom cap with a slide then a hinge (a screw cap): the
    first joint becomes a mesh-less helper part, as PartNet's URDF helper link does."""
    import trimesh

    cap = trimesh.creation.box(extents=[0.1, 0.1, 0.02])
    cap.apply_translation([0.3, 0.0, 0.0])  # off-centre in its file: MuJoCo re-centres it
    cap.export(tmp_path / "cap.obj")
    path = tmp_path / "jar.xml"
    path.write_text("""<mujoco model="jar">
  <asset><mesh name="cap" file="cap.obj"/></asset>
  <worldbody>
    <body name="jar_body" pos="0.5 0.5 0.1">
      <geom type="cylinder" size="0.05 0.1" mass="0.4" rgba="0.9 0.9 1 1"/>
      <geom type="ellipsoid" size="0.02 0.02 0.01" pos="0 0 -0.09" rgba="0 0 0 0" mass="0.01"/>
      <body name="lid" pos="0 0 0.11">
        <joint name="lift" type="slide" axis="0 0 1" range="0 0.05"/>
        <joint name="twist" type="hinge" axis="0 0 1"/>
        <geom type="mesh" mesh="cap" pos="-0.3 0 0" mass="0.05"/>
      </body>
    </body>
  </worldbody>
</mujoco>
""")
    info = load_mjcf_details(path)
    asset = info.asset
    assert [p.label for p in asset.parts] == ["body", "lift", "lid"]  # helper, then lid
    assert info.joint_names == [None, "lift", "twist"]
    helper, lid = asset.parts[1], asset.parts[2]
    assert not helper.meshes and helper.joint.type == "prismatic" and helper.mass_kg is None
    assert lid.attached_to == 1 and lid.joint.limits == pytest.approx((-math.pi, math.pi))
    # body_mass counts invisible geoms too: they are part of the physical body
    assert [p.mass_kg for p in asset.parts] == pytest.approx([0.41, None, 0.05])
    assert len(asset.parts[0].meshes) == 1  # the invisible ellipsoid is left out
    assert asset.bounds()[1][2] == pytest.approx(0.22, abs=1e-6)
    assert np.allclose(lid.meshes[0].bounds, [[-0.05, -0.05, 0.2], [0.05, 0.05, 0.22]],
                       atol=1e-6)
    up = _centroid(asset, 2, {1: 0.05}) - _centroid(asset, 2, {})
    assert up == pytest.approx([0, 0, 0.05], abs=1e-9)
