"""A compact, deterministic form of a ``SceneGraph`` for LLM prompts.

``compact_graph(graph)`` keeps what a language model needs to pick a part for a task and
drops everything else (points, features, Gaussians, material constants, candidates,
provenance): per object its id, label, box centre and size (metres, rounded to 1 cm) and
mass (3 significant digits); per part its id, label, material name and joint (type
``revolute``/``prismatic``, unit axis rounded to 0.01, origin rounded to 1 cm); the
object's part edges and the scene's object relations. ``part_centres`` (part id -> world
point, e.g. point centroids) and ``part_positions`` (part id -> a phrase such as
``"top left"``) add a rounded ``centre`` and a ``position`` per part when given.

``compact_text`` is its JSON text: keys in a fixed order, no whitespace, ASCII only
(labels with odd characters are escaped by ``json.dumps``), so the same graph always
gives the same bytes (the prompt, and so the answer cache key, is stable). Objects and
parts keep the graph's order; numbers are rounded to fixed decimals and ``-0.0`` is
written as ``0``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .types import Joint, ObjectNode, SceneGraph

COMPACT_VERSION = 1
CM = 2  # decimals for metres (1 cm)
AXIS = 2  # decimals for unit axes


def _num(x: float, decimals: int) -> float | int:
    v = round(float(x), decimals)
    if v == 0 or not math.isfinite(v):
        return 0
    return int(v) if decimals == 0 else v


def _vec(v: Any, decimals: int = CM) -> list[float | int]:
    return [_num(x, decimals) for x in np.asarray(v, dtype=np.float64).reshape(-1)]


def _sig(x: float, digits: int = 3) -> float | int:
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return 0
    return _num(x, max(0, digits - 1 - int(math.floor(math.log10(abs(x))))))


def _joint(j: Joint) -> dict[str, Any]:
    axis = np.asarray(j.axis, dtype=np.float64)
    n = float(np.linalg.norm(axis))
    out: dict[str, Any] = {"type": j.type, "axis": _vec(axis / n if n > 0 else axis, AXIS),
                           "origin": _vec(j.origin)}
    lo, hi = j.limits
    dec = AXIS if j.type == "revolute" else CM
    out["limits"] = [_num(lo, dec), _num(hi, dec)]
    return out


def _object(obj: ObjectNode, centres: Mapping[str, Any], positions: Mapping[str, str]
            ) -> dict[str, Any]:
    lo, hi = np.asarray(obj.aabb.min, float), np.asarray(obj.aabb.max, float)
    parts = []
    for p in obj.parts:
        d: dict[str, Any] = {"id": p.id, "label": p.label, "material": p.material.name}
        if p.id in centres and centres[p.id] is not None:
            d["centre"] = _vec(centres[p.id])
        if positions.get(p.id):
            d["position"] = positions[p.id]
        if p.joint is not None:
            d["joint"] = _joint(p.joint)
        parts.append(d)
    out: dict[str, Any] = {"id": obj.id, "label": obj.label, "centre": _vec((lo + hi) / 2),
                           "size": _vec(hi - lo), "mass_kg": _sig(obj.mass_kg),
                           "parts": parts}
    if obj.part_edges:
        out["part_edges"] = [[e.source, e.description, e.target] for e in obj.part_edges]
    return out


def compact_graph(graph: SceneGraph, part_centres: Mapping[str, Any] | None = None,
                  part_positions: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The compact JSON-able dict (see the module docstring)."""
    centres = part_centres or {}
    positions = part_positions or {}
    out: dict[str, Any] = {"compact_version": COMPACT_VERSION, "units": "m, kg, rad"}
    up = graph.provenance.get("up") if isinstance(graph.provenance, dict) else None
    if isinstance(up, (list, tuple)) and len(up) == 3:
        out["up"] = _vec(up, AXIS)
    out["objects"] = [_object(o, centres, positions) for o in graph.objects]
    out["relations"] = [[e.source, e.relation, e.target] for e in graph.edges]
    return out


def compact_text(graph: SceneGraph, part_centres: Mapping[str, Any] | None = None,
                 part_positions: Mapping[str, str] | None = None) -> str:
    """``compact_graph`` as deterministic ASCII JSON text (no spaces)."""
    return json.dumps(compact_graph(graph, part_centres, part_positions),
                      separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def compact_ids(compact: Mapping[str, Any]) -> tuple[list[str], list[str]]:
    """(object ids, part ids) named by a compact dict, in order (for round-trip checks)."""
    objs = [str(o["id"]) for o in compact.get("objects", [])]
    parts = [str(p["id"]) for o in compact.get("objects", []) for p in o.get("parts", [])]
    return objs, parts


__all__ = ["COMPACT_VERSION", "compact_graph", "compact_ids", "compact_text"]
