"""What a robot does with an exported MJCF, as functions: drive a joint with its exported
actuator, let the free objects settle, lift one with a mocap weld. The exporter uses the
settling to keep unsupported objects fixed; ``tests/test_exporters_robot.py`` asserts on
these, and ``scripts/robot_check.py`` reports them for benchmark runs."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np


def gravity_up(model: Any) -> np.ndarray:
    """The unit vector against the model's gravity."""
    gravity = np.asarray(model.opt.gravity, float)
    return -gravity / (np.linalg.norm(gravity) or 1.0)


def compile_beside(xml: Path, root: ET.Element, name: str) -> tuple[Any, Any]:
    """``root`` (an edited copy of ``xml``'s tree) compiled from a temporary file beside
    ``xml`` (mesh paths are relative), at rest: (model, data)."""
    import mujoco

    probe = xml.with_name(f".{name}_check.xml")
    probe.write_bytes(ET.tostring(root))
    try:
        model = mujoco.MjModel.from_xml_path(str(probe))
    finally:
        probe.unlink(missing_ok=True)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def free_bodies(model: Any) -> list[int]:
    """Ids of the bodies with a freejoint (the objects a robot can pick up)."""
    import mujoco

    return [int(model.jnt_bodyid[j]) for j in range(model.njnt)
            if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]


def settle_moves(model: Any, seconds: float) -> np.ndarray:
    """How far (m) each free body moves in ``seconds`` of simulation from rest, in
    ``free_bodies`` order."""
    import mujoco

    free = free_bodies(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    begin = data.xpos[free].copy()
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return np.linalg.norm(data.xpos[free] - begin, axis=1)


def drive_to_upper_limit(model: Any, actuator: int, seconds: float = 3.0
                         ) -> tuple[float, float, float, Any]:
    """Command ``actuator``'s joint to its upper limit from rest for ``seconds``; returns
    (the joint value reached, its lower limit, its upper limit, the final data)."""
    import mujoco

    data = mujoco.MjData(model)
    joint = model.joint(int(model.actuator(actuator).trnid[0]))
    lo, hi = (float(v) for v in joint.range)
    data.ctrl[actuator] = hi
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return float(data.qpos[int(joint.qposadr[0])]), lo, hi, data


def reaches_limit(reached: float, lo: float, hi: float) -> bool:
    """Within 5 % of the range (+ 1 mm) of the upper limit, as the actuation check says."""
    return bool(np.isfinite(reached) and abs(reached - hi) <= 0.05 * (hi - lo) + 1e-3)


def lift_with_weld(xml: Path, body: str, height: float = 0.1) -> float:
    """Weld ``body`` to a mocap body (a gripper, as far as physics goes) and raise the
    mocap ``height`` over 1 s, then hold 0.5 s; returns how far the body rose."""
    import mujoco

    root = ET.parse(xml).getroot()
    target = next(b for b in root.iter("body") if b.get("name") == body)
    ET.SubElement(root.find("worldbody"), "body", name="gripper", mocap="true",
                  pos=target.get("pos"))
    eq = root.find("equality")
    if eq is None:
        eq = ET.SubElement(root, "equality")
    ET.SubElement(eq, "weld", body1="gripper", body2=body)
    model, data = compile_beside(xml, root, "lift")
    b = model.body(body).id
    z0, start = float(data.xpos[b][2]), data.mocap_pos[0].copy()
    steps = int(1.0 / model.opt.timestep)
    for k in range(steps + int(0.5 / model.opt.timestep)):
        data.mocap_pos[0] = start + np.array([0.0, 0.0, height * min(1.0, k / steps)])
        mujoco.mj_step(model, data)
    return float(data.xpos[b][2]) - z0


def with_free_probe(xml: Path, name: str, pos: str, mass: float, **geom: str) -> tuple[Any, Any]:
    """The exported scene plus a free body ``name`` (one geom) at ``pos``, compiled
    (``compile_beside``), at rest: (model, data)."""
    root = ET.parse(xml).getroot()
    body = ET.SubElement(root.find("worldbody"), "body", name=name, pos=pos)
    ET.SubElement(body, "freejoint")
    ET.SubElement(body, "inertial", pos="0 0 0", mass=repr(mass),
                  diaginertia=" ".join([repr(mass * 4e-4)] * 3))
    ET.SubElement(body, "geom", **geom)
    return compile_beside(xml, root, name)


def drawer_bottoms(model: Any) -> dict[int, int]:
    """Actuator id -> the bottom wall geom of the drawer it drives (``drawer_walls``)."""
    import mujoco

    out = {}
    for a in range(model.nu):
        joint = model.joint(int(model.actuator(a).trnid[0]))
        body = model.body(int(joint.bodyid[0])).name
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{body}_bottom")
        if g >= 0:
            out[a] = int(g)
    return out


def pull_a_box_in_the_drawer(xml: Path, actuator: int, half: float = 0.02, pull_s: float = 3.0,
                             hold_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Put a ``2 half`` box on the bottom of the drawer ``actuator`` drives, let it settle
    0.5 s, pull the drawer from its lower to its upper limit over ``pull_s`` (a gripper's
    pace, not a step), hold ``hold_s``; returns (how the box moved, how the drawer moved),
    world vectors from the settled start (m)."""
    import mujoco

    base = mujoco.MjModel.from_xml_path(str(xml))
    bottom = drawer_bottoms(base)[actuator]
    data0 = mujoco.MjData(base)
    mujoco.mj_forward(base, data0)
    up = gravity_up(base)
    rot = data0.geom_xmat[bottom].reshape(3, 3)
    thick = float(np.abs(rot.T @ up) @ base.geom_size[bottom])  # half-extent along up
    pos = data0.geom_xpos[bottom] + (thick + half + 1e-3) * up
    name = base.actuator(actuator).name
    model, data = with_free_probe(xml, "parcel", " ".join(repr(float(v)) for v in pos), 0.1,
                                  type="box", size=f"{half} {half} {half}",
                                  friction="1 0.005 0.0001")
    act = model.actuator(name).id
    joint = model.joint(int(model.actuator(act).trnid[0]))
    lo, hi = (float(v) for v in joint.range)
    drawer, parcel = int(joint.bodyid[0]), model.body("parcel").id
    data.ctrl[act] = lo
    for _ in range(int(0.5 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    box0, drawer0 = data.xpos[parcel].copy(), data.xpos[drawer].copy()
    ramp = int(pull_s / model.opt.timestep)
    for k in range(ramp + int(hold_s / model.opt.timestep)):
        data.ctrl[act] = lo + (hi - lo) * min(1.0, k / ramp)
        mujoco.mj_step(model, data)
    return data.xpos[parcel] - box0, data.xpos[drawer] - drawer0


def rides_along(box: np.ndarray, drawer: np.ndarray, tolerance: float = 0.1) -> bool:
    """The box came out with the drawer: its move is the drawer's to ``tolerance`` of the
    drawer's travel (+ 5 mm), so it neither stayed behind nor fell off."""
    travel = float(np.linalg.norm(drawer))
    return travel > 0 and float(np.linalg.norm(box - drawer)) <= tolerance * travel + 0.005
