"""Reading and writing ``scene_graph.json``: the pipeline's product, as robots read it.

The JSON Schema in ``physgraph_core/schemas/scene_graph.schema.json`` is the contract;
every read is validated against it (and against the few rules a schema cannot state), so
a bad file fails here, naming the file and the JSON path of the bad field, instead of deep
inside an exporter. Floats are written as Python floats without rounding, so
load -> save -> load is the identity. Geometry that only the pipeline needs (part points,
Gaussians, object features) is not serialized.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np

from . import atomic
from .errors import InputError
from .types import (
    AABB,
    Joint,
    Material,
    ObjectEdge,
    ObjectNode,
    PartEdge,
    PartNode,
    SceneGraph,
)

SCHEMA_VERSION = "1.0"
SCHEMA_RESOURCE = "scene_graph.schema.json"
_MAX_MESSAGE = 200  # schema messages repr the instance; keep a big one readable


# --- schema -------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _schema_text() -> str:
    return resources.files("physgraph_core.schemas").joinpath(SCHEMA_RESOURCE).read_text(
        encoding="utf-8"
    )


def load_schema() -> dict[str, Any]:
    """The packaged JSON Schema (a fresh copy: callers may mutate it)."""
    return json.loads(_schema_text())


@functools.lru_cache(maxsize=1)
def _validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(load_schema())


# --- graph -> dict ------------------------------------------------------------------------


def _floats(values: Iterable[Any]) -> list[float]:
    """A vector as a list of Python floats (numpy scalars are not JSON)."""
    return [float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def _jsonable(value: Any) -> Any:
    """Free-form provenance made JSON-native (numpy, paths and tuples converted)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    return str(value)  # paths, dates, enums: a readable record beats a failed save


def _material_to_dict(material: Material) -> dict[str, Any]:
    return {
        "name": material.name,
        "youngs_modulus_pa": float(material.youngs_modulus_pa),
        "poisson_ratio": float(material.poisson_ratio),
        "density_kg_m3": float(material.density_kg_m3),
        "source": material.source,
    }


def _joint_to_dict(joint: Joint | None) -> dict[str, Any] | None:
    if joint is None:
        return None
    out: dict[str, Any] = {
        "type": joint.type,
        "axis": _floats(joint.axis),
        "origin": _floats(joint.origin),
        "limits": _floats(joint.limits),
    }
    if joint.state is not None:
        out["state"] = float(joint.state)
    return out


def _part_to_dict(part: PartNode) -> dict[str, Any]:
    d: dict[str, Any] = {
        "id": part.id,
        "label": part.label,
        "joint": _joint_to_dict(part.joint),
        "material": _material_to_dict(part.material),
        "material_candidates": [
            {"material": _material_to_dict(m), "probability": float(p)}
            for m, p in part.material_candidates
        ],
        "confidence": float(part.confidence),
    }
    if part.mass_kg is not None:
        d["mass_kg"] = float(part.mass_kg)
    return d


def _object_to_dict(obj: ObjectNode) -> dict[str, Any]:
    d: dict[str, Any] = {
        "id": obj.id,
        "label": obj.label,
        "aabb": {"min": _floats(obj.aabb.min), "max": _floats(obj.aabb.max)},
        "mass_kg": float(obj.mass_kg),
    }
    if obj.mass_range_kg is not None:
        d["mass_range_kg"] = _floats(obj.mass_range_kg)
    d["n_detections"] = int(obj.n_detections)
    d["keyframes"] = [int(k) for k in obj.keyframes]
    d["parts"] = [_part_to_dict(p) for p in obj.parts]
    d["part_edges"] = [
        {"source": e.source, "target": e.target, "description": e.description}
        for e in obj.part_edges
    ]
    return d


def graph_to_dict(graph: SceneGraph) -> dict[str, Any]:
    """The JSON-native form of ``graph`` (schema 1.0); drops points, Gaussians, features."""
    return {
        "schema_version": SCHEMA_VERSION,
        "objects": [_object_to_dict(o) for o in graph.objects],
        "edges": [
            {"source": e.source, "target": e.target, "relation": e.relation,
             "confidence": float(e.confidence)}
            for e in graph.edges
        ],
        "provenance": _jsonable(graph.provenance),
    }


# --- validation ---------------------------------------------------------------------------


def _json_path(parts: Iterable[Any]) -> str:
    """``["objects", 0, "parts"]`` -> ``objects[0].parts`` (the path users see)."""
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "<root>"


def _schema_error_field(error: jsonschema.ValidationError) -> str:
    """The path of the bad field; for a missing property, the property itself."""
    path = list(error.absolute_path)
    if error.validator == "required" and isinstance(error.instance, dict):
        missing = [k for k in error.validator_value if k not in error.instance]
        named = [k for k in missing if repr(k) in error.message] or missing
        if named:
            path.append(named[0])
    return _json_path(path)


def _check_schema(d: Any, source: str) -> None:
    errors = list(_validator().iter_errors(d))
    if not errors:
        return
    best = jsonschema.exceptions.best_match(errors)
    assert best is not None
    message = best.message
    if len(message) > _MAX_MESSAGE:
        message = message[: _MAX_MESSAGE - 3] + "..."
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    raise InputError(f"invalid scene graph: {message}{more}", path=source,
                     field=_schema_error_field(best))


def _check_finite(value: Any, path: list[Any], source: str) -> None:
    """NaN and infinity are not JSON and break every consumer: reject them by path."""
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"invalid scene graph: non-finite number {value}", path=source,
                         field=_json_path(path))
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, [*path, k], source)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_finite(v, [*path, i], source)


def _check_joint(joint: Mapping[str, Any], where: list[Any], source: str) -> None:
    if not math.fsum(a * a for a in joint["axis"]) > 0.0:
        raise InputError("invalid scene graph: joint axis has zero length", path=source,
                         field=_json_path([*where, "axis"]))
    lo, hi = joint["limits"]
    if lo > hi:
        raise InputError(f"invalid scene graph: joint limits [{lo}, {hi}] have lo > hi",
                         path=source, field=_json_path([*where, "limits"]))


def _check_unique(ids: list[str], where: list[Any], key: str, source: str) -> None:
    seen: set[str] = set()
    for i, node_id in enumerate(ids):
        if node_id in seen:
            raise InputError(f"invalid scene graph: duplicate id {node_id!r}", path=source,
                             field=_json_path([*where, i, key]))
        seen.add(node_id)


def _check_refs(edges: list[Mapping[str, Any]], ids: set[str], where: list[Any],
                source: str) -> None:
    for i, edge in enumerate(edges):
        for end in ("source", "target"):
            if edge[end] not in ids:
                raise InputError(f"invalid scene graph: {end} {edge[end]!r} names no node",
                                 path=source, field=_json_path([*where, i, end]))


def _check_semantics(d: Mapping[str, Any], source: str) -> None:
    """Rules JSON Schema cannot state: non-zero axes, lo <= hi, unique ids, edge ends."""
    _check_finite(d, [], source)
    objects = d["objects"]
    _check_unique([o["id"] for o in objects], ["objects"], "id", source)
    for i, obj in enumerate(objects):
        part_ids = [p["id"] for p in obj["parts"]]
        _check_unique(part_ids, ["objects", i, "parts"], "id", source)
        for j, part in enumerate(obj["parts"]):
            if part["joint"] is not None:
                _check_joint(part["joint"], ["objects", i, "parts", j, "joint"], source)
        _check_refs(obj.get("part_edges", []), set(part_ids), ["objects", i, "part_edges"],
                    source)
    _check_refs(d["edges"], {o["id"] for o in objects}, ["edges"], source)


def validate_graph_dict(d: Any, source: str = "<dict>") -> None:
    """Raise ``InputError`` naming ``source`` and the field path if ``d`` is not a valid graph."""
    _check_schema(d, str(source))
    _check_semantics(d, str(source))


# --- dict -> graph ------------------------------------------------------------------------


def _vec(values: Iterable[float]) -> np.ndarray:
    return np.asarray(list(values), dtype=np.float64)


def _material_from_dict(d: Mapping[str, Any]) -> Material:
    return Material(
        name=d["name"],
        youngs_modulus_pa=float(d["youngs_modulus_pa"]),
        poisson_ratio=float(d["poisson_ratio"]),
        density_kg_m3=float(d["density_kg_m3"]),
        source=d.get("source", ""),
    )


def _joint_from_dict(d: Mapping[str, Any] | None) -> Joint | None:
    if d is None:
        return None
    lo, hi = d["limits"]
    state = d.get("state")
    return Joint(type=d["type"], axis=_vec(d["axis"]), origin=_vec(d["origin"]),
                 limits=(float(lo), float(hi)), state=None if state is None else float(state))


def _part_from_dict(d: Mapping[str, Any]) -> PartNode:
    return PartNode(
        id=d["id"],
        label=d["label"],
        joint=_joint_from_dict(d["joint"]),
        material=_material_from_dict(d["material"]),
        material_candidates=[
            (_material_from_dict(c["material"]), float(c["probability"]))
            for c in d.get("material_candidates", [])
        ],
        confidence=float(d.get("confidence", 1.0)),
        mass_kg=None if d.get("mass_kg") is None else float(d["mass_kg"]),
    )


def _object_from_dict(d: Mapping[str, Any]) -> ObjectNode:
    mass_range = d.get("mass_range_kg")
    return ObjectNode(
        id=d["id"],
        label=d["label"],
        aabb=AABB(_vec(d["aabb"]["min"]), _vec(d["aabb"]["max"])),
        mass_kg=float(d["mass_kg"]),
        parts=[_part_from_dict(p) for p in d["parts"]],
        part_edges=[PartEdge(e["source"], e["target"], e["description"])
                    for e in d.get("part_edges", [])],
        mass_range_kg=None if mass_range is None else (float(mass_range[0]),
                                                       float(mass_range[1])),
        n_detections=int(d.get("n_detections", 0)),
        keyframes=[int(k) for k in d.get("keyframes", [])],
    )


def graph_from_dict(d: Any, source: str = "<dict>") -> SceneGraph:
    """Validate ``d`` (see ``validate_graph_dict``) and build the typed graph."""
    validate_graph_dict(d, source)
    return SceneGraph(
        objects=[_object_from_dict(o) for o in d["objects"]],
        edges=[ObjectEdge(e["source"], e["target"], e["relation"],
                          float(e.get("confidence", 1.0))) for e in d["edges"]],
        provenance=copy.deepcopy(dict(d.get("provenance", {}))),
    )


# --- files --------------------------------------------------------------------------------


def save_graph(graph: SceneGraph, path: Path | str, *, indent: int = 2) -> Path:
    """Write ``graph`` atomically as JSON; validated first so no invalid file is ever written."""
    path = Path(path)
    d = graph_to_dict(graph)
    validate_graph_dict(d, str(path))
    if indent == 2:
        return atomic.write_json(path, d)
    return atomic.write_text(path, json.dumps(d, indent=indent) + "\n")


def read_json(path: Path | str) -> Any:
    """The JSON value in ``path``: every way reading it fails is an ``InputError`` naming
    the file (missing, unreadable, not UTF-8, not JSON, nested too deeply to parse)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("required file is missing", path=path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}",
                         path=path) from None
    except RecursionError:
        raise InputError("JSON nested too deeply to read", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path=path) from None


def load_graph(path: Path | str) -> SceneGraph:
    """Read and validate a ``scene_graph.json``; errors name the file and the field."""
    return graph_from_dict(read_json(path), source=str(path))
