"""The conformance checks of a ``Reasoner`` and a ``QueryReasoner`` (the ``reasoner``
and ``query_reasoner`` kinds, both in ``plugins/reasoners``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..interfaces import QueryReasoner, Reasoner
from ..queries import NoMatchError, QueryAnswer, SceneIndex
from ..types import Material, PartAnswer, ReasoningView, RelationQuery, SceneGraph, ViewAnswer
from .common import MOTIONS, backend_name, call_checked, is_int, is_real, require
from .synthetic import synthetic_graph, synthetic_relation_query, synthetic_view


def _check_material(m: object, p: object, at: str) -> None:
    require(isinstance(m, Material), at, f"is a {type(m).__name__}, not a Material")
    assert isinstance(m, Material)
    require(isinstance(m.name, str) and m.name != "", at, f"name must be a non-empty str, "
            f"got {m.name!r}")
    require(is_real(m.density_kg_m3) and math.isfinite(m.density_kg_m3)
            and m.density_kg_m3 > 0, at,
            f"{m.name!r}: density must be > 0 kg/m^3, got {m.density_kg_m3!r}")
    require(is_real(m.youngs_modulus_pa) and math.isfinite(m.youngs_modulus_pa)
            and m.youngs_modulus_pa > 0, at,
            f"{m.name!r}: Young's modulus must be > 0 Pa, got {m.youngs_modulus_pa!r}")
    require(is_real(m.poisson_ratio) and -1.0 < m.poisson_ratio <= 0.5, at,
            f"{m.name!r}: Poisson ratio must be in (-1, 0.5], got {m.poisson_ratio!r}")
    require(is_real(p) and math.isfinite(float(p)) and 0.0 <= float(p) <= 1.0, at,
            f"{m.name!r}: probability must be in [0, 1], got {p!r}")


def _check_part_answer(a: object, view: ReasoningView, at: str) -> None:
    require(isinstance(a, PartAnswer), at, f"is a {type(a).__name__}, not a PartAnswer")
    assert isinstance(a, PartAnswer)
    by_index = {p.index: p for p in view.parts}
    require(is_int(a.part_index) and a.part_index in by_index, at,
            f"part_index {a.part_index!r} names no part of the view (indices "
            f"{sorted(by_index)})")
    part = by_index[int(a.part_index)]
    require(isinstance(a.label, str) and a.label.strip() != "", at,
            f"label must be a non-empty str, got {a.label!r}")
    require(a.motion in MOTIONS, at, f"motion {a.motion!r} is not one of {MOTIONS}")
    if a.hinge is not None:
        require(a.motion == "revolute", at, f"has a hinge but motion {a.motion!r}")
        h = a.hinge
        require(isinstance(h, (tuple, list)) and len(h) == 2 and all(is_int(v) for v in h),
                 at, f"hinge must be two vertex indices (start, end), got {h!r}")
        V = len(part.vertices_2d)
        s, e = int(h[0]), int(h[1])
        require(0 <= s < V and 0 <= e < V, at,
                 f"hinge {tuple(h)} names a vertex that does not exist: part {part.index} has "
                 f"{V} hinge candidates (0..{V - 1})")
        require(s != e, at, f"hinge {tuple(h)} starts and ends at the same vertex")
        require(bool(np.all(np.isfinite(part.vertices_3d[[s, e]]))), at,
                 f"hinge {tuple(h)} uses a vertex with no 3D position (vertices_3d is NaN)")
    if a.slide_edge is not None:
        require(a.motion == "prismatic", at, f"has a slide_edge but motion {a.motion!r}")
        E = len(part.edge_directions)
        require(is_int(a.slide_edge) and 0 <= int(a.slide_edge) < E, at,
                 f"slide_edge {a.slide_edge!r} names no edge: part {part.index} has {E} edges")
        require(bool(np.all(np.isfinite(part.edge_directions[int(a.slide_edge)]))), at,
                 f"slide_edge {a.slide_edge} has no 3D direction (NaN)")
    require(isinstance(a.materials, list), at,
            f"materials must be a list of (Material, probability), got "
            f"{type(a.materials).__name__}")
    total = 0.0
    for j, item in enumerate(a.materials):
        require(isinstance(item, tuple) and len(item) == 2, f"{at}: material {j}",
                 f"must be a (Material, probability) tuple, got {item!r}")
        _check_material(item[0], item[1], f"{at}: material {j}")
        total += float(item[1])
    require(total <= 1.0 + 1e-3, at, f"material probabilities sum to {total:.4g} > 1")


def _check_view_answer(ans: object, view: ReasoningView, where: str) -> ViewAnswer:
    require(isinstance(ans, ViewAnswer), where,
            f"must return a ViewAnswer, got {type(ans).__name__}")
    assert isinstance(ans, ViewAnswer)
    require(isinstance(ans.object_label, str) and ans.object_label.strip() != "", where,
            f"object_label must be a non-empty str, got {ans.object_label!r}")
    require(isinstance(ans.parts, list), where,
            f"parts must be a list of PartAnswer, got {type(ans.parts).__name__}")
    require(isinstance(ans.provenance, dict), where,
            f"provenance must be a dict, got {type(ans.provenance).__name__}")
    seen: set[int] = set()
    for i, a in enumerate(ans.parts):
        _check_part_answer(a, view, f"{where}: part answer {i}")
        require(int(a.part_index) not in seen, f"{where}: part answer {i}",
                 f"part_index {a.part_index} is answered twice")
        seen.add(int(a.part_index))
    return ans


def check_reasoner(reasoner: Reasoner, view: ReasoningView | None = None,
                   query: RelationQuery | None = None) -> ViewAnswer:
    """Check a ``Reasoner`` on a view (default: the synthetic cabinet) and a relation query.

    Asserts for ``reason``: a ``ViewAnswer`` with a non-empty object label; each part
    answer names an existing part index (once), has a label, a motion in
    {revolute, prismatic, fixed}, a hinge only on revolute parts and then two distinct,
    existing vertex indices with 3D positions, a slide edge only on prismatic parts and
    then an existing edge; materials are (Material, p) with density > 0, Young's modulus
    > 0, Poisson ratio in (-1, 0.5], p in [0, 1] summing to <= 1. A view with no parts is
    answered too. ``relate`` returns (non-empty str, float in [0, 1]). Returns the answer.
    """
    name = backend_name(reasoner)
    require(isinstance(reasoner, Reasoner), name, "is not a physgraph Reasoner")
    view = synthetic_view() if view is None else view
    require(isinstance(view, ReasoningView), f"{name}.reason",
            f"input is a {type(view).__name__}, not a ReasoningView")
    where = f"{name}.reason"
    ans = _check_view_answer(call_checked(reasoner.reason, where, view), view, where)
    bare = dataclasses.replace(view, parts=[])
    _check_view_answer(call_checked(reasoner.reason, f"{where} (no parts)", bare), bare,
                       f"{where} (no parts)")
    query = synthetic_relation_query() if query is None else query
    where = f"{name}.relate"
    rel = call_checked(reasoner.relate, where, query)
    require(isinstance(rel, tuple) and len(rel) == 2, where,
            f"must return a (relation, confidence) tuple, got {rel!r}")
    relation, conf = rel
    require(isinstance(relation, str) and relation.strip() != "", where,
            f"relation must be a non-empty str, got {relation!r}")
    require(is_real(conf) and math.isfinite(float(conf)) and 0.0 <= float(conf) <= 1.0, where,
            f"confidence must be a float in [0, 1], got {conf!r}")
    return ans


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
    name = backend_name(reasoner)
    require(isinstance(reasoner, QueryReasoner), name, "is not a physgraph QueryReasoner")
    graph = synthetic_graph() if graph is None else graph
    index = SceneIndex(graph)
    where = f"{name}.answer"
    answer = call_checked(reasoner.answer, where, index, query, 2)
    _check_answer(answer, graph, where)
    try:
        other = reasoner.answer(index, NONSENSE, 2)
    except NoMatchError:
        other = None
    if other is not None:
        _check_answer(other, graph, f"{where} (a phrase naming nothing)")
    return answer


def _check_answer(answer: object, graph: SceneGraph, where: str) -> None:
    require(isinstance(answer, QueryAnswer), where,
             f"must return a QueryAnswer, got {type(answer).__name__}")
    assert isinstance(answer, QueryAnswer)
    objects = {o.id: {p.id for p in o.parts} for o in graph.objects}
    require(1 <= len(answer.candidates) <= 2, where,
             f"must give 1 to top_k=2 candidates, got {len(answer.candidates)}")
    for c in answer.candidates:
        require(c.object_id in objects, where, f"candidate object {c.object_id!r} is not "
                 "in the graph")
        require(bool(c.part_ids) and set(c.part_ids) <= objects[c.object_id], where,
                 f"candidate parts {c.part_ids!r} are not parts of object {c.object_id!r}")
    require(answer.part_ids == list(answer.candidates[0].part_ids), where,
             "part_ids must be the first candidate's")
    point = answer.interaction_point
    require(point is not None and len(point) == 3
             and all(math.isfinite(float(x)) for x in point), where,
             f"the interaction point must be 3 finite numbers, got {point!r}")
    if answer.joint is not None:
        parts = set().union(*objects.values())
        require(isinstance(answer.joint, dict) and answer.joint.get("part_id") in parts,
                 where, f"the joint must name a part of the graph, got {answer.joint!r}")
    require(all(isinstance(w, dict) for w in answer.warnings), where,
             "warnings must be dicts")
