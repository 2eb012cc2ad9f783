"""The conformance check of a ``QueryReasoner`` (the ``query_reasoner`` plugin kind)."""

from __future__ import annotations

import math

from ..interfaces import QueryReasoner
from ..queries import NoMatchError, QueryAnswer, SceneIndex
from ..types import SceneGraph
from .conformance import _call, _name, _require
from .synthetic import synthetic_graph

QUERY = "open the door of the cabinet"
NONSENSE = "xyzzy plugh frobnicate"


def check_query_reasoner(reasoner: QueryReasoner, graph: SceneGraph | None = None,
                         query: str = QUERY) -> QueryAnswer:
    """Check a ``QueryReasoner`` on a scene graph (default: the synthetic one).

    Asserts: ``answer(index, query, top_k=2)`` returns a ``QueryAnswer`` for ``query``
    with 1-2 candidates whose object and part ids are the graph's, ``part_ids`` the first
    candidate's, a finite 3D interaction point, a joint only as a dict naming a part of the
    graph, and warnings as dicts; a phrase that names nothing in the graph raises
    ``queries.NoMatchError`` or is answered the same way (a model may still pick parts).
    Returns the answer.
    """
    name = _name(reasoner)
    _require(isinstance(reasoner, QueryReasoner), name, "is not a physgraph QueryReasoner")
    graph = synthetic_graph() if graph is None else graph
    index = SceneIndex(graph)
    where = f"{name}.answer"
    answer = _call(reasoner.answer, where, index, query, 2)
    _check_answer(answer, graph, where)
    try:
        other = reasoner.answer(index, NONSENSE, 2)
    except NoMatchError:
        other = None
    if other is not None:
        _check_answer(other, graph, f"{where} (a phrase naming nothing)")
    return answer


def _check_answer(answer: object, graph: SceneGraph, where: str) -> None:
    _require(isinstance(answer, QueryAnswer), where,
             f"must return a QueryAnswer, got {type(answer).__name__}")
    assert isinstance(answer, QueryAnswer)
    objects = {o.id: {p.id for p in o.parts} for o in graph.objects}
    _require(1 <= len(answer.candidates) <= 2, where,
             f"must give 1 to top_k=2 candidates, got {len(answer.candidates)}")
    for c in answer.candidates:
        _require(c.object_id in objects, where, f"candidate object {c.object_id!r} is not "
                 "in the graph")
        _require(bool(c.part_ids) and set(c.part_ids) <= objects[c.object_id], where,
                 f"candidate parts {c.part_ids!r} are not parts of object {c.object_id!r}")
    _require(answer.part_ids == list(answer.candidates[0].part_ids), where,
             "part_ids must be the first candidate's")
    point = answer.interaction_point
    _require(point is not None and len(point) == 3
             and all(math.isfinite(float(x)) for x in point), where,
             f"the interaction point must be 3 finite numbers, got {point!r}")
    if answer.joint is not None:
        parts = set().union(*objects.values())
        _require(isinstance(answer.joint, dict) and answer.joint.get("part_id") in parts,
                 where, f"the joint must name a part of the graph, got {answer.joint!r}")
    _require(all(isinstance(w, dict) for w in answer.warnings), where,
             "warnings must be dicts")
