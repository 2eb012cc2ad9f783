"""Export each scene's graph (oracle detector, every 3rd frame) to MJCF and URDF, load
both, drive every joint to mid-range with a position actuator for 3 s and print one JSON
line per scene (joints in graph / MJCF / URDF, finite state, MuJoCo warnings, joints that
reached their target within 5 % of range, export seconds).

    .venv/bin/python scripts/check_exports.py bench/full/full_0*   # OUT: /tmp/physgraph_exports
"""
import json
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
import numpy as np, mujoco, yourdfpy
from physgraph_core.benchmark import _components
from physgraph_core.pipeline.run import SceneGraphBuilder
from physgraph_core.registry import load_registry
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

reg = load_registry()
rows = []
for scene in sys.argv[1:]:
    comps = _components("oracle")
    src = SceneFolderSource(SceneFolderConfig(path=scene, stride=3)); src.load_gt_ids = True
    b = SceneGraphBuilder(comps, up=src.up, frame_lookup=src.frame)
    for i in range(len(src)):
        b.add_frame(src.frame(i))
    g = b.finish()
    out = Path("/tmp/physgraph_exports") / Path(scene).name
    t = time.time()
    for name in ("mujoco", "urdf"):
        reg.create("exporter", {"name": name}, "exporter").export(g, out)
    export_s = time.time() - t
    xml = out / "mujoco" / "scene.xml"
    model = mujoco.MjModel.from_xml_path(str(xml)); m0 = model
    root = ET.parse(xml).getroot()
    act = ET.SubElement(root, "actuator")
    joints = [model.joint(j).name for j in range(model.njnt)]
    for j in joints:
        b = m0.joint(j).bodyid[0]; kp = 50.0 * max(1.0, float(m0.body_mass[b])); ET.SubElement(act, "position", name=f"a_{j}", joint=j, kp=repr(kp), kv=repr(0.2 * kp))
    act_xml = xml.with_name("actuated.xml"); act_xml.write_bytes(ET.tostring(root))
    m2 = mujoco.MjModel.from_xml_path(str(act_xml)); d = mujoco.MjData(m2)
    targets = {j: float(np.mean(m2.joint(j).range)) for j in joints}
    for j, tgt in targets.items():
        d.ctrl[m2.actuator(f"a_{j}").id] = tgt
    for _ in range(1500):
        mujoco.mj_step(m2, d)
    finite = bool(np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)))
    warns = sum(int(d.warning[w].number) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL))
    reached = sum(1 for j, tgt in targets.items()
                  if abs(d.qpos[m2.joint(j).qposadr[0]] - tgt) <= 0.05 * np.ptp(m2.joint(j).range) + 0.01)
    u = yourdfpy.URDF.load(str(out / "urdf" / "scene.urdf"))
    movable = [j for j in u.robot.joints if j.type in ("revolute", "prismatic", "continuous")]
    n_graph = sum(1 for o in g.objects for p in o.parts if p.joint is not None)
    row = dict(scene=Path(scene).name, objects=len(g.objects), graph_joints=n_graph,
               mjcf_joints=len(joints), urdf_joints=len(movable), finite=finite, warnings=warns,
               reached=reached, export_s=round(export_s, 2))
    print(json.dumps(row), flush=True)
