"""``physgraph eval RUN_DIR --gt SCENE_DIR``: score a run, write metrics.json, print tables.

The tables follow the paper's: columns, units and precision as printed there
(percentages for mIoU/fIoU/mAcc/fAcc, joint accuracy, recalls and success rate;
centimetres for the hinge distance; degrees for the orientation error). ``metrics.json``
keeps the raw values (fractions, metres, degrees, kilograms).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..atomic import write_json
from ..metrics import evaluate_run
from ..metrics.scene_graph import DEFAULT_TOP_K


def fmt(value: Any, scale: float = 1.0, digits: int = 2) -> str:
    """A figure as the paper prints it; "-" where there is none."""
    if value is None:
        return "-"
    return f"{float(value) * scale:.{digits}f}"


def _table(title: str, columns: list[str], row: list[str]) -> Table:
    table = Table(title=title)
    for col in columns:
        table.add_column(escape(col), justify="right")  # "[kg]" is not rich markup
    table.add_row(*row)
    return table


def metric_tables(m: dict[str, Any]) -> list[Table]:
    """The paper's tables for whichever sections ``m`` has."""
    tables = []
    o = m["objects"]
    tables.append(_table("Objects (AABB IoU matching)", ["GT #", "Pred #", "Matched #",
                                                        "Mean IoU [%]"],
                         [str(o["n_gt"]), str(o["n_pred"]), str(o["n_matched"]),
                          fmt(o["mean_iou"], 100)]))
    if "segmentation" in m:
        s = m["segmentation"]
        tables.append(_table("3D semantic segmentation [%]",
                             ["mIoU \u2191", "fIoU \u2191", "mAcc \u2191", "fAcc \u2191"],
                             [fmt(s[k], 100) for k in ("miou", "fmiou", "macc", "facc")]))
        tables.append(_table("Class-agnostic instances", ["GT #", "Pred #", "Mean IoU [%]"],
                             [str(s["n_instances_gt"]), str(s["n_instances_pred"]),
                              fmt(s["instance_mean_iou"], 100)]))
    ms = m["mass"]
    tables.append(_table("Mass estimation", ["ADE [kg] \u2193", "ALDE \u2193", "APE \u2193",
                                             "MnRE \u2191", "Objects #"],
                         [fmt(ms["ade"]), fmt(ms["alde"], digits=3), fmt(ms["ape"], digits=3),
                          fmt(ms["mnre"], digits=3), str(ms["n_evaluated"])]))
    a = m["articulation"]
    tables.append(_table("Articulation estimation",
                         ["Total #", "Pred #", "Joint Acc. [%] \u2191", "Min. Dist. [cm] \u2193",
                          "Orient. Err. [\u00b0] \u2193"],
                         [str(a["n_gt"]), str(a["n_pred"]), fmt(a["joint_type_accuracy"], 100),
                          fmt(a["hinge_min_distance_m"], 100),
                          fmt(a["orientation_error_deg"])]))
    sg = m["scene_graph"]
    recall = Table(title="Scene graph recall [%] (top-K)")  # the paper's table, transposed
    recall.add_column("")
    recall.add_column("GT #", justify="right")
    for k in sg["top_k"]:
        recall.add_column(f"R{k}", justify="right")
    for name, key in (("Obj.", "objects"), ("Fun.", "functional"), ("All Nodes", "nodes"),
                      ("Edge", "edges"), ("Trip.", "triplets")):
        recall.add_row(name, str(sg[key]["n_gt"]),
                       *[fmt(sg[key]["recall"][str(k)], 100, 1) for k in sg["top_k"]])
    tables.append(recall)
    if "affordance" in m:
        af = m["affordance"]
        tables.append(_table("Affordance", ["Queries #", "Answered #", "Success Rate [%]",
                                            "Mean IoU [%]"],
                             [str(af["n_queries"]), str(af["n_answered"]),
                              fmt(af["success_rate"], 100), fmt(af["mean_iou"], 100)]))
    return tables


def print_tables(metrics: dict[str, Any], console: Console | None = None) -> None:
    console = console or Console()
    for table in metric_tables(metrics):
        console.print(table)


def _positive(text: str) -> int:
    k = int(text)
    if k < 1:
        raise argparse.ArgumentTypeError(f"top-k values must be >= 1, got {k}")
    return k


def main(cmd: str, argv: list[str]) -> int:
    """Score RUN_DIR against SCENE_DIR/gt; write the metrics atomically; print the tables."""
    from ..sweep import require_done

    ap = argparse.ArgumentParser(prog=f"physgraph {cmd}", description=main.__doc__)
    ap.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    ap.add_argument("--gt", type=Path, required=True, metavar="SCENE_DIR",
                    help="scene folder whose gt/ holds the ground truth")
    ap.add_argument("--top-k", type=_positive, nargs="+", default=list(DEFAULT_TOP_K),
                    metavar="K", help="K values of the scene-graph recall (default 1 3)")
    ap.add_argument("--out", type=Path, default=None,
                    help="metrics file to write (default RUN_DIR/metrics.json)")
    ap.add_argument("--allow-incomplete", action="store_true",
                    help="read RUN_DIR even if its status.json says it did not finish")
    args = ap.parse_args(argv)
    require_done(args.run_dir, args.allow_incomplete)
    metrics = evaluate_run(args.run_dir, args.gt, top_k=args.top_k)
    out = args.out if args.out is not None else args.run_dir / "metrics.json"
    write_json(out, metrics)
    console = Console()
    print_tables(metrics, console)
    console.print(f"metrics written to {out}")
    return 0
