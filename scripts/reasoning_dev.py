"""Iterate on physical reasoning without re-running perception.

Perception of the full suite takes minutes per scene; reasoning on its 135 objects takes
about 25 s. ``perceive`` maps each scene once (oracle detector by default) and pickles
its tracked objects; ``reason`` reruns part segmentation, the reasoner and the joint
aggregation on them, scores the suite's articulation and mass as ``physgraph bench``
pools them (its figures equal the bench's on the same code), and lists every GT joint
that is missed, of the wrong type or more than 10 degrees off, and every predicted joint
that matches no GT joint (the paper's accuracy is over the predicted joints).

    python scripts/reasoning_dev.py perceive DATA/full CACHE
    python scripts/reasoning_dev.py reason DATA/full CACHE --part-segmenter oracle --out r.json

The cache holds pickled pipeline objects: rebuild it after a change to perception.
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from pathlib import Path
from typing import Any

from physgraph_bench.benchmark import Settings, _components, parse_settings
from physgraph_core.metrics.articulation import articulation_metrics
from physgraph_core.metrics.files import load_ground_truth
from physgraph_core.metrics.mass import mass_metrics
from physgraph_core.metrics.pooled import pooled_articulation
from physgraph_core.metrics.records import (false_joint_records, joint_records, object_pairs,
                                            object_records)
from physgraph_core.pipeline.params import PipelineParams
from physgraph_core.pipeline.reasoning import reason_object
from physgraph_core.pipeline.run import SceneGraphBuilder
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource


def _scenes(suite: Path) -> list[Path]:
    return [d for d in sorted(suite.iterdir())
            if not d.name.startswith(".") and (d / "gt" / "scene_graph.json").is_file()]


def perceive(suite: Path, cache: Path, detector: str, embedder: str = "color_hist",
             settings: Settings | None = None) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    for d in _scenes(suite):
        out = cache / f"{d.name}.pkl"
        if out.exists():
            continue
        t0 = time.perf_counter()
        src = SceneFolderSource(SceneFolderConfig(path=str(d)))
        comps = _components(detector, embedder=embedder, settings=settings)
        src.load_gt_ids = comps.need_ground_truth_ids()
        builder = SceneGraphBuilder(comps, up=src.up, frame_lookup=src.frame)
        for i in range(len(src)):
            builder.add_frame(src.frame(i))
        tracked = builder.perception.objects()
        tmp = out.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(tracked))
        tmp.replace(out)
        print(f"{d.name}: {len(tracked)} objects, {time.perf_counter() - t0:.0f} s", flush=True)


def reason(suite: Path, cache: Path, part_segmenter: str, detector: str,
           reasoner: str = "rules", settings: Settings | None = None) -> dict[str, Any]:
    comps = _components(detector, part_segmenter, reasoner=reasoner, settings=settings)
    mass = PipelineParams().mass
    rows, records, false, pairs_all, objects = [], [], [], [], []
    t0 = time.perf_counter()
    for pk in sorted(cache.glob("*.pkl")):
        d = suite / pk.stem
        src = SceneFolderSource(SceneFolderConfig(path=str(d)))
        src.load_gt_ids = comps.need_ground_truth_ids()
        tracked = pickle.loads(pk.read_bytes())
        objs = [reason_object(o, src.frame, comps.part_segmenter, comps.reasoner, src.up, mass)
                for o in tracked]
        truth = load_ground_truth(d)
        gt = truth.graph
        pairs = object_pairs(objs, gt.objects)
        seen = truth.visibility.observable() if truth.visibility is not None else None
        art, _ = articulation_metrics(objs, gt.objects, pairs, None, truth.points, seen)
        rows.append(art)
        objects += object_records(d.name, gt.objects, pairs)
        records += joint_records(d.name, pairs, truth.points)
        false += false_joint_records(d.name, objs, pairs, truth.points)
        pairs_all += pairs
    return {"articulation": pooled_articulation(rows), "mass": mass_metrics(pairs_all),
            "reasoning_s": round(time.perf_counter() - t0, 1), "joints": records,
            "false_joints": false, "objects": objects}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("perceive", "reason"))
    ap.add_argument("suite", type=Path, help="a suite folder of scene folders (DATA/full)")
    ap.add_argument("cache", type=Path, help="folder of pickled perception, one per scene")
    ap.add_argument("--detector", default="oracle")
    ap.add_argument("--part-segmenter", default="oracle")
    ap.add_argument("--embedder", default="color_hist", help="perceive: the embedder")
    ap.add_argument("--reasoner", default="rules", help="reason: the reasoner")
    ap.add_argument("--set", nargs="+", default=[], dest="settings", metavar="STAGE.KEY=VALUE",
                    help="backend config, as physgraph bench --set")
    ap.add_argument("--out", type=Path, help="write the figures and joint records here")
    args = ap.parse_args()
    settings = parse_settings(args.settings)
    if args.mode == "perceive":
        perceive(args.suite, args.cache, args.detector, args.embedder, settings)
        return
    result = reason(args.suite, args.cache, args.part_segmenter, args.detector, args.reasoner,
                    settings)
    a, m = result["articulation"], result["mass"]
    print(json.dumps({**a, "alde": m["alde"], "mnre": m["mnre"],
                      "reasoning_s": result["reasoning_s"]}))
    for r in result["joints"]:
        if "pred" not in r or r["pred_type"] != r["gt_type"] or r["oe_deg"] > 10.0:
            what = ("missed" if "pred" not in r else
                    f"-> {r['pred']} {r['pred_label']} {r['pred_type']} "
                    f"{r['oe_deg']:.0f} deg, {r['cost_m']:.2f} m")
            print(f"  {r['scene']} {r['object']} {r['gt']} {r['gt_label']} {r['gt_type']} {what}")
    for r in result["false_joints"]:
        print(f"  false: {r['scene']} {r['object']} {r['pred']} {r['pred_label']} "
              f"{r['pred_type']} on {r.get('on', '-')}")
    wrong: dict[tuple[str, str], int] = {}
    for o in result["objects"]:
        if o["pred_label"] != o["gt_label"]:
            key = (o["gt_label"], o["pred_label"] or "missed")
            wrong[key] = wrong.get(key, 0) + 1
    right = sum(o["pred_label"] == o["gt_label"] for o in result["objects"])
    print(f"objects: {right} / {len(result['objects'])} matched with the GT label; "
          "wrong: " + ", ".join(f"{g} -> {p} x{n}" for (g, p), n in sorted(
              wrong.items(), key=lambda kv: -kv[1])))
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
