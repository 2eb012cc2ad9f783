"""Affordance queries for a synthetic scene: task phrases with their target parts.

Generated from the posed assets alone, so every scene gets them: "open the top drawer of
the cabinet" -> the drawer's part id. Position words come from the part centres in the
asset frame (front faces -y, so a viewer facing the front has +x on the right). A query
is only made when its object label is unique in the scene, so the phrase has exactly one
correct answer.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from physgraph_core.grid_words import col_words, ranks, row_words
from .scene import PlacedObject, SceneSpec

OPENABLE = {"door": "open", "drawer": "open", "lid": "open", "cap": "open"}
GRASPABLE = ("handle",)
TURNABLE = ("knob",)
PORTABLE_MAX_KG = 5.0  # objects lighter than this get a "pick up" query


def _centres(obj: PlacedObject, indices: list[int]) -> np.ndarray:
    """Zero-configuration centres of the parts' meshes in the asset frame."""
    out = []
    for k in indices:
        pts = np.concatenate([m.vertices for m in obj.asset.parts[k].meshes])
        out.append((pts.min(axis=0) + pts.max(axis=0)) / 2)
    return np.array(out)


def position_words(obj: PlacedObject, indices: list[int]) -> dict[int, str]:
    """A phrase per part telling same-label parts apart on a front grid: rows top/middle/
    bottom (ordinals past three), columns left/middle/right, both when both vary ("top
    left drawer"); "" for a single part. Parts with no unique phrase are left out."""
    if len(indices) == 1:
        return {indices[0]: ""}
    c = _centres(obj, indices)
    size = np.ptp(np.concatenate([m.vertices for p in obj.asset.parts for m in p.meshes]),
                  axis=0)
    cols = ranks(c[:, 0], 0.08 * max(float(size[0]), 1e-6))
    rows = ranks(-c[:, 2], 0.08 * max(float(size[2]), 1e-6))
    cw = col_words(int(cols.max()) + 1)
    rw = row_words(int(rows.max()) + 1)
    if not cw or not rw:
        return {}
    words = {k: "centre" if (rw[r], cw[q]) == ("middle", "middle") else
             " ".join(w for w in (rw[r], cw[q]) if w)
             for k, r, q in zip(indices, rows.tolist(), cols.tolist())}
    counts = Counter(words.values())
    return {k: w for k, w in words.items() if counts[w] == 1}


def _object_names(spec: SceneSpec, counts: Counter[str]) -> dict[int, str]:
    """A phrase naming each object unambiguously: its label when unique, else "<label>
    with the <item> on it" / "<label> on the <support>" through a relation whose other
    end has a unique label. Objects with no such phrase get no queries."""
    names = {o.id: _words(o.label) for o in spec.objects if counts[o.label] == 1}
    labels = {o.id: _words(o.label) for o in spec.objects}
    candidates: dict[int, list[str]] = {}
    for s, t, rel in spec.geometry.relations:
        if counts[labels[s]] == 1:
            candidates.setdefault(t, []).append(f"{labels[t]} with the {labels[s]} {rel} it")
        if counts[labels[t]] == 1:
            candidates.setdefault(s, []).append(f"{labels[s]} {rel} the {labels[t]}")
    used = Counter(c for cs in candidates.values() for c in set(cs))
    for oid, cs in candidates.items():
        if oid in names:
            continue
        unique = [c for c in cs if used[c] == 1]
        if unique:
            names[oid] = unique[0]
    return names


def _words(label: str) -> str:
    """A label as words for a phrase ("kitchen_counter" -> "kitchen counter")."""
    return label.replace("_", " ").replace("-", " ")


def _named(word: str, label: str) -> str:
    return f"{word} {label}" if word else label


def affordance_queries(spec: SceneSpec, visible: set[int] | None = None
                       ) -> list[dict[str, object]]:
    """The scene's queries as ``gt/affordances.json`` entries (ids q0, q1, ...).

    With ``visible`` (the part ids the camera saw), a query's target keeps only seen
    parts and a query left with none is dropped: the benchmark never asks for a part no
    frame shows."""
    counts = Counter(o.label for o in spec.objects)
    out: list[dict[str, object]] = []
    names = _object_names(spec, counts)

    def add(query: str, obj: PlacedObject, part_indices: list[int], action: str) -> None:
        ids = [str(obj.part_ids[k]) for k in part_indices
               if visible is None or obj.part_ids[k] in visible]
        if not ids:
            return
        out.append({"id": f"q{len(out)}", "query": query, "object_id": str(obj.id),
                    "part_ids": ids, "action": action})

    mats = spec.geometry.materials
    for obj in spec.objects:
        if obj.id not in names:
            continue
        obj_name = names[obj.id]
        parts = obj.asset.parts
        by_label: dict[str, list[int]] = {}
        for k, p in enumerate(parts):
            if p.meshes:
                by_label.setdefault(p.label, []).append(k)
        pnames: dict[int, str] = {}
        for label, idx in sorted(by_label.items()):
            for k, word in position_words(obj, idx).items():
                pnames[k] = _named(word, _words(label))
        for k, p in enumerate(parts):
            if k not in pnames:
                continue
            if p.label in OPENABLE and p.joint is not None:
                add(f"{OPENABLE[p.label]} the {pnames[k]} of the {obj_name}", obj, [k],
                    OPENABLE[p.label])
            elif p.label in TURNABLE and p.joint is not None:
                add(f"turn the {pnames[k]} of the {obj_name}", obj, [k], "turn")
            elif p.label in GRASPABLE and p.attached_to is not None \
                    and parts[p.attached_to].joint is not None and p.attached_to in pnames:
                add(f"grasp the handle of the {pnames[p.attached_to]} of the {obj_name}",
                    obj, [k], "grasp")
        if obj.asset.mass(mats) <= PORTABLE_MAX_KG:
            add(f"pick up the {obj_name}", obj, [k for k in range(len(parts))
                                                  if parts[k].meshes], "pick up")
    return out


__all__ = ["affordance_queries", "position_words"]
