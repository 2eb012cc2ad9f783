"""What a robot gets from exported scenes: per run folder, drive each joint with the
exported actuators, let the free objects settle, lift each free object with a mocap weld.

    physgraph run dataset.path=SCENE hydra.run.dir=RUN exporter=[json,mujoco] \\
        exporter.mujoco.actuators=position
    python scripts/robot_check.py RUN [RUN ...]

Prints, per run: joints that reach their upper limit (within 5 % of the range) over all
joints, free objects that move under 1 cm in 2 s, free objects a weld lifts 10 cm (within
1 cm); then the totals. The same checks as ``tests/test_exporters_robot.py``, measured
instead of asserted (a benchmark scene's false joints are in the count).
"""

from __future__ import annotations

import argparse
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np


def joints_reaching(model) -> tuple[int, int]:
    ok = 0
    for a in range(model.nu):
        data = mujoco.MjData(model)
        act = model.actuator(a)
        joint = model.joint(int(act.trnid[0]))
        lo, hi = (float(v) for v in joint.range)
        data.ctrl[a] = hi
        for _ in range(int(3.0 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        q = float(data.qpos[int(joint.qposadr[0])])
        ok += bool(np.isfinite(q) and abs(q - hi) <= 0.05 * (hi - lo) + 1e-3)
    return ok, model.nu


def free_bodies(model) -> list[int]:
    return [int(model.jnt_bodyid[j]) for j in range(model.njnt)
            if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]


def settled(model) -> tuple[int, int, float]:
    """(free bodies moving under 1 cm in 2 s, free bodies, the largest move in metres)."""
    free = free_bodies(model)
    if not free:
        return 0, 0, 0.0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = data.xpos[free].copy()
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    moved = np.linalg.norm(data.xpos[free] - start, axis=1)
    return int(np.sum(moved < 0.01)), len(free), float(moved.max())


def lifted(xml: Path, model, height: float = 0.1) -> tuple[int, int]:
    ok = 0
    names = [model.body(b).name for b in free_bodies(model)]
    for name in names:
        root = ET.parse(xml).getroot()
        target = next(b for b in root.iter("body") if b.get("name") == name)
        ET.SubElement(root.find("worldbody"), "body", name="gripper", mocap="true",
                      pos=target.get("pos"))
        eq = root.find("equality")
        if eq is None:
            eq = ET.SubElement(root, "equality")
        ET.SubElement(eq, "weld", body1="gripper", body2=name)
        probe = xml.with_name(".robot_check.xml")
        probe.write_bytes(ET.tostring(root))
        try:
            m = mujoco.MjModel.from_xml_path(str(probe))
        finally:
            probe.unlink(missing_ok=True)
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        b = m.body(name).id
        z0, start = float(d.xpos[b][2]), d.mocap_pos[0].copy()
        steps = int(1.0 / m.opt.timestep)
        for k in range(steps + int(0.5 / m.opt.timestep)):
            d.mocap_pos[0] = start + np.array([0.0, 0.0, height * min(1.0, k / steps)])
            mujoco.mj_step(m, d)
        ok += abs(float(d.xpos[b][2]) - z0 - height) <= 0.01
    return ok, len(names)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders with mujoco/scene.xml")
    args = ap.parse_args()
    totals = np.zeros(6, int)
    for run in args.runs:
        xml = run / "mujoco" / "scene.xml"
        model = mujoco.MjModel.from_xml_path(str(xml))
        calm, n_free, worst = settled(model)
        row = (*joints_reaching(model), calm, n_free, *lifted(xml, model))
        totals += row
        print(f"{run.name}: joints {row[0]}/{row[1]}, settled {row[2]}/{row[3]} (largest "
              f"move {100 * worst:.1f} cm), lifted {row[4]}/{row[5]}")
    print(f"all {len(args.runs)}: joints {totals[0]}/{totals[1]}, settled {totals[2]}/"
          f"{totals[3]}, lifted {totals[4]}/{totals[5]}")


if __name__ == "__main__":
    main()
