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

import numpy as np
from scipy.spatial import cKDTree

from physgraph_core.benchmark import _components
from physgraph_core.metrics.articulation import articulation_metrics, joint_pairs
from physgraph_core.metrics.files import load_ground_truth
from physgraph_core.metrics.mass import mass_metrics
from physgraph_core.metrics.objects import OBJECT_IOU_MIN, match_objects
from physgraph_core.metrics.parts import PART_OVERLAP_RADIUS_M, overlap_fraction
from physgraph_core.metrics.pooled import pooled_articulation
from physgraph_core.pipeline.articulation import axis_angle
from physgraph_core.pipeline.params import PipelineParams
from physgraph_core.pipeline.reasoning import reason_object
from physgraph_core.pipeline.run import SceneGraphBuilder
from physgraph_plugins.datasets.scene_folder import SceneFolderConfig, SceneFolderSource


def _scenes(suite: Path) -> list[Path]:
    return [d for d in sorted(suite.iterdir())
            if not d.name.startswith(".") and (d / "gt" / "scene_graph.json").is_file()]


def perceive(suite: Path, cache: Path, detector: str, embedder: str = "color_hist") -> None:
    cache.mkdir(parents=True, exist_ok=True)
    for d in _scenes(suite):
        out = cache / f"{d.name}.pkl"
        if out.exists():
            continue
        t0 = time.perf_counter()
        src = SceneFolderSource(SceneFolderConfig(path=str(d)))
        comps = _components(detector, embedder=embedder)
        src.load_gt_ids = comps.need_ground_truth_ids()
        builder = SceneGraphBuilder(comps, up=src.up, frame_lookup=src.frame)
        for i in range(len(src)):
            builder.add_frame(src.frame(i))
        tracked = builder.perception.objects()
        tmp = out.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(tracked))
        tmp.replace(out)
        print(f"{d.name}: {len(tracked)} objects, {time.perf_counter() - t0:.0f} s", flush=True)


def _joint_records(scene: str, pairs: list[tuple[Any, Any]], gt_points: Any
                   ) -> list[dict[str, Any]]:
    """One record per GT joint of a matched object: matched part, types, angle, cost."""
    out = []
    for po, go in pairs:
        matches = {m.gt: m for m in joint_pairs(po, go, None, gt_points)}
        parts = {p.id: p for p in po.parts}
        for g in go.parts:
            if g.joint is None:
                continue
            r: dict[str, Any] = {"scene": scene, "object": go.label, "gt": g.id,
                                 "gt_label": g.label, "gt_type": g.joint.type}
            m = matches.get(g.id)
            if m is not None:
                p = parts[m.pred]
                a = np.asarray(p.joint.axis, float) / np.linalg.norm(p.joint.axis)
                b = np.asarray(g.joint.axis, float) / np.linalg.norm(g.joint.axis)
                r.update(pred=p.id, pred_label=p.label, pred_type=p.joint.type,
                         cost_m=m.cost_m, oe_deg=float(np.degrees(axis_angle(a, b))))
            out.append(r)
    return out


def _false_joints(scene: str, objs: list[Any], pairs: list[tuple[Any, Any]], gt_points: Any
                  ) -> list[dict[str, Any]]:
    """One record per predicted joint that matches no GT joint (what lowers the paper's
    accuracy), with the GT part most of its points lie on (2 cm overlap)."""
    out = []
    for po in objs:
        go = next((g for p, g in pairs if p is po), None)
        got = set() if go is None else {m.pred for m in joint_pairs(po, go, None, gt_points)}
        trees = {} if go is None else {g.id: cKDTree(gt_points.parts[g.id]) for g in go.parts
                                       if g.id in gt_points.parts}
        labels = {} if go is None else {g.id: g.label for g in go.parts}
        for p in po.parts:
            if p.joint is None or p.id in got:
                continue
            r: dict[str, Any] = {"scene": scene, "object": po.label, "pred": p.id,
                                 "pred_label": p.label, "pred_type": p.joint.type}
            if go is None:
                r["on"] = "no matched object"
            elif p.points is not None and len(p.points) and trees:
                pts = np.asarray(p.points, float).reshape(-1, 3)
                share, gid = max((overlap_fraction(pts, t, PART_OVERLAP_RADIUS_M), gid)
                                 for gid, t in trees.items())
                r["on"] = f"{gid} {labels[gid]} ({share:.2f})"
            out.append(r)
    return out


def reason(suite: Path, cache: Path, part_segmenter: str, detector: str,
           reasoner: str = "rules") -> dict[str, Any]:
    comps = _components(detector, part_segmenter, reasoner=reasoner)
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
        pairs = [(objs[m.pred], gt.objects[m.gt])
                 for m in match_objects(objs, gt.objects, OBJECT_IOU_MIN)]
        seen = truth.visibility.observable() if truth.visibility is not None else None
        art, _ = articulation_metrics(objs, gt.objects, pairs, None, truth.points, seen)
        rows.append(art)
        matched = {id(g): p for p, g in pairs}
        objects += [{"scene": d.name, "gt": g.label, "pred": matched[id(g)].label
                     if id(g) in matched else None} for g in gt.objects]
        records += _joint_records(d.name, pairs, truth.points)
        false += _false_joints(d.name, objs, pairs, truth.points)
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
    ap.add_argument("--out", type=Path, help="write the figures and joint records here")
    args = ap.parse_args()
    if args.mode == "perceive":
        perceive(args.suite, args.cache, args.detector, args.embedder)
        return
    result = reason(args.suite, args.cache, args.part_segmenter, args.detector, args.reasoner)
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
        if o["pred"] != o["gt"]:
            key = (o["gt"], o["pred"] or "missed")
            wrong[key] = wrong.get(key, 0) + 1
    right = sum(o["pred"] == o["gt"] for o in result["objects"])
    print(f"objects: {right} / {len(result['objects'])} matched with the GT label; "
          "wrong: " + ", ".join(f"{g} -> {p} x{n}" for (g, p), n in sorted(
              wrong.items(), key=lambda kv: -kv[1])))
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
