"""Scene-graph top-K recall, as OpenFunGraph (``eval/eval_node.py``, ``eval_triplet.py``).

Nodes. A GT node is *recalled@K* when a predicted node is matched to it and its GT label
ranks within the top K of the GT node vocabulary (the distinct normalised labels of all
GT objects and parts) by ``similarity(predicted label, candidate)``; ties count against
(see ``labels.in_top_k``). Objects are matched by ``objects.match_objects`` (OpenFunGraph
accepts any predicted box with IoU > 0 instead of a one-to-one assignment); parts by
``parts.match_parts`` inside a matched object.
- objects: every GT object;
- functional elements: GT parts with a joint, or whose label has a word in
  ``FUNCTIONAL_WORDS`` or is in ``FUNCTIONAL_PHRASES`` (OpenFunGraph's
  ``CLASS_LABELS_FUNC`` words: button, knob, handle, faucet, switch, outlet, power strip,
  remote; plus lid, tap, lever, socket, plug, pull);
- all nodes: objects and functional elements together (OpenFunGraph's "overall").
Edges. GT object edges (source, target, relation) and part edges (source, target,
description). An edge is recalled@K when both end nodes are recalled@K and a predicted
edge (of the same level) joins their matched nodes, in either direction. A triplet is
recalled@K when, in addition, such a predicted edge runs in the GT direction and the GT
relation ranks within the top K of the GT edge vocabulary (distinct normalised relations
and descriptions) by similarity to the predicted relation. Recall = recalled / GT count.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..types import ObjectNode, PartNode, SceneGraph
from .labels import LabelSimilarity, in_top_k, lexical_similarity, normalise_label, vocabulary
from .parts import PartMatch

FUNCTIONAL_WORDS = frozenset({
    "handle", "knob", "button", "switch", "lid", "faucet", "tap", "lever", "outlet",
    "socket", "plug", "remote", "pull",
})
FUNCTIONAL_PHRASES = frozenset({"power strip"})
DEFAULT_TOP_K = (1, 3, 5)  # the paper reports R3 for nodes, R5 for edges


def is_functional(part: PartNode) -> bool:
    """A part a robot operates: articulated, or named like an operable element."""
    label = normalise_label(part.label)
    return (part.joint is not None or label in FUNCTIONAL_PHRASES
            or bool(FUNCTIONAL_WORDS & set(label.split())))


def _recall(hits: dict[int, int], n: int, top_k: Sequence[int]) -> dict[str, Any]:
    return {"n_gt": n, "recall": {str(k): (hits[k] / n if n else None) for k in top_k}}


class _Matched:
    """GT node id -> predicted node for the matched objects and parts."""

    def __init__(self, pred: SceneGraph, gt: SceneGraph, object_pairs: list[tuple[int, int]],
                 part_pairs: dict[str, list[PartMatch]]) -> None:
        self.objects: dict[str, ObjectNode] = {gt.objects[g].id: pred.objects[p]
                                               for p, g in object_pairs}
        self.parts: dict[tuple[str, str], PartNode] = {}
        for gt_obj, matches in part_pairs.items():
            by_id = {p.id: p for p in self.objects[gt_obj].parts}
            for m in matches:
                self.parts[(gt_obj, m.gt)] = by_id[m.pred]


def scene_graph_recall(pred: SceneGraph, gt: SceneGraph, object_pairs: list[tuple[int, int]],
                       part_pairs: dict[str, list[PartMatch]],
                       top_k: Sequence[int] = DEFAULT_TOP_K,
                       similarity: LabelSimilarity = lexical_similarity) -> dict[str, Any]:
    """The ``scene_graph`` section: recall@K of objects, functional elements, nodes, edges.

    ``object_pairs`` are (pred index, gt index); ``part_pairs`` map a GT object id to the
    part matches inside it.
    """
    top_k = sorted({int(k) for k in top_k})
    matched = _Matched(pred, gt, object_pairs, part_pairs)
    node_vocab = vocabulary([o.label for o in gt.objects]
                            + [p.label for o in gt.objects for p in o.parts])
    edge_vocab = vocabulary([e.relation for e in gt.edges]
                            + [e.description for o in gt.objects for e in o.part_edges])

    def obj_hit(gt_id: str, k: int) -> bool:
        p = matched.objects.get(gt_id)
        g = gt.object(gt_id)
        return p is not None and in_top_k(p.label, g.label, node_vocab, k, similarity)

    def part_hit(obj: ObjectNode, part: PartNode, k: int) -> bool:
        p = matched.parts.get((obj.id, part.id))
        return p is not None and in_top_k(p.label, part.label, node_vocab, k, similarity)

    functional = [(o, p) for o in gt.objects for p in o.parts if is_functional(p)]
    hits = {name: dict.fromkeys(top_k, 0) for name in ("objects", "functional", "edges",
                                                       "triplets")}
    n_edges = len(gt.edges) + sum(len(o.part_edges) for o in gt.objects)
    for k in top_k:
        hits["objects"][k] = sum(obj_hit(o.id, k) for o in gt.objects)
        hits["functional"][k] = sum(part_hit(o, p, k) for o, p in functional)
        for e in gt.edges:
            if not (obj_hit(e.source, k) and obj_hit(e.target, k)):
                continue
            s, t = matched.objects[e.source].id, matched.objects[e.target].id
            joining = [pe for pe in pred.edges if {pe.source, pe.target} == {s, t}]
            hits["edges"][k] += bool(joining)
            hits["triplets"][k] += any(
                (pe.source, pe.target) == (s, t)
                and in_top_k(pe.relation, e.relation, edge_vocab, k, similarity)
                for pe in joining)
        for o in gt.objects:
            parts = {p.id: p for p in o.parts}
            for e in o.part_edges:
                if not (part_hit(o, parts[e.source], k) and part_hit(o, parts[e.target], k)):
                    continue
                s = matched.parts[(o.id, e.source)].id
                t = matched.parts[(o.id, e.target)].id
                joining = [pe for pe in matched.objects[o.id].part_edges
                           if {pe.source, pe.target} == {s, t}]
                hits["edges"][k] += bool(joining)
                hits["triplets"][k] += any(
                    (pe.source, pe.target) == (s, t)
                    and in_top_k(pe.description, e.description, edge_vocab, k, similarity)
                    for pe in joining)
    nodes = {k: hits["objects"][k] + hits["functional"][k] for k in top_k}
    return {
        "top_k": top_k,
        "objects": _recall(hits["objects"], len(gt.objects), top_k),
        "functional": _recall(hits["functional"], len(functional), top_k),
        "nodes": _recall(nodes, len(gt.objects) + len(functional), top_k),
        "edges": _recall(hits["edges"], n_edges, top_k),
        "triplets": _recall(hits["triplets"], n_edges, top_k),
        "vocabulary": {"nodes": len(node_vocab), "edges": len(edge_vocab)},
    }
