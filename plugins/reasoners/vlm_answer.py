"""The answer a vision-language model must give, and its validation.

A model's reply is text from outside: it is parsed with ``json.loads`` (never evaluated),
checked against a JSON schema, then against the view it answers (the part and vertex
indices it names exist, a hinge has two distinct vertices with 3D positions and a
non-zero axis, a slide edge exists and has a direction, probabilities lie in [0, 1]).
Material names are mapped onto the knowledge base: the model picks names, the constants
``E``, ``nu``, ``rho`` always come from ``knowledge_base.json``.

Every check raises ``AnswerError`` with a message meant to be shown back to the model on a
retry, so the message says what was wrong and what is allowed.
"""

from __future__ import annotations

import json
import re
from typing import Any

import jsonschema
import numpy as np

from physgraph_core.text import clean_text
from physgraph_core.types import Material, PartAnswer, ReasoningView, RelationQuery, ViewAnswer

# Bump when the prompt, the schema or the mapping changes: it is part of the cache key.
SCHEMA_VERSION = "physgraph-vlm-2"

MOTIONS = ("revolute", "prismatic", "fixed")
DEFAULT_RELATIONS = ("on", "under", "in", "contains", "attached to", "next to")

# Common names a model uses for the knowledge base's materials.
MATERIAL_ALIASES = {
    "aluminium": "aluminum", "aluminum_alloy": "aluminum", "anodized_aluminum": "aluminum",
    "plastic": "abs_plastic", "abs": "abs_plastic", "hard_plastic": "abs_plastic",
    "pp": "polypropylene", "polypropylene_plastic": "polypropylene",
    "polyethylene_terephthalate": "pet", "pet_plastic": "pet",
    "metal": "steel", "stainless_steel": "steel", "iron": "steel", "carbon_steel": "steel",
    "timber": "wood", "mdf": "wood", "plywood": "wood", "particleboard": "wood",
    "hardwood": "wood", "softwood": "wood", "oak": "wood", "pine": "wood",
    "wood_veneer": "wood", "laminate": "wood",
    "porcelain": "ceramic", "stoneware": "ceramic", "earthenware": "ceramic",
    "tempered_glass": "glass", "cloth": "fabric", "textile": "fabric",
    "upholstery": "fabric", "foam": "fabric", "cement": "concrete", "silicone": "rubber",
}

_NAME = {"type": "string", "minLength": 1, "maxLength": 80, "pattern": r"^[^\x00-\x1f\x7f]+$"}
_INDEX = {"type": "integer", "minimum": 0}


class AnswerError(ValueError):
    """A model reply that cannot be used; the message is fed back on a retry."""


def view_schema(material_names: list[str]) -> dict[str, Any]:
    """JSON schema of the answer for one view (also sent as the response format)."""
    material = {
        "type": "object",
        "properties": {"name": {"type": "string", "enum": material_names},
                       "probability": {"type": "number", "minimum": 0, "maximum": 1}},
        "required": ["name", "probability"],
        "additionalProperties": False,
    }
    part = {
        "type": "object",
        "properties": {
            "part": _INDEX,
            "label": _NAME,
            "motion": {"type": "string", "enum": list(MOTIONS)},
            "hinge": {"anyOf": [
                {"type": "object",
                 "properties": {"start": _INDEX, "end": _INDEX},
                 "required": ["start", "end"], "additionalProperties": False},
                {"type": "null"}]},
            "slide_edge": {"anyOf": [_INDEX, {"type": "null"}]},
            "materials": {"type": "array", "minItems": 1, "maxItems": 5, "items": material},
        },
        "required": ["part", "label", "motion", "hinge", "slide_edge", "materials"],
        "additionalProperties": False,
    }
    return {
        "type": "object",
        "properties": {"object_label": _NAME,
                       "parts": {"type": "array", "items": part}},
        "required": ["object_label", "parts"],
        "additionalProperties": False,
    }


def relation_schema(relations: list[str]) -> dict[str, Any]:
    return {
        "type": "object",
        "properties": {"relation": {"type": "string", "enum": relations},
                       "confidence": {"type": "number", "minimum": 0, "maximum": 1}},
        "required": ["relation", "confidence"],
        "additionalProperties": False,
    }


# --- parsing ------------------------------------------------------------------------------

_FENCE = re.compile(r"^\s*```(?:json|JSON)?\s*\n?(.*?)\n?\s*```\s*$", re.DOTALL)


def parse_json(text: str) -> Any:
    """The JSON value of a reply (a Markdown code fence around it is tolerated)."""
    m = _FENCE.match(text)
    body = m.group(1) if m else text
    try:
        return json.loads(body, parse_constant=_no_constant)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise AnswerError(f"the reply is not valid JSON ({exc}); reply with one JSON "
                          "object only") from None


def _no_constant(name: str) -> Any:
    raise AnswerError(f"the reply holds {name}, which is not a JSON number; use numbers only")


def check_schema(value: Any, schema: dict[str, Any]) -> None:
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(value), key=lambda e: list(e.absolute_path))
    if errors:
        lines = []
        for e in errors[:8]:
            where = "/".join(str(p) for p in e.absolute_path) or "(top level)"
            lines.append(f"at {where}: {_short(e.message)}")
        raise AnswerError("the JSON does not follow the schema: " + "; ".join(lines))


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


def material_key(name: str) -> str:
    key = re.sub(r"[\s\-]+", "_", name.strip().lower())
    return MATERIAL_ALIASES.get(key, key)


def clean_label(text: str) -> str:
    """A model's label as a node label: lower case, and clean (``physgraph_core.text``:
    no control characters or unpaired surrogates, bounded), before it is cached."""
    return clean_text(text).lower()


def normalise_materials(value: Any, known: set[str]) -> None:
    """Map material synonyms to knowledge-base names in place (before the schema check)."""
    if not isinstance(value, dict) or not isinstance(value.get("parts"), list):
        return
    for part in value["parts"]:
        if isinstance(part, dict) and isinstance(part.get("materials"), list):
            for m in part["materials"]:
                if isinstance(m, dict) and isinstance(m.get("name"), str):
                    key = material_key(m["name"])
                    if key in known:
                        m["name"] = key


# --- semantic checks ----------------------------------------------------------------------


def validate_view_answer(value: Any, view: ReasoningView, materials: dict[str, Material]) -> dict[str, Any]:
    """The reply checked against the schema and the view; returns the cleaned answer.

    The cleaned answer (labels normalised, material probabilities merged per name and
    scaled to sum to at most 1) is what the cache stores.
    """
    normalise_materials(value, set(materials))
    check_schema(value, view_schema(sorted(materials)))
    by_index = {p.index: p for p in view.parts}
    problems: list[str] = []
    seen: set[int] = set()
    parts_out = []
    for part in value["parts"]:
        i = part["part"]
        if i not in by_index:
            problems.append(f"part {i} does not exist (parts are {sorted(by_index)})")
            continue
        if i in seen:
            problems.append(f"part {i} is answered twice")
            continue
        seen.add(i)
        pv = by_index[i]
        if not clean_label(part["label"]):
            problems.append(f"part {i}: the label is blank")
        motion, hinge, slide = part["motion"], part["hinge"], part["slide_edge"]
        if hinge is not None:
            s, e = hinge["start"], hinge["end"]
            V = len(pv.vertices_2d)
            if motion != "revolute":
                problems.append(f"part {i}: a hinge is given but motion is {motion!r}")
            elif not (s < V and e < V):
                problems.append(f"part {i}: hinge vertex {max(s, e)} does not exist (part {i} "
                                f"has vertices 0..{V - 1})")
            elif s == e:
                problems.append(f"part {i}: hinge start and end are the same vertex {s}")
            elif not np.all(np.isfinite(pv.vertices_3d[[s, e]])):
                problems.append(f"part {i}: hinge vertex {s} or {e} has no 3D position; pick "
                                "vertices whose 3D position is given")
            elif float(np.linalg.norm(pv.vertices_3d[e] - pv.vertices_3d[s])) < 1e-4:
                problems.append(f"part {i}: hinge {s}->{e} has a zero-length axis (the two "
                                "vertices coincide in 3D)")
        if slide is not None:
            E = len(pv.edge_directions)
            if motion != "prismatic":
                problems.append(f"part {i}: a slide_edge is given but motion is {motion!r}")
            elif slide >= E:
                problems.append(f"part {i}: slide_edge {slide} does not exist (part {i} has "
                                f"edges 0..{E - 1})")
            elif not np.all(np.isfinite(pv.edge_directions[slide])) \
                    or float(np.linalg.norm(pv.edge_directions[slide])) < 1e-6:
                problems.append(f"part {i}: edge {slide} has no 3D direction (zero axis)")
        probs: dict[str, float] = {}
        for m in part["materials"]:
            probs[m["name"]] = probs.get(m["name"], 0.0) + float(m["probability"])
        total = sum(probs.values())
        if total <= 0:
            problems.append(f"part {i}: material probabilities are all zero")
            continue
        scale = 1.0 / total if total > 1.0 else 1.0
        parts_out.append({
            "part": i,
            "label": clean_label(part["label"]),
            "motion": motion,
            "hinge": None if hinge is None else {"start": hinge["start"], "end": hinge["end"]},
            "slide_edge": slide,
            "materials": [{"name": n, "probability": round(p * scale, 6)}
                          for n, p in sorted(probs.items(), key=lambda kv: -kv[1])],
        })
    missing = sorted(set(by_index) - seen)
    if missing:
        problems.append(f"parts {missing} are not answered: answer every part once")
    if not clean_label(value["object_label"]):
        problems.append("object_label is blank")
    if problems:
        raise AnswerError("the answer does not fit the image: " + "; ".join(problems[:10]))
    return {"object_label": clean_label(value["object_label"]), "parts": parts_out}


def to_view_answer(answer: dict[str, Any], materials: dict[str, Material],
                   provenance: dict[str, object]) -> ViewAnswer:
    """A validated answer as the pipeline's types (constants from the knowledge base)."""
    parts = []
    for p in answer["parts"]:
        hinge = None if p["hinge"] is None else (int(p["hinge"]["start"]), int(p["hinge"]["end"]))
        parts.append(PartAnswer(
            part_index=int(p["part"]), label=p["label"], motion=p["motion"], hinge=hinge,
            slide_edge=None if p["slide_edge"] is None else int(p["slide_edge"]),
            materials=[(materials[m["name"]], float(m["probability"])) for m in p["materials"]]))
    return ViewAnswer(answer["object_label"], parts, provenance)


def validate_relation(value: Any, relations: list[str], query: RelationQuery) -> dict[str, Any]:
    if isinstance(value, dict) and isinstance(value.get("relation"), str):
        value["relation"] = clean_label(value["relation"]).replace("_", " ")
    check_schema(value, relation_schema(relations))
    return {"relation": value["relation"], "confidence": float(value["confidence"])}
