"""``physgraph bench --suites dev heldout --out DIR``: speed, memory and accuracy per stage,
per suite and per row (detector / part segmenter), the suites side by side."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _suite_table(console: Any, suite: str, entry: dict[str, Any], cpus: int) -> None:
    """Timings, memory and objects of every row on one suite, then its per-scene rows."""
    from rich.table import Table

    from ..benchmark import STAGES

    t = Table(title=f"physgraph bench --suite {suite} ({cpus} CPUs)")
    for col in ("row", "scenes", "frames", "fps", *[f"{s} ms" for s in STAGES],
                "peak MB", "objects", "instance IoU %"):
        t.add_column(col, justify="right")
    for label, d in entry["rows"].items():
        iou = d.get("instance_iou")
        t.add_row(label, str(len(d["scenes"])), str(d["frames"]), _fmt(d.get("fps")),
                  *[f"{d['per_stage_ms'][s]:.1f}" for s in STAGES],
                  _fmt(d.get("peak_rss_mb"), digits=0), str(d["objects"]),
                  _fmt(iou, 100, 1))
    console.print(t)
    scenes = Table(title=f"{suite}: per scene")
    for col in ("scene", "row", "fps", "objects mapped / GT", "instance IoU %",
                "joints Pred # / Total #", "false joints", "reasoning ms/object"):
        scenes.add_column(col, justify="right")
    for label, d in entry["rows"].items():
        for r in d["scenes"]:
            seg = r.get("metrics", {}).get("segmentation", {})
            art = r.get("metrics", {}).get("articulation")
            false = r.get("false_joints")
            scenes.add_row(r["scene"], label, _fmt(r.get("fps")),
                           f"{r['objects_mapped']} / {r.get('objects_gt', '-')}",
                           _fmt(seg.get("instance_mean_iou"), 100, 1),
                           f"{art['n_pred']} / {art['n_gt']}" if art else "-",
                           "-" if false is None else str(false),
                           _fmt(r.get("reasoning_ms_per_object"), digits=0))
    console.print(scenes)


def _table(result: dict[str, Any]) -> None:
    """Every table of a bench result: per suite, then the paper's tables and the headline
    figures with the suites side by side, then the baseline and scaling lines."""
    from rich.console import Console

    console = Console(width=200)
    for suite, entry in result["suites"].items():
        _suite_table(console, suite, entry, result["machine"]["cpus"])
    _physics_table(console, result)
    _side_by_side_table(console, result)
    for suite, entry in result["suites"].items():
        if "baseline" in entry:
            b = entry["baseline"]
            line = ", ".join(f"{d} {100 * v:.1f} %" if v is not None else f"{d} -"
                             for d, v in b["instance_iou"].items())
            console.print(f"{suite}: class-agnostic instance IoU (every {b['stride']}th "
                          f"frame): {line}")
    if "scaling" in result:
        s = result["scaling"]
        console.print(f"cost per frame: {s['ms_per_frame'][0]:.1f} ms with {s['objects'][0]} "
                      f"objects, {s['ms_per_frame'][-1]:.1f} ms with {s['objects'][-1]} "
                      f"(ratio {s['ratio_large_to_small']:.2f}); association "
                      f"{s['associate_ms_per_frame'][0]:.2f} -> "
                      f"{s['associate_ms_per_frame'][-1]:.2f} ms")


def _fmt(v: Any, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if v is None else f"{scale * v:.{digits}f}"


def _side_by_side_table(console: Any, result: dict[str, Any]) -> None:
    """The headline figures, one line per (row, suite): a row's suites next to each other."""
    from rich.table import Table

    from ..benchmark import side_by_side, side_by_side_cells

    rows = side_by_side(result)
    if not any(r["n_pred"] is not None for r in rows):
        return  # perception only: no reasoning figures to show
    headers, cells = side_by_side_cells(rows)
    t = Table(title="suites side by side (oracle/oracle: ground-truth object and part masks)")
    for h in headers:
        t.add_column(h, justify="right")
    for i, line in enumerate(cells):
        last = i + 1 == len(cells) or rows[i + 1]["row"] != rows[i]["row"]
        t.add_row(*line, end_section=last)
    console.print(t)


def _physics_table(console: Any, result: dict[str, Any]) -> None:
    """The paper's articulation and mass tables, one line per (suite, row)."""
    from rich.table import Table

    rows = [(suite, label, d) for suite, entry in result["suites"].items()
            for label, d in entry["rows"].items() if "articulation" in d]
    if not rows:
        return
    t = Table(title="articulation and mass")
    for col in ("suite", "row", "objects / GT", "semantic mIoU %", "Pred # / Total #",
                "joint type acc %", "type recall %", "recall observable %", "MD cm",
                "OE deg", "ALDE", "MnRE", "APE", "false joints / scene",
                "reasoning ms/object"):
        t.add_column(col, justify="right")
    for suite, label, d in rows:
        a, m = d["articulation"], d.get("mass", {})
        t.add_row(suite, label, f"{d['objects']} / {d.get('objects_gt', '-')}",
                  _fmt(d.get("semantic_miou"), 100, 1), f"{a['n_pred']} / {a['n_gt']}",
                  _fmt(a["joint_type_accuracy"], 100, 1),
                  _fmt(a.get("joint_type_recall"), 100, 1),
                  _fmt(a.get("joint_type_recall_observable"), 100, 1),
                  _fmt(a["hinge_min_distance_m"], 100),
                  _fmt(a["orientation_error_deg"]), _fmt(m.get("alde"), digits=3),
                  _fmt(m.get("mnre"), digits=3), _fmt(m.get("ape"), digits=3),
                  _fmt(d.get("false_joints_per_scene")),
                  _fmt(d.get("reasoning_ms_per_object"), digits=0))
    console.print(t)
    g = Table(title="scene graph recall and affordance (offline query reasoner)")
    for col in ("suite", "row", "objects R3 %", "functional R3 %", "edges R5 %",
                "triplets R5 %", "affordance success %", "joints actuated", "export s (max)"):
        g.add_column(col, justify="right")
    for suite, label, d in rows:
        sg = d.get("scene_graph", {})

        def rec(section: str, k: str, sg: dict[str, Any] = sg) -> str:
            return _fmt(sg.get(section, {}).get("recall", {}).get(k), 100, 1)

        act = d.get("actuation")
        g.add_row(suite, label, rec("objects", "3"), rec("functional", "3"), rec("edges", "5"),
                  rec("triplets", "5"), _fmt(d.get("affordance", {}).get("success_rate"), 100, 1),
                  f"{act['passed']} / {act['graph_joints']}" if act else "-",
                  _fmt(act.get("max_export_s") if act else None, digits=1))
    console.print(g)


def _row_arg(text: str) -> str:
    """argparse check of one ``--rows`` item (the error names the flag)."""
    from ..benchmark import parse_row

    try:
        parse_row(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix("--rows: ")) from None
    return text


def build_parser() -> argparse.ArgumentParser:
    from ..benchmark import BASELINE, BASELINE_STRIDE, ROW_FORMAT
    from ..synth.suites import SUITES

    names = sorted(SUITES)
    ap = argparse.ArgumentParser(prog="physgraph bench", description=__doc__)
    ap.add_argument("--suites", nargs="+", choices=names, default=None, metavar="SUITE",
                    help=f"suites to run, side by side (any of {', '.join(names)})")
    ap.add_argument("--suite", action="append", choices=names, default=None,
                    help="one suite (alias of --suites NAME; may be repeated)")
    ap.add_argument("--out", type=Path, required=True, help="folder for bench.json")
    ap.add_argument("--data", type=Path, default=None,
                    help="where the suites are (made there if missing; default OUT/data)")
    ap.add_argument("--rows", nargs="+", type=_row_arg, default=None,
                    metavar=ROW_FORMAT,
                    help="rows to run (default geometric/geometric; the embedder and "
                         "reasoner default to color_hist and rules); oracle/oracle is "
                         "always added unless --no-oracle-row")
    ap.add_argument("--set", nargs="+", default=[], metavar="STAGE.KEY=VALUE", dest="settings",
                    help="backend config for every row whose backend of STAGE has KEY, e.g. "
                         "detector.model=m.onnx reasoner.motion_threshold=0.7")
    ap.add_argument("--no-oracle-row", action="store_true",
                    help="do not add the oracle/oracle row (ground-truth masks)")
    ap.add_argument("--detectors", nargs="+", default=None,
                    help="legacy: rows DETECTOR/--part-segmenter, exactly (no oracle row)")
    ap.add_argument("--part-segmenter", default=None,
                    help="legacy: part segmenter of the --detectors rows (default geometric)")
    scale = ap.add_mutually_exclusive_group()
    scale.add_argument("--scaling", dest="scaling", action="store_true", default=None,
                       help="run the 10-vs-100-object pair (default: with one suite only)")
    scale.add_argument("--no-scaling", dest="scaling", action="store_false",
                       help="skip the 10-vs-100-object pair")
    ap.add_argument("--baseline", nargs="*", default=None,
                    help=f"detectors compared on instance IoU (empty: skip; default "
                         f"{' '.join(BASELINE)} with one suite only)")
    ap.add_argument("--baseline-stride", type=int, default=BASELINE_STRIDE)
    ap.add_argument("--no-reasoning", action="store_true", help="perception only")
    ap.add_argument("--no-isolate", action="store_true",
                    help="run in this process (faster; peak memory then covers all runs)")
    return ap


def main(cmd: str, argv: list[str]) -> int:
    from ..benchmark import check_rows, check_settings, parse_settings, resolve_rows, run_bench

    ap = build_parser()
    args = ap.parse_args(argv)
    suites = list(dict.fromkeys([*(args.suites or []), *(args.suite or [])]))
    if not suites:
        ap.error("give --suites SUITE [SUITE ...] (or --suite SUITE)")
    try:  # a bad row is a usage error, found before any scene is made
        rows = resolve_rows(args.rows, args.detectors, args.part_segmenter,
                            oracle_row=not args.no_oracle_row)
        check_rows(rows)
        settings = parse_settings(args.settings)
        check_settings(rows, settings)
    except ValueError as e:
        ap.error(str(e))
    result = run_bench(suites, args.out, args.data, scaling=args.scaling,
                       isolate=not args.no_isolate, reasoning=not args.no_reasoning,
                       baseline=args.baseline, baseline_stride=args.baseline_stride,
                       rows=rows, oracle_row=False, settings=settings)  # resolved above
    _table(result)
    print(f"wrote {args.out / 'bench.json'}")
    return 0
