"""Task queries from files and their scores: a run's graph and points, the ground
truth's queries answered by a query reasoner (default: the registry's ``offline``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..point_sets import PointSets
from ..types import SceneGraph
from .index import NoMatchError, SceneIndex


def default_query_reasoner() -> Any:
    """The offline query reasoner, built through the registry."""
    from ..registry import load_registry

    return load_registry().create("query_reasoner", {"name": "offline"})

def load_run(run_dir: Path | str) -> tuple[SceneGraph, PointSets | None]:
    """RUN_DIR's ``scene_graph.json`` and its points: ``geometry.npz`` (a run) or
    ``points.npz`` (a scene's ``gt/`` folder used as a run)."""
    from ..metrics.files import load_checked_points
    from ..scene_io import load_graph

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("run folder not found", path=run_dir)
    graph = load_graph(run_dir / "scene_graph.json")
    for name in ("geometry.npz", "points.npz"):
        if (run_dir / name).is_file():
            return graph, load_checked_points(run_dir / name, graph)
    return graph, None


def answer_queries(index: SceneIndex, queries: Sequence[Any], reasoner: Any
                   ) -> tuple[dict[str, list[str]], list[dict[str, Any]]]:
    """Query id -> answered part ids (a no-match is left unanswered), plus the records."""
    answers: dict[str, list[str]] = {}
    records = []
    for q in queries:
        try:
            a = reasoner.answer(index, q.query)
        except NoMatchError as exc:
            records.append({"query_id": q.id, "query": q.query, "part_ids": [],
                            "error": str(exc)})
            continue
        answers[q.id] = a.part_ids
        records.append({"query_id": q.id, "query": q.query, "part_ids": a.part_ids})
    return answers, records


def answer_truth_queries(graph: SceneGraph, points: PointSets | None, truth: Any,
                         reasoner: Any | None = None) -> tuple[dict[str, list[str]],
                                                               list[dict[str, Any]]]:
    """``answer_queries`` for every query of ``truth.affordances`` (a
    ``metrics.GroundTruth``) by ``reasoner`` (default: offline): answers by query id and
    the records of the run ``affordances.json``."""
    if truth.affordances is None:
        raise InputError("the scene has no gt/affordances.json to evaluate against")
    return answer_queries(SceneIndex(graph, points), truth.affordances,
                          reasoner or default_query_reasoner())


def evaluate_affordance(graph: SceneGraph, points: PointSets | None, truth: Any,
                        reasoner: Any | None = None) -> dict[str, Any]:
    """Affordance success (``metrics.affordance``) of ``reasoner`` (default: offline)
    answering ``truth.affordances`` (a ``metrics.GroundTruth``) on ``graph``.

    Returns the ``affordance`` section plus ``answers`` in the run ``affordances.json``
    format, so ``physgraph eval`` / ``bench`` can score the same answers from disk."""
    from ..metrics.affordance import affordance_metrics
    from ..metrics.parts import points_by_part

    reasoner = reasoner or default_query_reasoner()
    answers, records = answer_truth_queries(graph, points, truth, reasoner)
    out = affordance_metrics(truth.affordances, answers, points_by_part(graph, points),
                             points_by_part(truth.graph, truth.points))
    out["answers"] = records
    out["reasoner"] = reasoner.name
    return out


def evaluate_affordance_run(run_dir: Path | str, scene_dir: Path | str,
                            reasoner: Any | None = None) -> dict[str, Any]:
    """``evaluate_affordance`` on files: RUN_DIR (see ``load_run``) against SCENE_DIR/gt."""
    from ..metrics.files import load_ground_truth

    graph, points = load_run(run_dir)
    return evaluate_affordance(graph, points, load_ground_truth(scene_dir), reasoner)
