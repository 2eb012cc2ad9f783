"""Part labels and default materials for assets read from files (URDF, MJCF).

A part's label is the highest-priority functional word of its link / body name or
PartNet semantic (``part_label``); its default material follows from the asset label
and the part label (``default_material``), the ``materials`` argument of the loaders
overriding it with one of ``KNOWN_MATERIALS``.
"""

from __future__ import annotations

import re

from .materials import FREECAD_ROWS

KNOWN_MATERIALS = frozenset([*FREECAD_ROWS, "ceramic"])

# Functional part words, in priority order: "top_door" is a door, "drawer1_bottom" a drawer.
PART_WORDS = ("door", "drawer", "lid", "cap", "handle", "knob", "button", "switch", "wheel",
              "shelf", "seat", "leg", "frame", "body", "base", "top")
_SYNONYMS = {"cap": "lid", "base": "body"}

# Default material by asset label, then part label ("*": any part); MATERIAL_BY_PART
# applies to assets not listed. Habitat masses are annotated, so these drive only the
# physical constants, not those assets' ground-truth mass.
MATERIAL_BY_ASSET: dict[str, dict[str, str]] = {
    "fridge": {"*": "steel"},  # sheet-steel body and doors
    "refrigerator": {"*": "steel"},
    "kitchen_counter": {"handle": "steel", "*": "wood"},
    "cabinet": {"handle": "steel", "*": "wood"},
    "door": {"handle": "steel", "knob": "steel", "*": "wood"},
    "bottle": {"lid": "polypropylene", "*": "glass"},  # amber glass bottle, PP cap
}
MATERIAL_BY_PART: dict[str, str] = {"lid": "polypropylene", "handle": "steel",
                                    "knob": "plastic", "button": "plastic",
                                    "switch": "plastic", "wheel": "plastic"}
FALLBACK_MATERIAL = "wood"


def part_label(name: str, semantic: str | None = None) -> str:
    """A functional label from a link name or PartNet semantic ("rotation_lid" -> "lid").

    The highest-priority word of ``PART_WORDS`` among the name's alphabetic tokens wins;
    else the last token ("link_0_helper" -> "helper").
    """
    text = (semantic or name).lower()
    tokens = [t for t in re.split(r"[^a-z]+", text) if t]
    for word in PART_WORDS:
        if word in tokens:
            return _SYNONYMS.get(word, word)
    return tokens[-1] if tokens else "part"


def default_material(asset_label: str, label: str) -> str:
    """The default material short name for a part (see ``MATERIAL_BY_ASSET``)."""
    table = MATERIAL_BY_ASSET.get(asset_label)
    if table is not None:
        return table.get(label, table.get("*", FALLBACK_MATERIAL))
    return MATERIAL_BY_PART.get(label, FALLBACK_MATERIAL)


__all__ = ["FALLBACK_MATERIAL", "KNOWN_MATERIALS", "MATERIAL_BY_ASSET", "MATERIAL_BY_PART",
           "PART_WORDS", "default_material", "part_label"]
