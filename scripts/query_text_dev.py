"""Task-query text matching alone: the offline query reasoner on each scene's GT graph.

Answers every ``gt/affordances.json`` query of a suite on the scene's own ground-truth graph
(so perception cannot hide or cause a miss) with each text embedder, and prints affordance
success per embedder: what the base install's lexical fallback costs against MiniLM.

    python scripts/query_text_dev.py DATA/dev
"""

from __future__ import annotations

import argparse
from pathlib import Path

from physgraph_core.queries import evaluate_affordance
from physgraph_core.metrics.files import load_ground_truth
from physgraph_plugins.embedders.text import LexicalTextEmbedder, TextEmbedder
from physgraph_plugins.reasoners.query_offline import OfflineQueryReasoner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("suite", type=Path, help="a suite folder (scenes with gt/affordances.json)")
    args = ap.parse_args()
    scenes = [d for d in sorted(args.suite.iterdir()) if (d / "gt" / "affordances.json").is_file()]
    for embedder in (TextEmbedder(), LexicalTextEmbedder()):
        reasoner = OfflineQueryReasoner(similarities=embedder.similarities)
        ok = total = 0
        for scene in scenes:
            gt = load_ground_truth(scene)
            aff = evaluate_affordance(gt.graph, gt.points, gt, reasoner)
            ok += sum(q["success"] for q in aff["queries"])
            total += int(aff["n_queries"])
        print(f"{embedder.name:>18}: {ok}/{total} queries ({100.0 * ok / max(total, 1):.1f} %) "
              f"on {len(scenes)} scenes of {args.suite}")


if __name__ == "__main__":
    main()
