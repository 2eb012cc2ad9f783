"""Export each scene's graph (oracle detector and part segmenter, every 3rd frame) to MJCF
and URDF, load both, drive every joint through its range (``actuation_check``) and print
one JSON line per scene; a last line totals them. The same figures, on every frame, are
the export columns of ``physgraph bench``.

    .venv/bin/python scripts/check_exports.py bench/data/full/full_0*
"""
import json
import sys

from physgraph_bench.benchmark import _components, export_and_actuate
from physgraph_core.pipeline.run import SceneGraphBuilder
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource

total = {"graph_joints": 0, "joints": 0, "urdf_joints": 0, "passed": 0}
for scene in sys.argv[1:]:
    src = SceneFolderSource(SceneFolderConfig(path=scene, stride=3))
    src.load_gt_ids = True
    builder = SceneGraphBuilder(_components("oracle", "oracle"), up=src.up, frame_lookup=src.frame)
    for i in range(len(src)):
        builder.add_frame(src.frame(i))
    row = export_and_actuate(builder.finish(), scene)
    for key in total:
        total[key] += row["actuation"][key]
    print(json.dumps({"export_s": round(row["export_s"], 2), **row["actuation"]}),
          flush=True)
print(json.dumps({"total": total}))
