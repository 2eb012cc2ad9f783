"""``physgraph bench --suite ci|full --out DIR``: speed, memory and accuracy per stage."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _table(result: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    from ..benchmark import STAGES

    console = Console(width=160)
    t = Table(title=f"physgraph bench --suite {result['suite']} "
                    f"({result['machine']['cpus']} CPUs)")
    for col in ("detector", "scenes", "frames", "fps", *[f"{s} ms" for s in STAGES],
                "peak MB", "objects", "instance IoU %"):
        t.add_column(col, justify="right")
    for det, d in result["detectors"].items():
        iou = d.get("instance_iou")
        t.add_row(det, str(len(d["scenes"])), str(d["frames"]), f"{d['fps']:.2f}",
                  *[f"{d['per_stage_ms'][s]:.1f}" for s in STAGES], f"{d['peak_rss_mb']:.0f}",
                  str(d["objects"]), "-" if iou is None else f"{100 * iou:.1f}")
    console.print(t)
    scenes = Table(title="per scene")
    for col in ("scene", "detector", "fps", "objects mapped / GT", "instance IoU %",
                "reasoning ms/object"):
        scenes.add_column(col, justify="right")
    for det, d in result["detectors"].items():
        for r in d["scenes"]:
            seg = r.get("metrics", {}).get("segmentation", {})
            iou = seg.get("instance_mean_iou")
            rms = r.get("reasoning_ms_per_object")
            scenes.add_row(r["scene"], det, f"{r['fps']:.2f}",
                           f"{r['objects_mapped']} / {r.get('objects_gt', '-')}",
                           "-" if iou is None else f"{100 * iou:.1f}",
                           "-" if rms is None else f"{rms:.0f}")
    console.print(scenes)
    _physics_table(console, result)
    if "baseline" in result:
        b = result["baseline"]
        line = ", ".join(f"{d} {100 * v:.1f} %" if v is not None else f"{d} -"
                         for d, v in b["instance_iou"].items())
        console.print(f"class-agnostic instance IoU (every {b['stride']}th frame): {line}")
    if "scaling" in result:
        s = result["scaling"]
        console.print(f"cost per frame: {s['ms_per_frame'][0]:.1f} ms with {s['objects'][0]} "
                      f"objects, {s['ms_per_frame'][-1]:.1f} ms with {s['objects'][-1]} "
                      f"(ratio {s['ratio_large_to_small']:.2f}); association "
                      f"{s['associate_ms_per_frame'][0]:.2f} -> "
                      f"{s['associate_ms_per_frame'][-1]:.2f} ms")


def _fmt(v: Any, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if v is None else f"{scale * v:.{digits}f}"


def _physics_table(console: Any, result: dict[str, Any]) -> None:
    """The paper's articulation and mass tables, one row per detector."""
    from rich.table import Table

    rows = [(d, r) for d, r in result["detectors"].items() if "articulation" in r]
    if not rows:
        return
    t = Table(title=f"articulation and mass (part segmenter {result.get('part_segmenter')})")
    for col in ("detector", "objects / GT", "semantic mIoU %", "Pred # / Total #",
                "joint type acc %", "type recall %", "recall observable %", "MD cm", "OE deg", "ALDE", "MnRE", "APE",
                "reasoning ms/object"):
        t.add_column(col, justify="right")
    for det, d in rows:
        a, m = d["articulation"], d.get("mass", {})
        t.add_row(det, f"{d['objects']} / {d.get('objects_gt', '-')}",
                  _fmt(d.get("semantic_miou"), 100, 1), f"{a['n_pred']} / {a['n_gt']}",
                  _fmt(a["joint_type_accuracy"], 100, 1),
                  _fmt(a.get("joint_type_recall"), 100, 1),
                  _fmt(a.get("joint_type_recall_observable"), 100, 1),
                  _fmt(a["hinge_min_distance_m"], 100),
                  _fmt(a["orientation_error_deg"]), _fmt(m.get("alde"), digits=3),
                  _fmt(m.get("mnre"), digits=3), _fmt(m.get("ape"), digits=3),
                  _fmt(d.get("reasoning_ms_per_object"), digits=0))
    console.print(t)
    g = Table(title="scene graph recall and affordance (offline query reasoner)")
    for col in ("detector", "objects R3 %", "functional R3 %", "edges R5 %", "triplets R5 %",
                "affordance success %", "joints actuated", "export s (max)"):
        g.add_column(col, justify="right")
    for det, d in rows:
        sg = d.get("scene_graph", {})

        def rec(section: str, k: str) -> str:
            return _fmt(sg.get(section, {}).get("recall", {}).get(k), 100, 1)

        act = d.get("actuation")
        g.add_row(det, rec("objects", "3"), rec("functional", "3"), rec("edges", "5"),
                  rec("triplets", "5"), _fmt(d.get("affordance", {}).get("success_rate"), 100, 1),
                  f"{act['passed']} / {act['graph_joints']}" if act else "-",
                  _fmt(act.get("max_export_s") if act else None, digits=1))
    console.print(g)


def main(cmd: str, argv: list[str]) -> int:
    from ..benchmark import BASELINE, BASELINE_STRIDE, DEFAULT_DETECTORS, run_bench

    ap = argparse.ArgumentParser(prog="physgraph bench", description=__doc__)
    ap.add_argument("--suite", choices=("ci", "full"), required=True)
    ap.add_argument("--out", type=Path, required=True, help="folder for bench.json")
    ap.add_argument("--data", type=Path, default=None,
                    help="where the suites are (made there if missing; default OUT/data)")
    ap.add_argument("--detectors", nargs="+", default=list(DEFAULT_DETECTORS))
    ap.add_argument("--no-scaling", action="store_true", help="skip the 10-vs-100-object pair")
    ap.add_argument("--baseline", nargs="*", default=list(BASELINE),
                    help="detectors compared on instance IoU (empty: skip)")
    ap.add_argument("--baseline-stride", type=int, default=BASELINE_STRIDE)
    ap.add_argument("--no-reasoning", action="store_true", help="perception only")
    ap.add_argument("--part-segmenter", default="geometric",
                    help="part segmenter of the reasoning stage (geometric, oracle, sam)")
    ap.add_argument("--no-isolate", action="store_true",
                    help="run in this process (faster; peak memory then covers all runs)")
    args = ap.parse_args(argv)
    result = run_bench(args.suite, args.out, args.data, args.detectors,
                       scaling=not args.no_scaling, isolate=not args.no_isolate,
                       reasoning=not args.no_reasoning, baseline=args.baseline,
                       baseline_stride=args.baseline_stride,
                       part_segmenter=args.part_segmenter)
    _table(result)
    print(f"wrote {args.out / 'bench.json'}")
    return 0
