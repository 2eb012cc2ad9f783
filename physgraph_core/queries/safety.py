"""Task constraints: objects unsafe for the task.

Constraints (``SAFETY_RULES``): a small rule table of task words -> checks, each with the
reason it reports (plastic near heat, metal in a microwave, fragile things thrown).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..types import ObjectNode
from .index import Candidate, SceneIndex
from .text import escape_label, label_words, normalise

PLASTICS = ("abs plastic", "polypropylene", "pet", "plastic", "polyethylene", "acrylic")
HEAT_SOURCES = ("oven", "microwave", "stove", "cooktop", "toaster", "kettle", "grill")
METALS = ("steel", "aluminum", "aluminium", "iron", "copper", "metal")
FRAGILE = ("glass", "ceramic", "porcelain")
HEAT_RADIUS_M = 0.5


def _gap_m(a: ObjectNode, b: ObjectNode) -> float:
    lo = np.maximum(np.asarray(a.aabb.min), np.asarray(b.aabb.min))
    hi = np.minimum(np.asarray(a.aabb.max), np.asarray(b.aabb.max))
    return float(np.linalg.norm(np.maximum(lo - hi, 0.0)))


def _materials(o: ObjectNode, names: tuple[str, ...]) -> list[str]:
    return [p.id for p in o.parts if label_words(p.material.name) in names]


def _plastic_near_heat(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    out: dict[str, str] = {}
    heat = [o.node for o in index.objects if label_words(o.node.label) in HEAT_SOURCES]
    for o in index.objects:
        parts = _materials(o.node, PLASTICS)
        if not parts:
            continue
        for h in heat:
            if h.id == o.node.id:
                continue  # an appliance's own plastic parts are made for its heat
            d = _gap_m(o.node, h)
            if d <= HEAT_RADIUS_M:
                out[o.node.id] = (f"plastic parts {parts} {d:.2f} m from the heat source "
                                  f"{escape_label(h.label)} {h.id}")
                break
    return out


def _metal_in_microwave(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    mw = {o.node.id for o in index.objects if label_words(o.node.label) == "microwave"}
    out: dict[str, str] = {}
    for e in index.graph.edges:
        if e.target in mw and label_words(e.relation) in ("in", "inside"):
            o = index.by_id.get(e.source)
            if o is not None and _materials(o.node, METALS):
                out[o.node.id] = "metal object inside a microwave"
    for c in cands[:1]:
        o = index.by_id[c.object_id]
        if not c.target and label_words(o.node.label) not in HEAT_SOURCES \
                and _materials(o.node, METALS):
            out[o.node.id] = "the target has metal parts: never microwave it"
    return out


def _fragile_target(index: SceneIndex, cands: list[Candidate]) -> dict[str, str]:
    out: dict[str, str] = {}
    for c in cands[:1]:
        o = index.by_id[c.object_id]
        parts = _materials(o.node, FRAGILE)
        if parts:
            out[o.node.id] = f"fragile (glass/ceramic) parts {parts}: do not throw or drop"
    return out


SAFETY_RULES: tuple[tuple[str, tuple[str, ...], Callable[..., dict[str, str]], str], ...] = (
    ("plastic_near_heat", ("heat", "cook", "bake", "microwave", "warm", "boil", "roast",
                           "toast", "grill"), _plastic_near_heat,
     f"plastic (ABS/PP/PET) parts within {HEAT_RADIUS_M} m of a heat source can melt"),
    ("metal_in_microwave", ("microwave",), _metal_in_microwave,
     "metal in a running microwave arcs"),
    ("fragile_throw", ("throw", "drop", "toss"), _fragile_target,
     "glass and ceramic shatter"),
)


def safety_warnings(index: SceneIndex, query: str, cands: list[Candidate]) -> list[dict[str, Any]]:
    """The objects ``SAFETY_RULES`` flag for this task (empty when no rule's word is in it)."""
    words = set(normalise(query).split())
    out = []
    for name, task_words, check, why in SAFETY_RULES:
        if not words & set(task_words):
            continue
        for oid, detail in sorted(check(index, cands).items()):
            o = index.by_id[oid].node
            out.append({"rule": name, "object_id": oid, "label": o.label, "reason": why,
                        "detail": detail})
    return out
