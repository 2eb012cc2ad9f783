"""Drive every joint of an exported MJCF scene through its range and say which moved.

Why: an export that loads can still be useless to a robot — a part whose mesh is pinned
by a neighbour, a joint axis that does not match the graph, a scene that blows up under
contact. This check is what `physgraph bench` and `scripts/check_exports.py` report.

Method: a position actuator per joint (critically damped at ``hz`` on the joint's own
inertia), gravity compensated on every articulated body, so a tilted
slide is not read as a failure of the joint; each joint in turn, the others held at rest,
ramps from its lower to its upper limit (2 s), then holds (1 s). A joint *passes* if it ends within
``tol`` of its upper limit, the state stays finite with no MuJoCo instability warnings,
and the part's motion is about (hinge) or along (slide) the axis the scene graph
predicted (``predicted_axes``). A joint
that fails is reported with the bodies its part touches at the end, the usual cause
(a predicted mesh reaching into a neighbour, a door swinging into the floor).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

_WARNINGS = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")


@dataclass
class JointCheck:
    """One joint's outcome; ``blocked_by`` names the bodies its part touches at the end."""

    joint: str
    kind: str  # hinge | slide
    target: float
    reached: float
    passed: bool
    axis_error_deg: float  # between the named axis and the motion seen
    blocked_by: list[str] = field(default_factory=list)


@dataclass
class ActuationReport:
    scene: str
    joints: list[JointCheck]
    finite: bool
    warnings: int

    @property
    def passed(self) -> int:  # a joint that went unstable fails alone (see check_scene)
        return sum(j.passed for j in self.joints)

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "joints": len(self.joints), "passed": self.passed,
                "finite": self.finite, "warnings": self.warnings,
                "failed": [asdict(j) for j in self.joints if not j.passed]}


def joint_gains(model: Any, hz: float, gravity_error: float = 0.01
                ) -> dict[str, tuple[float, float]]:
    """(kp, kv) per hinge and slide joint: a critically damped ``hz`` response on the
    joint's own inertia at rest (the mass matrix diagonal), stiffened where gravity
    would hold the part more than ``gravity_error`` of its range off the target (a lid or
    a tilted door: the largest gravity load over five points of the range / that error).
    Gains from a fixed per-kg factor are unstable on light knobs and sluggish on heavy
    doors."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    omega = 2.0 * np.pi * hz
    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    out = {}
    probe = mujoco.MjData(model)  # the other joints at rest, this one moved through its range
    for j in range(model.njnt):
        if int(model.jnt_type[j]) not in kinds:  # not the freejoints of movable objects
            continue
        dof, adr = int(model.jnt_dofadr[j]), int(model.jnt_qposadr[j])
        m = float(inertia[dof, dof])
        lo, hi = (float(v) for v in model.jnt_range[j])
        load = 0.0
        for q in np.linspace(lo, hi, 5):
            probe.qpos[:] = model.qpos0
            probe.qvel[:] = 0.0
            probe.qpos[adr] = q
            mujoco.mj_forward(model, probe)
            load = max(load, abs(float(probe.qfrc_bias[dof])))
        kp = max(omega ** 2 * m, load / (gravity_error * max(hi - lo, 1e-6)))
        out[model.joint(j).name] = (kp, 2.0 * float(np.sqrt(kp * m)))
    return out


def add_actuators(root: ET.Element, model: Any, kind: str, hz: float,
                  prefix: str) -> list[str]:
    """One ``position`` (ctrlrange = the joint's limits) or ``velocity`` (ctrlrange = the
    range per second, both ways) actuator per hinge/slide joint of ``model`` (compiled
    from ``root``), named ``prefix + joint``; returns the joint names in actuator order."""
    act = root.find("actuator")
    if act is None:
        act = ET.SubElement(root, "actuator")
    gains = joint_gains(model, hz)
    for name, (kp, kv) in gains.items():
        lo, hi = (float(v) for v in model.joint(name).range)
        if kind == "position":
            ET.SubElement(act, "position", name=f"{prefix}{name}", joint=name, kp=repr(kp),
                          kv=repr(kv), ctrlrange=f"{lo!r} {hi!r}", ctrllimited="true")
        elif kind == "velocity":  # tracks within 5 % despite the joint's own damping
            span = hi - lo
            damping = float(model.dof_damping[int(model.joint(name).dofadr[0])])
            ET.SubElement(act, "velocity", name=f"{prefix}{name}", joint=name,
                          kv=repr(kv / 2.0 + 20.0 * damping),
                          ctrlrange=f"{-span!r} {span!r}", ctrllimited="true")
        else:
            raise ValueError(f"actuators must be position, velocity or none, got {kind!r}")
    return list(gains)


def _actuated_xml(xml_path: Path, hz: float) -> tuple[bytes, list[str]]:
    """The scene with gravity compensation on every articulated body and one position
    actuator per joint (the check's own: an exported scene's actuators are set aside)."""
    import mujoco

    base = mujoco.MjModel.from_xml_path(str(xml_path))
    root = ET.parse(xml_path).getroot()
    for old in root.findall("actuator"):
        root.remove(old)
    joints = list(joint_gains(base, hz))
    moving = {base.body(int(base.joint(n).bodyid[0])).name for n in joints}
    for body in root.iter("body"):
        if body.get("name") in moving:
            body.set("gravcomp", "1")
    add_actuators(root, base, "position", hz, "check_")
    return ET.tostring(root), joints


def _axis_error(motion: np.ndarray, axis: np.ndarray) -> float:
    """Degrees between ``axis`` and the summed velocity direction of the moving body
    (angular for hinges, linear for slides; summed, so turns past 180 deg still count)."""
    norm = float(np.linalg.norm(motion))
    if norm < 1e-9:
        return 90.0
    cos = abs(float(motion @ axis)) / (norm * float(np.linalg.norm(axis)))
    return float(np.degrees(np.arccos(min(1.0, cos))))


def _load(xml_path: Path, hz: float) -> tuple[Any, list[str]]:
    import mujoco

    text, joints = _actuated_xml(xml_path, hz)
    tmp = xml_path.with_name(".actuation_check.xml")  # beside it: mesh paths are relative
    tmp.write_bytes(text)
    try:
        return mujoco.MjModel.from_xml_path(str(tmp)), joints
    finally:
        tmp.unlink(missing_ok=True)


def _touching(model: Any, data: Any, body: int) -> list[str]:
    names = set()
    for i in range(data.ncon):
        c = data.contact[i]
        pair = (int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2]))
        if body in pair:
            names.add(model.body(pair[1] if pair[0] == body else pair[0]).name)
    return sorted(names)


def predicted_axes(graph: Any, xml_path: Path) -> dict[str, np.ndarray]:
    """Joint name in ``xml_path`` -> the graph's predicted world axis, through the
    exporter's ``id:<name>`` custom texts (names are sanitized, ids are not)."""
    by_id = {p.id: np.asarray(p.joint.axis, float) for o in graph.objects for p in o.parts
             if p.joint is not None}
    return {t.get("name").removeprefix("id:"): by_id[t.get("data")]
            for t in ET.parse(xml_path).getroot().iter("text")
            if t.get("name", "").startswith("id:") and t.get("data") in by_id}


def check_scene(xml_path: Path, expected_axes: dict[str, np.ndarray] | None = None,
                ramp_s: float = 2.0, hold_s: float = 1.0, hz: float = 2.0, tol: float = 0.05,
                max_axis_error_deg: float = 1.0) -> ActuationReport:
    """Ramp each joint of ``xml_path`` (an exported ``scene.xml``) in turn from its lower
    to its upper limit, the others held at rest (two neighbours' doors opened together
    may hit each other; one at a time is what a robot does). The motion is compared with
    ``expected_axes`` (``predicted_axes(graph, xml_path)``) where given, else with the
    axis the XML names."""
    import mujoco

    xml_path = Path(xml_path)
    previous = mujoco.get_mju_user_warning()
    # instability shows in data.warning per joint; MuJoCo would also print it and write
    # MUJOCO_LOG.TXT into the cwd
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        return _check(mujoco, xml_path, expected_axes, ramp_s, hold_s, hz, tol,
                      max_axis_error_deg)
    finally:
        mujoco.set_mju_user_warning(previous)


def _check(mujoco: Any, xml_path: Path, expected_axes: dict[str, np.ndarray] | None,
           ramp_s: float, hold_s: float, hz: float, tol: float,
           max_axis_error_deg: float) -> ActuationReport:
    model, joints = _load(xml_path, hz)
    data = mujoco.MjData(model)
    ramp_steps = int(round(ramp_s / model.opt.timestep))
    hold_steps = int(round(hold_s / model.opt.timestep))
    rest = np.array([model.qpos0[model.joint(n).qposadr[0]] for n in joints])
    n_act = len(joints)
    finite, warnings, checks = True, 0, []
    for k, name in enumerate(joints):
        j = model.joint(name)
        body = int(j.bodyid[0])
        lo, hi = (float(v) for v in j.range)
        hinge = int(j.type[0]) == mujoco.mjtJoint.mjJNT_HINGE
        mujoco.mj_resetData(model, data)
        mujoco.mj_forward(model, data)
        motion = np.zeros(3)
        vel = np.zeros(6)
        data.ctrl[:n_act] = np.clip(rest, model.actuator_ctrlrange[:n_act, 0],
                                    model.actuator_ctrlrange[:n_act, 1])
        for step in range(ramp_steps + hold_steps):
            data.ctrl[k] = lo + (hi - lo) * min(1.0, step / max(1, ramp_steps))
            mujoco.mj_step(model, data)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
            motion += vel[:3] if hinge else vel[3:]  # world frame, at the body origin
        ok_state = bool(np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)))
        bad = sum(int(data.warning[getattr(mujoco.mjtWarning, w)].number) for w in _WARNINGS)
        finite, warnings = finite and ok_state, warnings + bad
        q = float(data.qpos[j.qposadr[0]])
        axis = (expected_axes or {}).get(name)
        err = _axis_error(motion, data.xaxis[j.id] if axis is None else axis)
        ok = (ok_state and not bad and abs(q - hi) <= tol * (hi - lo) + 1e-3
              and err <= max_axis_error_deg)
        checks.append(JointCheck(name, "hinge" if hinge else "slide", hi, q, ok, err,
                                 [] if ok else _touching(model, data, body)))
    return ActuationReport(xml_path.parent.parent.name, checks, finite, warnings)
