"""What a robot does with an exported MJCF, as functions: drive a joint with its exported
actuator, let the free objects settle, lift one with a mocap weld. The exporter uses the
settling to keep unsupported objects fixed; ``tests/test_exporters_robot.py`` asserts on
these, and ``scripts/robot_check.py`` reports them for benchmark runs."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np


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
    probe = xml.with_name(".lift_check.xml")  # beside it: mesh paths are relative
    probe.write_bytes(ET.tostring(root))
    try:
        model = mujoco.MjModel.from_xml_path(str(probe))
    finally:
        probe.unlink(missing_ok=True)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    b = model.body(body).id
    z0, start = float(data.xpos[b][2]), data.mocap_pos[0].copy()
    steps = int(1.0 / model.opt.timestep)
    for k in range(steps + int(0.5 / model.opt.timestep)):
        data.mocap_pos[0] = start + np.array([0.0, 0.0, height * min(1.0, k / steps)])
        mujoco.mj_step(model, data)
    return float(data.xpos[b][2]) - z0
