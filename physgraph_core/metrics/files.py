"""Reading a run folder and a scene's ground truth for evaluation.

RUN_DIR: ``scene_graph.json``, optional ``geometry.npz`` (point sets) and optional
``affordances.json`` ``{"answers": [{"query_id", "query", "part_ids"}]}``.
SCENE_DIR: ``gt/scene_graph.json``, optional ``gt/points.npz`` and optional
``gt/affordances.json`` ``{"version": 1, "queries": [{"id", "query", "object_id",
"part_ids", "action"}]}`` and optional ``gt/part_visibility.json`` ``{"version": 1,
"image_px", "parts": {part_id: {"frames", "max_px"}}}``. A bad or missing file raises
``InputError`` naming the file and the field; point-set ids must name nodes of the graph
beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..point_sets import PointSets, load_points
from ..scene_io import load_graph, read_json
from ..types import SceneGraph
from .affordance import AffordanceQuery
from .articulation import PartVisibility

AFFORDANCE_VERSION = 1


@dataclass
class GroundTruth:
    """What a scene folder says is true."""

    graph: SceneGraph
    points: PointSets | None = None
    affordances: list[AffordanceQuery] | None = None
    visibility: PartVisibility | None = None


@dataclass
class Prediction:
    """What a run produced: the graph, its geometry and its affordance answers."""

    graph: SceneGraph
    points: PointSets | None = None
    affordances: dict[str, list[str]] | None = None


def _list_of(d: Any, key: str, path: Path) -> list[Any]:
    if not isinstance(d, dict) or not isinstance(d.get(key), list):
        raise InputError(f"expected an object with a list {key!r}", path=path, field=key)
    return list(d[key])


def _str_list(value: Any, path: Path, field: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise InputError("expected a list of part-id strings", path=path, field=field)
    return list(value)


def _item_str(item: dict[str, Any], key: str, path: Path, field: str,
              required: bool = True) -> str:
    value = item.get(key, None if required else "")
    if not isinstance(value, str):
        raise InputError("expected a string", path=path, field=f"{field}.{key}")
    return value


def load_gt_affordances(path: Path, graph: SceneGraph,
                        points: PointSets | None) -> list[AffordanceQuery]:
    """Parse ``gt/affordances.json``; every GT part it names must have GT points."""
    d = read_json(path)
    if isinstance(d, dict) and d.get("version", AFFORDANCE_VERSION) != AFFORDANCE_VERSION:
        raise InputError(f"unsupported version {d.get('version')!r} (expected "
                         f"{AFFORDANCE_VERSION})", path=path, field="version")
    part_ids = {p.id for o in graph.objects for p in o.parts}
    queries, seen = [], set()
    for i, item in enumerate(_list_of(d, "queries", path)):
        where = f"queries[{i}]"
        if not isinstance(item, dict):
            raise InputError("expected an object", path=path, field=where)
        qid = _item_str(item, "id", path, where)
        if qid in seen:
            raise InputError(f"duplicate query id {qid!r}", path=path, field=f"{where}.id")
        seen.add(qid)
        ids = _str_list(item.get("part_ids"), path, f"{where}.part_ids")
        if not ids:
            raise InputError("a query needs at least one part id", path=path,
                             field=f"{where}.part_ids")
        for pid in ids:
            if pid not in part_ids:
                raise InputError(f"part {pid!r} is not in the GT scene graph", path=path,
                                 field=f"{where}.part_ids")
            if points is None or not len(points.parts.get(pid, ())):
                raise InputError(f"part {pid!r} has no points in gt/points.npz (affordance "
                                 "IoU needs them)", path=path, field=f"{where}.part_ids")
        queries.append(AffordanceQuery(
            id=qid, query=_item_str(item, "query", path, where), part_ids=tuple(ids),
            object_id=_item_str(item, "object_id", path, where, required=False),
            action=_item_str(item, "action", path, where, required=False)))
    return queries


def load_pred_affordances(path: Path) -> dict[str, list[str]]:
    """Parse a run's ``affordances.json`` into query id -> answered part ids.

    Part ids are not checked against the graph: an answer naming a part that does not
    exist is a wrong answer (IoU 0), not a broken file.
    """
    answers: dict[str, list[str]] = {}
    for i, item in enumerate(_list_of(read_json(path), "answers", path)):
        where = f"answers[{i}]"
        if not isinstance(item, dict):
            raise InputError("expected an object", path=path, field=where)
        qid = _item_str(item, "query_id", path, where)
        if qid in answers:
            raise InputError(f"duplicate answer for query {qid!r}", path=path,
                             field=f"{where}.query_id")
        answers[qid] = _str_list(item.get("part_ids"), path, f"{where}.part_ids")
    return answers


def load_checked_points(path: Path, graph: SceneGraph) -> PointSets:
    """``load_points`` plus the check that every id names a node of ``graph``."""
    points = load_points(path)
    object_ids = {o.id for o in graph.objects}
    part_ids = {p.id for o in graph.objects for p in o.parts}
    for key in points.objects:
        if key not in object_ids:
            raise InputError(f"object {key!r} is not in the scene graph", path=path,
                             field=f"object/{key}")
    for key in points.parts:
        if key not in part_ids:
            raise InputError(f"part {key!r} is not in the scene graph", path=path,
                             field=f"part/{key}")
    return points


def _scene_gt(scene_dir: Path) -> Path:
    gt = Path(scene_dir) / "gt"
    if not (gt / "scene_graph.json").is_file():
        raise InputError("no ground truth: gt/scene_graph.json is missing",
                         path=gt / "scene_graph.json")
    return gt


def load_ground_truth(scene_dir: Path | str, graph: SceneGraph | None = None) -> GroundTruth:
    """The scene's GT graph (or ``graph`` when the caller already has it), points, queries."""
    scene_dir = Path(scene_dir)
    if graph is None:
        graph = load_graph(_scene_gt(scene_dir) / "scene_graph.json")
    gt = scene_dir / "gt"
    points = (load_checked_points(gt / "points.npz", graph)
              if (gt / "points.npz").is_file() else None)
    aff = gt / "affordances.json"
    queries = load_gt_affordances(aff, graph, points) if aff.is_file() else None
    vis = gt / "part_visibility.json"
    visibility = load_part_visibility(vis) if vis.is_file() else None
    return GroundTruth(graph, points, queries, visibility)


def load_part_visibility(path: Path) -> PartVisibility:
    """``gt/part_visibility.json``: how many frames show each part, and how large."""
    d = read_json(path)
    if not isinstance(d, dict) or d.get("version") != 1:
        raise InputError("expected a part-visibility file of version 1", path=path,
                         field="version")
    image_px = d.get("image_px")
    if not isinstance(image_px, int) or image_px <= 0:
        raise InputError("image_px must be a positive integer", path=path, field="image_px")
    parts = d.get("parts")
    if not isinstance(parts, dict):
        raise InputError("parts must be an object of part id -> {frames, max_px}", path=path,
                         field="parts")
    out: dict[str, tuple[int, int]] = {}
    for pid, v in parts.items():
        if not (isinstance(v, dict) and isinstance(v.get("frames"), int)
                and isinstance(v.get("max_px"), int)):
            raise InputError("each part needs integer frames and max_px", path=path,
                             field=f"parts/{pid}")
        out[str(pid)] = (v["frames"], v["max_px"])
    return PartVisibility(image_px, out)


def load_prediction(run_dir: Path | str, graph: SceneGraph | None = None) -> Prediction:
    """The run's graph (or ``graph`` when the caller already has it), geometry, answers."""
    run_dir = Path(run_dir)
    if graph is None:
        if not run_dir.is_dir():
            raise InputError("run folder not found", path=run_dir)
        graph = load_graph(run_dir / "scene_graph.json")
    geo = run_dir / "geometry.npz"
    points = load_checked_points(geo, graph) if geo.is_file() else None
    aff = run_dir / "affordances.json"
    return Prediction(graph, points, load_pred_affordances(aff) if aff.is_file() else None)
