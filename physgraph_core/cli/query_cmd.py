"""``physgraph query RUN_DIR "open the oven door"``: ground a task in a scene graph.

Prints the ranked target part ids, the 3D interaction point, the joint to actuate (type,
axis, origin, the direction that opens it) and the objects unsafe for the task
(``physgraph_core.queries``). ``--json`` prints the same as one JSON object.
``--eval SCENE_DIR`` instead answers every query of SCENE_DIR/gt/affordances.json and
prints the affordance success (``metrics.affordance``); ``--answers FILE`` also writes the
answers in the run ``affordances.json`` format that ``physgraph eval`` reads.

Exit codes: 0 answered, 2 no match or bad input (the message names the file or query).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..queries import (
    NoMatchError,
    QueryAnswer,
    SceneIndex,
    escape_label,
    evaluate_affordance,
    load_run,
)
from ..registry import load_registry


# the command's model flags, as the fields of a query reasoner's config that take them
MODEL_FLAGS = {"model": "model", "api_base": "api_base", "api_key_env": "api_key_env",
               "max_retries": "max_retries", "timeout": "timeout_s"}


def _reasoner(args: argparse.Namespace) -> Any:
    """The ``query_reasoner`` plugin ``--reasoner`` names, built through the registry;
    the model flags fill the config fields it has."""
    import dataclasses

    registry = load_registry()
    spec = registry.spec("query_reasoner", args.reasoner)
    fields = {f.name for f in dataclasses.fields(spec.config)}
    node = {"name": args.reasoner, **{field: getattr(args, flag)
                                      for flag, field in MODEL_FLAGS.items() if field in fields}}
    return registry.create("query_reasoner", node, "query_reasoner")


def _vec(v: list[float] | None) -> str:
    return "-" if v is None else "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


def print_answer(a: QueryAnswer, index: SceneIndex) -> None:
    print(f"query: {escape_label(a.query)}   action: {a.action or '-'}   "
          f"reasoner: {a.reasoner}")
    for rank, c in enumerate(a.candidates, 1):
        o = index.by_id[c.object_id].node
        labels = {p.id: p.label for p in o.parts}
        parts = ", ".join(f"{escape_label(p)} ({escape_label(labels.get(p, '?'))})"
                          for p in c.part_ids)
        print(f"  {rank}. object {escape_label(o.id)} ({escape_label(o.label)}): {parts}"
              f"   [{escape_label(c.description)}; score {c.score:.2f}]")
    print(f"interaction point: {_vec(a.interaction_point)}")
    j = a.joint
    if j is None:
        print("joint: none (a fixed part or a whole object)")
    else:
        print(f"joint: part {escape_label(j['part_id'])} ({escape_label(j['label'])}) "
              f"{j['type']}, axis {_vec(j['axis'])}, origin {_vec(j['origin'])}, "
              f"open direction {_vec(j['direction'])} (joint value "
              f"{'+' if j['sign'] > 0 else '-'})")
    for w in a.warnings:
        print(f"WARNING [{w['rule']}] object {escape_label(w['object_id'])} "
              f"({escape_label(w['label'])}): {w['reason']}: {escape_label(w['detail'])}")


def main(cmd: str, argv: list[str]) -> int:
    from ..sweep import require_done

    ap = argparse.ArgumentParser(prog=f"physgraph {cmd}", description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", type=Path, help="a run folder (scene_graph.json, optional "
                    "geometry.npz) or a scene's gt/ folder")
    ap.add_argument("query", nargs="?", default=None, help='the task, e.g. "open the oven door"')
    ap.add_argument("--reasoner", choices=load_registry().names("query_reasoner"),
                    default="offline", help="an installed query_reasoner plugin")
    ap.add_argument("--top-k", type=int, default=3)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--viewpoint", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="where 'nearest' is measured from (world frame)")
    ap.add_argument("--eval", type=Path, metavar="SCENE_DIR",
                    help="answer SCENE_DIR/gt/affordances.json and print affordance success")
    ap.add_argument("--answers", type=Path, metavar="FILE",
                    help="with --eval: write the answers (run affordances.json format)")
    ap.add_argument("--model", default=os.environ.get("PHYSGRAPH_QUERY_MODEL", "gpt-5"))
    ap.add_argument("--api-base", default="")
    ap.add_argument("--api-key-env", default="")
    ap.add_argument("--max-retries", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=30.0, metavar="SECONDS",
                    help="litellm: give up on one model call after this long (default 30)")
    ap.add_argument("--allow-incomplete", action="store_true",
                    help="read RUN_DIR even if its status.json says it did not finish")
    args = ap.parse_args(argv)
    if args.top_k < 1:
        raise ConfigError("--top-k must be >= 1")
    if not args.timeout > 0 or args.max_retries < 0:
        raise ConfigError("--timeout must be > 0 and --max-retries >= 0")
    if (args.query is None) == (args.eval is None):
        ap.error("give either a QUERY or --eval SCENE_DIR")
    require_done(args.run_dir, args.allow_incomplete)
    graph, points = load_run(args.run_dir)
    reasoner = _reasoner(args)
    if args.eval is not None:
        from ..atomic import write_json
        from ..metrics.files import load_ground_truth

        res = evaluate_affordance(graph, points, load_ground_truth(args.eval), reasoner)
        if args.answers is not None:
            write_json(args.answers, {"answers": [{k: r[k] for k in ("query_id", "query",
                                                                      "part_ids")}
                                                  for r in res["answers"] if r["part_ids"]]})
        if args.json:
            print(json.dumps(res, indent=2, ensure_ascii=True))
        else:
            print(f"affordance success {res['success_rate']:.3f} ({sum(q['success'] for q in res['queries'])}"
                  f"/{res['n_queries']}), mean IoU {res['mean_iou']:.3f}, "
                  f"answered {res['n_answered']}, reasoner {res['reasoner']}")
        return 0
    index = SceneIndex(graph, points, args.viewpoint)
    try:
        answer = reasoner.answer(index, args.query, args.top_k)
    except NoMatchError as exc:
        print(f"physgraph: no match: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(answer.to_dict(), indent=2, ensure_ascii=True))
    else:
        print_answer(answer, index)
    return 0
