"""MultiScan articulation annotations (``<scan>.annotations.json``) as a ground-truth graph.

The file (MultiScan ``multiscan@0.0.1``) holds, in the scan's z-up world frame (metres)::

    objects[i].label            "wall_cabinet.1": category, a dot, an instance number
    objects[i].type             "movable" | "fixed" | "arch" | "fixed object" | ...
    objects[i].obb              centroid (3), axesLengths (3), normalizedAxes (9: the
                                three unit box axes one after another), min/max (3)
    objects[i].parts            ["door.1", "wall_cabinet.1", ...] part names (optional)
    articulations["obj:part"]   type "rotation" | "translation", origin (3), axis (3),
                                rangeMin, rangeMax (rad or m), state, isClosed

``read_multiscan_annotation`` turns it into a ``SceneGraph`` without any frames (the
dataset-free ground-truth loader):

- one ``ObjectNode`` per object: ``id`` the full label, ``label`` the category (the label
  without its ``.N`` suffix, or its semantic class with ``semantic_labels=True``), ``aabb``
  the axis-aligned box of the oriented box's 8 corners;
- one ``PartNode`` per listed part; an articulated one gets a ``Joint`` (``rotation`` ->
  revolute, ``translation`` -> prismatic) with the axis normalised to unit length. Joint
  limits are the annotated ``(rangeMin, rangeMax)`` and ``Joint.state`` the annotated
  ``state`` in the same joint-value frame (the scene-graph convention when a state is
  known; 0 = closed), and ``provenance["articulations"]`` keeps it with ``isClosed``
  and the raw range;
- the annotation has no mass or material, and the schema (``scene_io``) rejects NaN, so
  ``mass_kg`` is ``0.0`` (meaning unknown) and every part's material is
  ``UNKNOWN_MATERIAL`` (name ``"unknown"``, all constants 0): both validate and neither
  can be mistaken for a measurement. Object ``type`` goes to
  ``provenance["object_types"]``.

Malformed entries (a zero or non-finite axis, a missing field, an articulation naming no
listed part) raise InputError naming the file and the JSON path, e.g.
``articulations["door.1:door.1"].axis``.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from physgraph_core.errors import InputError
from physgraph_core.types import AABB, Joint, JointType, Material, ObjectNode, PartNode, SceneGraph

from .common import read_json

UNKNOWN_MATERIAL = Material(name="unknown", youngs_modulus_pa=0.0, poisson_ratio=0.0,
                            density_kg_m3=0.0,
                            source="MultiScan annotations carry no material (placeholder)")
UNKNOWN_MASS_KG = 0.0  # the annotation has no mass; the schema allows no NaN
JOINT_TYPES: dict[str, JointType] = {"rotation": "revolute", "translation": "prismatic"}
OBJECT_LABEL_MAP = "object_semantic_label_map.csv"
PART_LABEL_MAP = "part_semantic_label_map.csv"
_SUFFIX_RE = re.compile(r"^(.*)\.(\d+)$")


def category(name: str) -> str:
    """``"wall_cabinet.1"`` -> ``"wall_cabinet"`` (names without a suffix stay as they are)."""
    m = _SUFFIX_RE.match(name)
    return m.group(1) if m else name


def _number(value: Any, path: Path, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value):
        raise InputError(f"expected a finite number, got {value!r}", path=path, field=where)
    return float(value)


def _vector(value: Any, n: int, path: Path, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise InputError(f"expected a list of {n} numbers, got {json.dumps(value)[:80]}",
                         path=path, field=where)
    return np.array([_number(v, path, f"{where}[{i}]") for i, v in enumerate(value)])


def _require(obj: dict[str, Any], key: str, path: Path, where: str) -> Any:
    if key not in obj:
        raise InputError("required field is missing", path=path, field=f"{where}.{key}")
    return obj[key]


def read_label_map(path: Path, key: str, value: str) -> dict[str, str]:
    """``{name: semantic name}`` from a MultiScan label-map CSV (columns ``key``, ``value``)."""
    if not path.is_file():
        raise InputError("label map is missing", path=path)
    with path.open(encoding="utf-8", newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or key not in reader.fieldnames or (
                value not in reader.fieldnames):
            raise InputError(f"line 1 must name the columns {key!r} and {value!r}, got "
                             f"{reader.fieldnames}", path=path)
        out: dict[str, str] = {}
        for row in reader:
            if not row.get(key) or not row.get(value):
                raise InputError(f"line {reader.line_num} has an empty {key!r} or {value!r}",
                                 path=path)
            out[row[key]] = row[value]
    return out


def obb_aabb(obb: dict[str, Any], path: Path, where: str) -> AABB:
    """The axis-aligned box of an oriented box's 8 corners."""
    centre = _vector(_require(obb, "centroid", path, where), 3, path, f"{where}.centroid")
    lengths = _vector(_require(obb, "axesLengths", path, where), 3, path,
                      f"{where}.axesLengths")
    axes = _vector(_require(obb, "normalizedAxes", path, where), 9, path,
                   f"{where}.normalizedAxes").reshape(3, 3)  # row k = box axis k
    if np.any(lengths < 0):
        raise InputError(f"box lengths must be >= 0, got {lengths.tolist()}", path=path,
                         field=f"{where}.axesLengths")
    norms = np.linalg.norm(axes, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise InputError(f"box axes must be unit vectors, got lengths {norms.round(4).tolist()}",
                         path=path, field=f"{where}.normalizedAxes")
    signs = np.array(list(itertools.product((-0.5, 0.5), repeat=3)))
    corners = centre + (signs * lengths) @ axes
    return AABB(corners.min(axis=0), corners.max(axis=0))


def _joint(art: Any, path: Path, where: str) -> tuple[Joint, dict[str, Any]]:
    """The Joint of one articulation entry and its annotated state (for provenance)."""
    if not isinstance(art, dict):
        raise InputError(f"expected an object, got {type(art).__name__}", path=path,
                         field=where)
    kind = _require(art, "type", path, where)
    if kind not in JOINT_TYPES:
        raise InputError(f"expected one of {list(JOINT_TYPES)}, got {kind!r}", path=path,
                         field=f"{where}.type")
    axis = _vector(_require(art, "axis", path, where), 3, path, f"{where}.axis")
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise InputError(f"joint axis has zero length: {axis.tolist()}", path=path,
                         field=f"{where}.axis")
    origin = _vector(_require(art, "origin", path, where), 3, path, f"{where}.origin")
    lo = _number(_require(art, "rangeMin", path, where), path, f"{where}.rangeMin")
    hi = _number(_require(art, "rangeMax", path, where), path, f"{where}.rangeMax")
    if lo > hi:
        raise InputError(f"rangeMin {lo} > rangeMax {hi}", path=path, field=f"{where}.rangeMin")
    state = _number(art.get("state", 0.0), path, f"{where}.state")
    closed = art.get("isClosed")
    if closed is not None and not isinstance(closed, bool):
        raise InputError(f"expected true or false, got {closed!r}", path=path,
                         field=f"{where}.isClosed")
    joint = Joint(type=JOINT_TYPES[kind], axis=axis / norm, origin=origin,
                  limits=(lo, hi), state=state)
    return joint, {"type": kind, "state": state, "is_closed": closed, "range": [lo, hi]}


def read_multiscan_annotation(path: Path | str, semantic_labels: bool = False) -> SceneGraph:
    """The ground-truth ``SceneGraph`` of a MultiScan ``*.annotations.json`` (no frames).

    ``semantic_labels`` maps object and part categories through the label-map CSVs beside
    the file (``wall_cabinet`` -> ``cabinet``; names absent from a map keep their category).
    The result is validated against the scene-graph schema before it is returned.
    """
    path = Path(path)
    doc = read_json(path)
    if "objects" not in doc:
        raise InputError("required field is missing", path=path, field="objects")
    objects_raw = doc["objects"]
    if not isinstance(objects_raw, list):
        raise InputError("expected a list", path=path, field="objects")
    arts_raw = doc.get("articulations", {})
    if not isinstance(arts_raw, dict):
        raise InputError("expected an object keyed \"object:part\"", path=path,
                         field="articulations")
    obj_map: dict[str, str] = {}
    part_map: dict[str, str] = {}
    if semantic_labels:
        obj_map = read_label_map(path.parent / OBJECT_LABEL_MAP, "objectName",
                                 "objectSemanticName")
        part_map = read_label_map(path.parent / PART_LABEL_MAP, "partName",
                                  "partSemanticName")

    objects: list[ObjectNode] = []
    types: dict[str, str] = {}
    parts_of: dict[str, dict[str, PartNode]] = {}
    for i, o in enumerate(objects_raw):
        where = f"objects[{i}]"
        if not isinstance(o, dict):
            raise InputError(f"expected an object, got {type(o).__name__}", path=path,
                             field=where)
        label = _require(o, "label", path, where)
        if not isinstance(label, str) or not label:
            raise InputError(f"expected a non-empty string, got {label!r}", path=path,
                             field=f"{where}.label")
        if label in parts_of:
            raise InputError(f"duplicate object label {label!r}", path=path,
                             field=f"{where}.label")
        obb = _require(o, "obb", path, where)
        if not isinstance(obb, dict):
            raise InputError("expected an object", path=path, field=f"{where}.obb")
        aabb = obb_aabb(obb, path, f"{where}.obb")
        names = o.get("parts", [])
        if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
            raise InputError("expected a list of part names", path=path,
                             field=f"{where}.parts")
        parts: dict[str, PartNode] = {}
        for j, name in enumerate(names):
            if name in parts:
                raise InputError(f"duplicate part {name!r}", path=path,
                                 field=f"{where}.parts[{j}]")
            cat = category(name)
            parts[name] = PartNode(id=name, label=part_map.get(cat, cat), joint=None,
                                   material=UNKNOWN_MATERIAL)
        cat = category(label)
        objects.append(ObjectNode(id=label, label=obj_map.get(cat, cat), aabb=aabb,
                                  mass_kg=UNKNOWN_MASS_KG, parts=list(parts.values())))
        types[label] = str(o.get("type", ""))
        parts_of[label] = parts

    states: dict[str, dict[str, Any]] = {}
    for key, art in arts_raw.items():
        where = f'articulations["{key}"]'
        obj_id, sep, part_id = key.partition(":")
        if not sep:
            raise InputError(f"key {key!r} is not \"object:part\"", path=path, field=where)
        if obj_id not in parts_of:
            raise InputError(f"names object {obj_id!r}, which is not in 'objects'", path=path,
                             field=where)
        if part_id not in parts_of[obj_id]:
            raise InputError(f"names part {part_id!r}, which object {obj_id!r} does not list",
                             path=path, field=where)
        joint, state = _joint(art, path, where)
        parts_of[obj_id][part_id].joint = joint
        states[key] = state

    graph = SceneGraph(objects=objects, provenance={
        "source": "multiscan annotation",
        "file": str(path),
        "format_version": str(doc.get("version", "")),
        "scan_id": str(doc.get("scanId", "")),
        "mass_kg": "unknown (0.0)",
        "material": "unknown (placeholder, all constants 0)",
        "joint_limits": "(rangeMin, rangeMax), in the frame of the annotated state",
        "object_types": types,
        "articulations": states,
    })
    from physgraph_core.scene_io import graph_to_dict, validate_graph_dict

    validate_graph_dict(graph_to_dict(graph), str(path))
    return graph


__all__ = ["UNKNOWN_MASS_KG", "UNKNOWN_MATERIAL", "category", "obb_aabb", "read_label_map",
           "read_multiscan_annotation"]
